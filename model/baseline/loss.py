"""Joint winner-takes-all loss of the baseline (outside the network)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor


def joint_displacement(modes: Tensor, fut_xy: Tensor, fut_mask: Tensor) -> Tensor:
    """Mean displacement per world over every valid (agent, step).

    Args:
        modes (B, A, K, T, 2), fut_xy (B, A, T, 2), fut_mask (B, A, T) bool (False for padded agents).
    Returns:
        (B, K) metres.
    """
    err = torch.linalg.vector_norm(modes - fut_xy.unsqueeze(2), dim=-1)  # (B, A, K, T)
    m = fut_mask.unsqueeze(2).to(err.dtype)
    return (err * m).sum(dim=(1, 3)) / m.sum(dim=(1, 3)).clamp(min=1.0)


def joint_final_displacement(modes: Tensor, fut_xy: Tensor, fut_mask: Tensor) -> Tensor:
    """Mean final-step displacement per world over the agents whose last step is valid.

    Args:
        modes (B, A, K, T, 2), fut_xy (B, A, T, 2), fut_mask (B, A, T) bool (False for padded agents).
    Returns:
        (B, K) metres.
    """
    err = torch.linalg.vector_norm(modes[..., -1, :] - fut_xy[:, :, None, -1], dim=-1)  # (B, A, K)
    m = fut_mask[:, :, -1:].to(err.dtype)  # (B, A, 1)
    return (err * m).sum(dim=1) / m.sum(dim=1).clamp(min=1.0)


def joint_wta_loss(
    modes: Tensor,
    logits: Tensor,
    fut_xy: Tensor,
    fut_mask: Tensor,
    score_weight: float = 0.1,
    final_weight: float = 0.0,
    final_reg_weight: float = 0.0,
) -> tuple[Tensor, dict[str, float]]:
    """Huber regression of the best joint world plus cross-entropy on world scores.

    The best world minimises joint ADE + `final_weight` * joint FDE (0: by mean displacement alone, as
    AutoBots; 1 weighs the end point, which minJointFDE scores, as much as the whole path). The regression is
    the Huber loss averaged over valid (agent, step) plus `final_reg_weight` x its average over the agents'
    valid last steps (0: every step counts the same).
    """
    with torch.no_grad():
        cost = joint_displacement(modes, fut_xy, fut_mask)
        if final_weight:
            cost = cost + final_weight * joint_final_displacement(modes, fut_xy, fut_mask)
        best = cost.argmin(dim=1)  # (B,)
    b = torch.arange(modes.shape[0], device=modes.device)
    chosen = modes[b, :, best]  # (B, A, T, 2)
    m = fut_mask.unsqueeze(-1).to(modes.dtype)
    huber = F.smooth_l1_loss(chosen, fut_xy, reduction="none") * m  # (B, A, T, 2)
    reg = huber.sum() / m.sum().clamp(min=1.0)
    if final_reg_weight:
        reg = reg + final_reg_weight * huber[:, :, -1].sum() / m[:, :, -1].sum().clamp(min=1.0)
    cls = F.cross_entropy(logits, best)
    loss = reg + score_weight * cls
    return loss, {"loss": loss.item(), "reg": reg.item(), "cls": cls.item()}
