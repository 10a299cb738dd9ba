"""Building blocks of the baseline: local frames, relative-pose features, world-shared relative attention."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from model.nn.attention import masked_softmax
from model.nn.embedding import MLP as SharedMLP
from model.nn.geometry import rotate, rotate_inv, rotation
from model.nn.select import smallest_k


def MLP(d_in: int, d_hidden: int, d_out: int) -> nn.Sequential:  # noqa: N802 (reads like a layer)
    """Linear -> LayerNorm -> ReLU -> Linear (the shared `model.nn.embedding.MLP`)."""
    return SharedMLP((d_in, d_hidden, d_out))


def to_local(xy: Tensor, pose: Tensor) -> Tensor:
    """Points (..., 2) in the scene frame -> frame of `pose` (..., 3) = (x, y, heading), broadcastable."""
    return rotate_inv(xy - pose[..., :2], rotation(pose[..., 2]))


def to_scene(xy: Tensor, pose: Tensor) -> Tensor:
    """Inverse of `to_local`."""
    return rotate(xy, rotation(pose[..., 2])) + pose[..., :2]


def rel_pose_features(ref: Tensor, other: Tensor) -> Tensor:
    """Pose `other` seen from `ref` (both (..., 3), broadcast): (x, y, cos dpsi, sin dpsi, distance)."""
    local = to_local(other[..., :2], ref)
    dpsi = other[..., 2] - ref[..., 2]
    dist = torch.linalg.vector_norm(local, dim=-1)
    return torch.cat([local, torch.cos(dpsi).unsqueeze(-1), torch.sin(dpsi).unsqueeze(-1), dist.unsqueeze(-1)], -1)


def gather_topk_lanes(xy: Tensor, lanes: Tensor, lane_mask: Tensor, k: int) -> tuple[Tensor, Tensor, Tensor]:
    """The k lanes nearest to each point (by nearest lane point), for any number of lanes L.

    k is fixed: k masked dummy lanes are appended so the exported graph never depends on L >= k.
    Args:
        xy: (B, A, 2) query points; lanes: (B, L, P, 2); lane_mask: (B, L).
    Returns:
        idx (B, A, k) indices into lanes padded by `pad_lanes` (idx >= L are dummies), dist (B, A, k) metres,
        valid (B, A, k).
    """
    d = torch.linalg.vector_norm(xy[:, :, None, None, :] - lanes[:, None], dim=-1).amin(-1)  # (B, A, L)
    # Successive lanes share end points, so exact ties are common: break them by lane index, the same way for
    # any padding (top-k alone resolves ties differently for different L, so a scene's answer would depend on
    # the other scenes of its batch).
    d = d + 1e-6 * torch.ones_like(lane_mask, dtype=d.dtype).cumsum(-1).unsqueeze(1)
    far = torch.full_like(d, 1e6)
    d = torch.cat([torch.where(lane_mask.unsqueeze(1), d, far), far[:, :, :1].expand(-1, -1, k)], dim=-1)
    dist, idx = smallest_k(d, k)  # the index term above does not survive float32 beyond ~8 m; this does
    return idx, dist, dist < 1e5


def pad_lanes(x: Tensor, k: int) -> Tensor:
    """(B, L, ...) -> (B, L + k, ...) with k zero rows, the targets of dummy indices of `gather_topk_lanes`."""
    return torch.cat([x, torch.zeros_like(x[:, :1]).expand(-1, k, *x.shape[2:])], dim=1)


def lane_pair_keys(
    ref: Tensor,
    lane_feat: Tensor,
    lane_pose: Tensor,
    lanes: Tensor,
    lane_mask: Tensor,
    k: int,
    radius: float,
    rel: nn.Module,
    null_lane: Tensor,
) -> tuple[Tensor, Tensor]:
    """Keys of the k lanes nearest to each reference pose plus a learned null lane (always valid).

    Args:
        ref: (B, N, 3) reference poses, scene frame; lane_feat (B, L, D), lane_pose (B, L, 3), lanes (B, L, P, 2),
        lane_mask (B, L); rel: relative-pose embedding 5 -> D; null_lane (D,).
    Returns:
        pair (B, N, k+1, D) = lane feature + rel(lane pose seen from ref); valid (B, N, k+1): a real lane within
        `radius` metres, or the null lane.
    """
    idx, dist, valid = gather_topk_lanes(ref[..., :2], lanes, lane_mask, k)
    b = torch.arange(lanes.shape[0], device=lanes.device).view(-1, 1, 1)
    g_feat, g_pose = pad_lanes(lane_feat, k)[b, idx], pad_lanes(lane_pose, k)[b, idx]
    pair = g_feat + rel(rel_pose_features(ref.unsqueeze(2), g_pose))
    pair = torch.cat([pair, null_lane.expand(*pair.shape[:2], 1, -1)], dim=2)
    valid = torch.cat([valid & (dist < radius), torch.ones_like(valid[..., :1])], dim=2)
    return pair, valid


class RelativeAttention(nn.Module):
    """Multi-head attention of queries in W worlds over keys made of a world-shared pair term and,
    optionally, a world-specific node term: key_ij = node_j (per world) + pair_ij (shared).

    Shapes: x (B, W, A, D); pair (B, A, J, D); node (B, W, J, D) or None; mask (B, A, J) bool.
    Returns (B, W, A, D). A row with no valid key gets zeros.
    """

    def __init__(self, width: int, heads: int) -> None:
        super().__init__()
        self.h, self.d = heads, width // heads
        self.q = nn.Linear(width, width)
        self.k_pair, self.v_pair = nn.Linear(width, width), nn.Linear(width, width)
        self.k_node, self.v_node = nn.Linear(width, width, bias=False), nn.Linear(width, width, bias=False)
        self.out = nn.Linear(width, width)

    def _split(self, t: Tensor) -> Tensor:
        return t.view(*t.shape[:-1], self.h, self.d)

    def forward(self, x: Tensor, pair: Tensor, mask: Tensor, node: Tensor | None = None) -> Tensor:
        # Batched MatMuls with explicit permutes rather than einsum: the same products (bit-equal in torch and
        # onnxruntime), but onnxruntime's Einsum kernel took 1.6x (6 worlds, 10 agents) to 2.1x (32 agents) the time.
        q = self._split(self.q(x)) * self.d**-0.5  # (B, W, A, h, d)
        kp, vp = self._split(self.k_pair(pair)), self._split(self.v_pair(pair))  # (B, A, J, h, d)
        # pair term, batched over (B, A, h): (B, A, h, W, d) @ (B, A, h, d, J) -> (B, W, h, A, J)
        logits = torch.matmul(q.permute(0, 2, 3, 1, 4), kp.permute(0, 1, 3, 4, 2)).permute(0, 3, 2, 1, 4)
        if node is not None:
            kn, vn = self._split(self.k_node(node)), self._split(self.v_node(node))  # (B, W, J, h, d)
            # node term, batched over (B, W, h): (B, W, h, A, d) @ (B, W, h, d, J) -> (B, W, h, A, J)
            logits = logits + torch.matmul(q.transpose(2, 3), kn.permute(0, 1, 3, 4, 2))
        attn = masked_softmax(logits, mask.unsqueeze(1).unsqueeze(2))  # mask (B, 1, 1, A, J)
        # (B, A, h, W, J) @ (B, A, h, J, d) -> (B, W, A, h, d)
        out = torch.matmul(attn.permute(0, 3, 2, 1, 4), vp.transpose(2, 3)).permute(0, 3, 1, 2, 4)
        if node is not None:  # (B, W, h, A, J) @ (B, W, h, J, d) -> (B, W, A, h, d)
            out = out + torch.matmul(attn, vn.transpose(2, 3)).transpose(2, 3)
        return self.out(out.flatten(-2))
