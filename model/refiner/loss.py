"""Joint winner-takes-all regression loss over every refinement iteration (paper Sec. 3.5: Huber; the official
code: Laplace NLL)."""

from __future__ import annotations

from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor


def joint_best_world(pred: Tensor, gt: Tensor, fut_mask: Tensor, scored: Tensor, final_weight: float = 0.0) -> Tensor:
    """Index of the world with the lowest mean (ADE + final_weight x FDE) over the scored agents.

    Args:
        pred: (B, A, K, T, 2); gt: (B, A, T, 2); fut_mask: (B, A, T) bool; scored: (B, A) bool.
        final_weight: weight of the error at the last step (scored agents have every future step).

    Returns:
        (B,) int64 best mode k per scene (0 for scenes without a scored agent).
    """
    return _joint_winner(_agent_cost(pred, gt, fut_mask, final_weight), fut_mask, scored)


def _joint_winner(cost: Tensor, fut_mask: Tensor, scored: Tensor) -> Tensor:
    """(B,) argmin over k of the mean of cost (B, A, K) over the scored agents with a future."""
    w = (scored & fut_mask.any(-1)).unsqueeze(-1).to(cost.dtype)
    return ((cost * w).sum(1) / w.sum(1).clamp_min(1.0)).argmin(-1)


SCALE_MIN = 1e-6  # Laplace scale floor (metres), as the official code's clamp
DIST_EPS = 1e-6  # m^2 under the square root of the distance loss (a finite gradient at zero error)


def laplace_nll(pred: Tensor, gt: Tensor, log_scale: Tensor) -> Tensor:
    """Element-wise log(2b) + |pred - gt| / b with b = max(exp(log_scale), SCALE_MIN); log_scale broadcasts
    (e.g. (T, 2) against (B, A, T, 2))."""
    b = log_scale.exp().clamp_min(SCALE_MIN)
    return torch.log(2.0 * b) + (pred - gt).abs() / b


def refinement_loss(
    outputs: Tensor,
    gt: Tensor,
    fut_mask: Tensor,
    agent_mask: Tensor,
    scored: Tensor,
    beta: float = 1.0,
    regress_scored_only: bool = False,
    final_weight: float = 0.0,
    log_scale: Tensor | None = None,
    distance: bool = False,
    huber_mix: float = 0.0,
    sample_log_scale: Tensor | None = None,
    marginal_weight: float = 0.0,
) -> Tensor:
    """L = 1/I sum_l mean Huber(Y_{l, k_l} - Y_gt), k_l the best joint world of iteration l.

    Args:
        outputs: (I, B, A, K, T, 2) every iteration's refined modes, scene frame.
        gt: (B, A, T, 2) ground truth; fut_mask (B, A, T); agent_mask (B, A); scored (B, A), all bool.
        beta: Huber (smooth L1) transition, metres.
        regress_scored_only: regress only the scored agents (the official code's effective behaviour);
            default regresses every real agent on its observed future steps.
        final_weight: w >= 0; the winner minimises joint ADE + w x joint FDE and its last step's Huber loss is
            added w times more (0 = the paper's loss).
        log_scale: (T, 2) learned log Laplace scale: the Laplace NLL (`laplace_nll`) replaces the Huber loss.
        distance: the Euclidean distance per step (what minJointADE / FDE average) replaces the Huber loss, half
            of it on each coordinate, so the loss is half the winner's mean displacement.
        huber_mix: with `log_scale` or `distance`, this weight x the Huber(beta) loss is added to it (the tails that
            an L1-type loss gives up on, which the miss rates count).
        sample_log_scale: with `log_scale`, (I, B, A, K, T) per-sample offsets of log b (the official code's
            predicted scale): the winner's are added to `log_scale`, the same for both coordinates.
        marginal_weight: w >= 0; plus w x the same loss of every agent's own best mode (lowest ADE + final_weight
            x FDE of that agent alone), whichever joint world it is in: one winner per agent, not per scene.

    Returns:
        scalar loss (mean over regressed agent-steps and both coordinates, then over iterations).
    """
    reg = agent_mask & (scored if regress_scored_only else torch.ones_like(scored))
    step_mask = (fut_mask & reg.unsqueeze(-1)).unsqueeze(-1).to(outputs.dtype)  # (B, A, T, 1)
    loss_args = _LossArgs(beta, log_scale, distance, huber_mix, final_weight)
    losses = []
    if sample_log_scale is not None and log_scale is None:
        raise ValueError("sample_log_scale offsets the Laplace scale: pass log_scale too")
    for it, pred in enumerate(outputs):
        cost = _agent_cost(pred.detach(), gt, fut_mask, final_weight)  # (B, A, K)
        k = _joint_winner(cost, fut_mask, scored & agent_mask)  # as joint_best_world
        sample = None if sample_log_scale is None else sample_log_scale[it]
        loss = _winner_loss(pred, k[:, None].expand(-1, pred.shape[1]), gt, step_mask, sample, loss_args)
        if marginal_weight:
            own = cost.argmin(-1)  # (B, A): every agent's own winner
            loss = loss + marginal_weight * _winner_loss(pred, own, gt, step_mask, sample, loss_args)
        losses.append(loss)
    return torch.stack(losses).mean()


