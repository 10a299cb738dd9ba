"""Session 27 experiment: a small scene-aware refiner graph (not SRefiner: no soft-braid topology), to learn whether a
network of ~1/4 of 0.10.4's cost keeps its accuracy (issue 14 needs ~0.25x). Reads every refiner contract input.

Per (agent, mode) token: MLP(mode in the agent frame) + MLP(history in the agent frame, with its mask).
Interaction: per mode, each agent attends to every agent (keys and values = token_j + MLP(j's present pose in i's
frame)), padding masked. Map: each token attends to its agent's NEAR lane pieces nearest the present position
(top-k gather; points in the agent frame + attributes, MLP). Head: MLP -> per-step deltas in the agent frame, added
to the input mode. forward returns (1, B, A, K, T, 2) like SRefiner's; `log_scale` (T, 2) serves the Laplace loss.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from model import io_spec

K, T, H, P, C = io_spec.NUM_MODES, io_spec.FUT_STEPS, io_spec.HIST_STEPS, io_spec.LANE_POINTS, io_spec.LANE_ATTR_DIM
NEAR = 8


def mlp(i: int, d: int, o: int | None = None) -> nn.Module:
    return nn.Sequential(nn.Linear(i, d), nn.ReLU(), nn.Linear(d, o or d))


def to_agent(xy: Tensor, origin: Tensor, c: Tensor, s: Tensor) -> Tensor:
    """Scene-frame points (..., 2) into the frame of an agent at origin (..., 2) with heading cos c / sin s (...)."""
    d = xy - origin
    return torch.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], -1)


class TinyRefiner(nn.Module):
    def __init__(self, d: int = 32) -> None:
        super().__init__()
        self.mode = mlp(T * 2, d)
        self.hist = mlp(H * 3, d)
        self.edge = mlp(4, d)
        self.lane = mlp(P * 2 + C, d)
        self.q_tt, self.q_tl = nn.Linear(d, d), nn.Linear(d, d)
        self.norm1, self.norm2 = nn.LayerNorm(d), nn.LayerNorm(d)
        self.head = mlp(d, d, T * 2)
        nn.init.zeros_(self.head[-1].weight)
        nn.init.zeros_(self.head[-1].bias)  # starts as the identity
        self.log_scale = nn.Parameter(torch.zeros(T, 2))
        self.scale = d**-0.5

    def forward(self, modes: Tensor, hist_xy: Tensor, hist_mask: Tensor, pose: Tensor, agent_mask: Tensor,
                lanes: Tensor, lane_attr: Tensor, lane_mask: Tensor, **_: object) -> Tensor:
        b, a = pose.shape[:2]
        origin, c, s = pose[..., :2], torch.cos(pose[..., 2]), torch.sin(pose[..., 2])
        o4, c4, s4 = origin[:, :, None, None], c[:, :, None, None], s[:, :, None, None]
        y = to_agent(modes, o4, c4, s4).reshape(b, a, K, T * 2)
        h = to_agent(hist_xy, origin[:, :, None], c[:, :, None], s[:, :, None]) * hist_mask[..., None]
        h = torch.cat([h, hist_mask[..., None].to(h.dtype)], -1).reshape(b, a, 1, H * 3)
        tok = self.mode(y) + self.hist(h)  # (B, A, K, D)
        # interaction: j's present pose in i's frame
        rel = to_agent(origin[:, None, :, :], origin[:, :, None], c[:, :, None], s[:, :, None])  # (B, I, J, 2)
        dc = c[:, None, :] * c[:, :, None] + s[:, None, :] * s[:, :, None]
        ds = s[:, None, :] * c[:, :, None] - c[:, None, :] * s[:, :, None]
        e = self.edge(torch.cat([rel / 20.0, dc[..., None], ds[..., None]], -1))  # (B, I, J, D)
        kv = tok.permute(0, 2, 1, 3)[:, :, None] + e[:, None]  # (B, K, I, J, D)
        q = self.q_tt(self.norm1(tok)).permute(0, 2, 1, 3)[:, :, :, None]  # (B, K, I, 1, D)
        logits = (q * kv).sum(-1) * self.scale - (~agent_mask)[:, None, None, :].to(tok.dtype) * 1e4
        att = logits.softmax(-1)[..., None]
        tok = tok + (att * kv).sum(3).permute(0, 2, 1, 3)
        # map: the NEAR lane pieces nearest each agent's present position, in its frame
        n = min(NEAR, lanes.shape[1])
        d2 = ((lanes.mean(2)[:, None] - origin[:, :, None]) ** 2).sum(-1) + (~lane_mask)[:, None].to(tok.dtype) * 1e8
        idx = d2.topk(n, -1, largest=False).indices  # (B, A, N)
        pts = torch.gather(lanes.reshape(b, 1, -1, P * 2).expand(b, a, -1, -1), 2, idx[..., None].expand(-1, -1, -1, P * 2))
        att_l = torch.gather(lane_attr[:, None].expand(b, a, -1, -1), 2, idx[..., None].expand(-1, -1, -1, C))
        ok = torch.gather(lane_mask[:, None].expand(b, a, -1), 2, idx)
        pts = to_agent(pts.reshape(b, a, n, P, 2), origin[:, :, None, None], c[:, :, None, None], s[:, :, None, None])
        lv = self.lane(torch.cat([pts.reshape(b, a, n, P * 2) / 20.0, att_l], -1))  # (B, A, N, D)
        ql = self.q_tl(self.norm2(tok))  # (B, A, K, D)
        logits = ql @ lv.transpose(-1, -2) * self.scale - (~ok)[:, :, None].to(tok.dtype) * 1e4  # (B, A, K, N)
        tok = tok + logits.softmax(-1) @ lv
        delta = self.head(tok).reshape(b, a, K, T, 2)
        dx, dy = delta[..., 0], delta[..., 1]
        out = modes + torch.stack([c4 * dx - s4 * dy, s4 * dx + c4 * dy], -1)
        return out[None]


class Exported(nn.Module):
    """The contract's forward: (B, A, K, T, 2) refined modes."""

    def __init__(self, net: TinyRefiner) -> None:
        super().__init__()
        self.net = net

    def forward(self, *args: Tensor) -> Tensor:
        return self.net(*args)[0]
