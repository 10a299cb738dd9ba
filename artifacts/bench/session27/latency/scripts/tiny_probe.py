"""Session 27 probe: what a much smaller refiner graph would cost (timing only, random weights; not a design).

TinyRefiner reads every contract input and does the least a scene-aware refiner must: each (agent, mode) token =
MLP(modes in the agent's frame) + MLP(history in the agent's frame); one attention over the agents of the same mode
(keys with the relative present position); one attention from each agent to its 8 nearest lane pieces (present
position; top-k gather, lanes encoded once per scene); an MLP head writing per-step deltas in the agent frame.
Exported with model.export.export_onnx under the refiner contract to /tmp/s27/probe/m_tiny{D}/refiner.onnx.
    python tiny_probe.py [WIDTH ...]
"""

import sys

sys.path.insert(0, "/work/main")
import numpy as np  # noqa: E402
import torch  # noqa: E402
from torch import Tensor, nn  # noqa: E402

from model import io_spec  # noqa: E402
from model.export import export_onnx  # noqa: E402

K, T, H, P = io_spec.NUM_MODES, io_spec.FUT_STEPS, io_spec.HIST_STEPS, io_spec.LANE_POINTS
NEAR = 8


class Attn(nn.Module):
    """One-head attention on (N, Q, D) x (N, S, D) with an optional (N, S) padding mask (no head reshapes)."""

    def __init__(self, d: int) -> None:
        super().__init__()
        self.q, self.k, self.v, self.o = (nn.Linear(d, d) for _ in range(4))
        self.scale = d**-0.5

    def forward(self, x: Tensor, kv: Tensor, pad: Tensor | None = None) -> Tensor:
        logits = self.q(x) @ self.k(kv).transpose(1, 2) * self.scale
        if pad is not None:
            logits = logits - pad[:, None, :].float() * 1e4
        return self.o(logits.softmax(-1) @ self.v(kv))


def mlp(i: int, d: int) -> nn.Module:
    return nn.Sequential(nn.Linear(i, d), nn.ReLU(), nn.Linear(d, d))


class TinyRefiner(nn.Module):
    def __init__(self, d: int) -> None:
        super().__init__()
        self.mode = mlp(T * 2, d)
        self.hist = mlp(H * 3, d)
        self.lane = mlp(P * 2 + io_spec.LANE_ATTR_DIM, d)
        self.rel = nn.Linear(3, d)
        self.tt = Attn(d)
        self.tl = Attn(d)
        self.head = nn.Sequential(nn.Linear(d, d), nn.ReLU(), nn.Linear(d, T * 2))

    def forward(self, modes: Tensor, hist_xy: Tensor, hist_mask: Tensor, pose: Tensor, agent_mask: Tensor,
                lanes: Tensor, lane_attr: Tensor, lane_mask: Tensor) -> Tensor:
        b, a = pose.shape[:2]
        c, s = torch.cos(pose[..., 2]), torch.sin(pose[..., 2])
        rot = torch.stack([torch.stack([c, s], -1), torch.stack([-s, c], -1)], -2)  # (B, A, 2, 2) scene -> agent
        y = torch.einsum("baij,baktj->bakti", rot, modes - pose[:, :, None, None, :2])
        h = torch.einsum("baij,bahj->bahi", rot, hist_xy - pose[:, :, None, :2])
        h = torch.cat([h, hist_mask[..., None].float()], -1).reshape(b, a, H * 3)
        tok = self.mode(y.reshape(b, a, K, T * 2)) + self.hist(h)[:, :, None]  # (B, A, K, D)
        # agents of one mode attend to each other, keys shifted by their relative present position
        rel = self.rel(torch.cat([pose[:, None, :, :2] - pose[:, :, None, :2], (pose[:, None, :, 2:] - pose[:, :, None, 2:]).cos()], -1))
        q = tok.permute(0, 2, 1, 3).reshape(b * K, a, -1)
        kv = q + rel.mean(2).repeat_interleave(K, 0)
        pad = (~agent_mask).repeat_interleave(K, 0)
        q = q + self.tt(q, kv, pad)
        # each agent's NEAR lane pieces nearest its present position, encoded once per scene
        d2 = ((lanes.mean(2)[:, None] - pose[:, :, None, :2]) ** 2).sum(-1) + (~lane_mask[:, None]).float() * 1e6
        idx = d2.topk(min(NEAR, lanes.shape[1]), -1, largest=False).indices  # (B, A, N)
        enc = self.lane(torch.cat([lanes.reshape(b, -1, P * 2), lane_attr], -1))  # (B, L, D)
        near = torch.gather(enc, 1, idx.reshape(b, -1, 1).expand(-1, -1, enc.shape[-1])).reshape(b * a, idx.shape[-1], -1)
        t = q.reshape(b, K, a, -1).permute(0, 2, 1, 3).reshape(b * a, K, -1)
        t = t + self.tl(t, near)
        delta = self.head(t).reshape(b, a, K, T, 2)
        return modes + torch.einsum("baji,baktj->bakti", rot, delta)  # agent -> scene frame


for d in [int(x) for x in sys.argv[1:]] or [32]:
    torch.manual_seed(0)
    net = TinyRefiner(d).eval()
    rng = np.random.default_rng(0)
    a, l = 6, 12
    ex = {"modes": rng.normal(size=(1, a, K, T, 2)).astype(np.float32), "hist_xy": rng.normal(size=(1, a, H, 2)).astype(np.float32),
          "hist_mask": np.ones((1, a, H), bool), "pose": rng.normal(size=(1, a, 3)).astype(np.float32), "agent_mask": np.ones((1, a), bool),
          "lanes": rng.normal(size=(1, l, P, 2)).astype(np.float32), "lane_attr": rng.normal(size=(1, l, io_spec.LANE_ATTR_DIM)).astype(np.float32),
          "lane_mask": np.ones((1, l), bool)}
    export_onnx(net, io_spec.REFINER_CONTRACT, ex, f"/tmp/s27/probe/m_tiny{d}/refiner.onnx", {"probe": "tiny"})
    print("exported", d)