class _LossArgs(NamedTuple):
    beta: float
    log_scale: Tensor | None
    distance: bool
    huber_mix: float
    final_weight: float


def _agent_cost(pred: Tensor, gt: Tensor, fut_mask: Tensor, final_weight: float) -> Tensor:
    """(B, A, K): each agent's ADE over its observed steps + final_weight x its error at the last step."""
    err = torch.linalg.vector_norm(pred - gt.unsqueeze(2), dim=-1)  # (B, A, K, T)
    m = fut_mask.unsqueeze(2).to(err.dtype)
    cost = (err * m).sum(-1) / m.sum(-1).clamp_min(1.0)
    if final_weight:
        cost = cost + final_weight * err[..., -1] * m[..., -1]
    return cost


def _winner_loss(
    pred: Tensor, k: Tensor, gt: Tensor, step_mask: Tensor, sample_log_scale: Tensor | None, a: _LossArgs
) -> Tensor:
    """Mean loss of mode k (B, A) of every agent of pred (B, A, K, T, 2) over step_mask (B, A, T, 1)."""
    idx = k[:, :, None, None, None].expand(-1, -1, 1, *pred.shape[3:])
    best = torch.gather(pred, 2, idx).squeeze(2)  # (B, A, T, 2)
    scale = a.log_scale
    if sample_log_scale is not None and a.log_scale is not None:
        offset = torch.gather(sample_log_scale, 2, idx[..., 0]).squeeze(2)  # (B, A, T)
        scale = a.log_scale + offset.unsqueeze(-1)
    err = _elementwise(best, gt, a.beta, scale, a.distance, a.huber_mix)
    loss = (err * step_mask).sum() / (2.0 * step_mask.sum()).clamp_min(1.0)
    if a.final_weight:
        last = step_mask[:, :, -1]  # (B, A, 1)
        loss = loss + a.final_weight * (err[:, :, -1] * last).sum() / (2.0 * last.sum()).clamp_min(1.0)
    return loss


def _elementwise(
    best: Tensor, gt: Tensor, beta: float, log_scale: Tensor | None, distance: bool, huber_mix: float
) -> Tensor:
    """(B, A, T, 2) per-coordinate loss of `refinement_loss`: Huber, Laplace NLL or half the step's distance on
    each coordinate, plus huber_mix x Huber for the latter two."""
    if log_scale is None and not distance:
        return F.smooth_l1_loss(best, gt, reduction="none", beta=beta)
    if log_scale is not None:
        err = laplace_nll(best, gt, log_scale)
    else:
        err = (0.5 * torch.sqrt(((best - gt) ** 2).sum(-1, keepdim=True) + DIST_EPS)).expand_as(best)
    return err + huber_mix * F.smooth_l1_loss(best, gt, reduction="none", beta=beta) if huber_mix else err


def distill_loss(student: Tensor, teacher: Tensor, agent_mask: Tensor) -> Tensor:
    """Mean Euclidean distance (metres) between two refiners' (B, A, K, T, 2) modes over the real agents
    (agent_mask (B, A) bool), every mode and step: how far a student is from its teacher's whole output."""
    d = torch.linalg.vector_norm(student - teacher, dim=-1).mean(dim=(-1, -2))  # (B, A)
    w = agent_mask.to(d.dtype)
    return (d * w).sum() / w.sum().clamp(min=1.0)
