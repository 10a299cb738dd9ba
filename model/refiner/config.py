"""Frozen configuration of the refiner network and of its training run (values: model/configs/*.json)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

from model import io_spec, paths
from model.config_io import build, load_train_config
from model.harness import TrainSettings

Topology = Literal["none", "braid", "softbraid_tt", "full_static", "full"]
TTAttention = Literal["edge_keys", "edge_bias"]
TT_ATTENTIONS: tuple[TTAttention, ...] = ("edge_keys", "edge_bias")
Loss = Literal["huber", "laplace", "distance"]
LOSSES: tuple[Loss, ...] = ("huber", "laplace", "distance")
TOPOLOGIES: tuple[Topology, ...] = ("none", "braid", "softbraid_tt", "full_static", "full")
DeltaFrame = Literal["agent", "path"]
DELTA_FRAMES: tuple[DeltaFrame, ...] = ("agent", "path")


@dataclass(frozen=True)
class RefinerConfig:
    """Network hyper-parameters; `topology` selects the ablation (one code path).

    topology:
        none: plain attention between trajectories (keys F_j + pose edge) and to lanes (keys phi(L_k^(i))).
        braid: BeTop braid mask (trajectories within `braid_eps` at any t_i != t_j, plus self), no features.
        softbraid_tt: soft-braid trajectory-trajectory features, plain trajectory-lane attention.
        full_static: full soft-braid topology computed once from Y0 and reused by every iteration.
        full: full soft-braid topology, recomputed from Y_{l-1} at every iteration (the paper).
    """

    topology: Topology = "full"
    dim: int = 64
    heads: int = 4
    iters: int = 3  # iterations I (paper)
    dropout: float = 0.1
    tt_radius: float = io_spec.TT_RADIUS
    tl_radius: float = io_spec.TL_RADIUS
    lane_topk: int = 8  # lanes gathered per trajectory (top-k nearest), flat in map size
    braid_eps: float = 2.0  # metres, braid threshold epsilon (about one vehicle width)
    preselect_stride: int = 10  # waypoint subsampling for the lane pre-selection; 0 = from the present position
    tl_search_stride: int = 1  # closest step to each lane: 1 = every step, s = coarse grid then +-(s-1) steps
    num_freqs: int = 6
    shared_iterations: bool = True  # one attention stack for all iterations (as the official code)
    layers_per_iter: int = 1  # T-T then T-L attention layers per iteration
    # How phi(sigma(i <- j)) enters the trajectory-trajectory attention. edge_keys (the paper): keys and values
    # LN(F_j + phi), every layer normalises and projects a (K, A, A, D) tensor. edge_bias: a per-head logit bias
    # and a value offset projected from phi, q/k/v from the A tokens alone (model.nn.attention.
    # EdgeBiasSelfAttention): the same inputs, about 8x less per-layer work on the pair axis.
    tt_attention: TTAttention = "edge_keys"
    context: bool = False  # F0 also reads the scene: history, neighbours, lanes (model/refiner/context.py)
    context_lanes: int = 16  # lanes nearest each agent's present position read by the context
    context_lane_radius: float = 30.0  # metres; of those, the ones with a point this close
    detach_topology: bool = True  # topology features from stop_grad(Y_{l-1}) (as the official code)
    # > 0: F0 also reads the forecaster's own per-(agent, mode) embedding of this width (the `Predict` variant,
    # tied to the network that produced it: the shipped baseline's decoder features); 0 = forecaster-agnostic.
    mode_embed_dim: int = 0
    # Each (agent, mode) token also attends to the same agent's K modes (keys: their tokens + the end-point
    # offset between the two modes, agent frame) before the lanes: lets one world borrow another's trajectory
    # of an agent (joint modes are scored as whole worlds). Off = the paper's refiner (modes never interact).
    mode_attention: bool = False
    # A learned log-scale per future step and coordinate (`SRefiner.log_scale`, (T, 2)) for the Laplace NLL
    # training loss (TrainConfig.loss = "laplace"); forward never reads it, so exported graphs do not change.
    # (The official code predicts the scale per sample; here it is one per step, i.e. an L1 loss whose weight
    # per step 1 / b_t is learned.)
    loss_scale: bool = False
    # With loss_scale: the scale is also predicted per sample, as the official code does: log b of each (agent,
    # mode, step) = log_scale[t] + an MLP of that iteration's trajectory token (zero-initialised, so training starts
    # at the per-step scale). Training only: `forward(..., with_scale=True)`; exported graphs never compute it.
    scale_head: bool = False
    # Temporal segments S per iteration (the official code's seg_num, 4 segments of 15 steps on AV2): the horizon
    # is cut into S equal pieces, and per iteration each piece gets its own topology (t_ij and t_ik searched within
    # it, its velocities and accelerations), its own attention stage and the deltas of its own steps, from tokens
    # that carry over from piece to piece. 1 = the whole horizon at once (the paper); S costs ~S x the attention.
    segments: int = 1
    # Frame of the head's per-step deltas. agent: the agent's present frame (the paper). path: each step's own
    # direction of travel along the input mode Y0 (tangent, normal), so a change of speed along a curved path is
    # one along-track output per step; the direction of a step shorter than PATH_FRAME_BIAS_M (a standing agent)
    # fades to the agent's heading.
    delta_frame: DeltaFrame = "agent"
    modes: int = io_spec.NUM_MODES
    fut_steps: int = io_spec.FUT_STEPS
    lane_points: int = io_spec.LANE_POINTS
    lane_attr_dim: int = io_spec.LANE_ATTR_DIM
    dt: float = io_spec.DT

    def __post_init__(self) -> None:
        contract = {
            "modes": io_spec.NUM_MODES,
            "fut_steps": io_spec.FUT_STEPS,
            "lane_points": io_spec.LANE_POINTS,
            "lane_attr_dim": io_spec.LANE_ATTR_DIM,
            "dt": io_spec.DT,
        }
        off = {k: (getattr(self, k), v) for k, v in contract.items() if getattr(self, k) != v}
        if off:  # these mirror the tensor contract for the network's shapes; io_spec is their one source
            raise ValueError(f"RefinerConfig cannot change the tensor contract (model/io_spec.py): {off}")
        if self.topology not in TOPOLOGIES:
            raise ValueError(f"topology must be one of {TOPOLOGIES}, got {self.topology!r}")
        if self.tt_attention not in TT_ATTENTIONS:
            raise ValueError(f"tt_attention must be one of {TT_ATTENTIONS}, got {self.tt_attention!r}")
        if self.layers_per_iter < 1:
            raise ValueError(f"layers_per_iter must be >= 1, got {self.layers_per_iter}")
        if self.delta_frame not in DELTA_FRAMES:
            raise ValueError(f"delta_frame must be one of {DELTA_FRAMES}, got {self.delta_frame!r}")
        if self.segments < 1 or self.fut_steps % self.segments:
            raise ValueError(f"segments must divide the {self.fut_steps} future steps, got {self.segments}")


@dataclass(frozen=True)
class TrainConfig(TrainSettings):
    """Training run: data locations, optimisation (the harness's fields, model.harness.TrainSettings, with the
    refiner's defaults) and the refiner's training inputs and loss."""

    epochs: int = 64
    batch_size: int = 16
    lr: float = 3e-4
    warmup_steps: int = 500
    grad_clip: float = 5.0
    ckpt_every_steps: int = 500
    model: RefinerConfig = field(default_factory=RefinerConfig)
    cache_dir: str = str(paths.SCENE_CACHE)
    pred_dir: str = str(paths.BASELINE_PREDICTIONS)
    out_dir: str = "runs/refiner"
    # Regression loss of every iteration's best world: Huber (smooth L1, transition `huber_beta` metres), the
    # official code's Laplace NLL log(2b) + |y - mu| / b with the network's learned per-step scale (needs
    # model.loss_scale), or the Euclidean distance per step (the metric's own error).
    loss: Loss = "huber"
    huber_mix: float = 0.0  # laplace / distance: plus this weight x the Huber(huber_beta) loss
    huber_beta: float = 1.0
    # Plus this weight x the same loss of every agent's own best mode (one winner per agent, not per scene)
    marginal_weight: float = 0.0
    regress: Literal["all", "scored"] = "all"
    fallback_modes: Literal["none", "physics", "gt_noise"] = "none"  # when a prediction file is missing
    # Input perturbation of the training modes (not of validation): with probability `augment_prob` per scene,
    # every (agent, mode) trajectory is scaled in speed by N(1, augment_speed_std) and rotated about the agent's
    # present position by N(0, augment_heading_std) rad. The baseline fits its own training scenes better than
    # unseen ones (minJointFDE 0.82 vs 0.91 m here), so without this the refiner sees too-good inputs.
    augment_prob: float = 0.0
    augment_speed_std: float = 0.08
    augment_heading_std: float = 0.05
    # Per training scene, the probability that the whole scene (history, future, lanes and its modes) is mirrored
    # about the scene frame's y axis (`model.refiner.data.mirror_scenes`): twice the scenes' geometry from the same
    # recordings; validation is never mirrored.
    mirror_prob: float = 0.0
    # Per real agent, the probability that its observed history is hidden (only the present step kept) in a
    # training batch, so that requests without history are refined as well (validation keeps all history).
    history_dropout: float = 0.0
    # Extra Huber weight on the winner's last step (the end point that minJointFDE scores), and the winner
    # selection by joint ADE + this weight x joint FDE (0 = ADE alone, the paper's loss).
    final_weight: float = 0.0
    # Training inputs from two forecasters: per training scene, with probability `mix_prob` the modes come from
    # `mix_pred_dir` instead of `pred_dir` (e.g. out-of-fold modes, worse than served ones, mixed with the served
    # baseline's in-sample modes, better than served ones). Validation always reads `pred_dir`.
    mix_pred_dir: str = ""
    mix_prob: float = 0.0
    # Per training scene, the probability that its modes come from the physics reference (model/physics.py,
    # computed from the batch's history) instead of the cached forecasters above: a third, much worse forecaster.
    physics_prob: float = 0.0
    # Per training scene, the probability that its modes come from `degraded_pred_dir` instead (drawn before the
    # physics reference): a degraded forecaster's modes, e.g. the baseline reading no lanes
    # (`srefiner predict-cache --view no-map`), so that the refiner learns to repair what such a forecaster misses.
    degraded_pred_dir: str = ""
    degraded_prob: float = 0.0
    # Validation also refines the physics reference's modes and logs them as physics_minJoint* (and
    # physics_input_minJoint*); best.pt is still chosen on the cached forecaster's modes.
    val_physics: bool = False
    # Knowledge distillation: a trained refiner checkpoint (any width) whose final refined modes the network
    # also regresses, every real agent and every mode, with this weight x their mean Euclidean distance (metres);
    # a narrower, cheaper network learns the teacher's whole mapping rather than only the winner's ground truth.
    teacher_checkpoint: str = ""
    distill_weight: float = 0.0
    # Start from these weights (a refiner checkpoint: best.pt / last.pt, its "model") instead of a fresh init; ignored
    # when --resume finds out_dir/last.pt. Records a fine-tuning recipe in the run's config.json.
    init_checkpoint: str = ""

    def __post_init__(self) -> None:
        if self.loss not in LOSSES:
            raise ValueError(f"loss must be one of {LOSSES}, got {self.loss!r}")
        if self.huber_mix < 0 or (self.huber_mix > 0 and self.loss == "huber"):
            raise ValueError(f"huber_mix {self.huber_mix} needs loss laplace or distance and a value >= 0")
        if self.marginal_weight < 0:
            raise ValueError(f"marginal_weight must be >= 0, got {self.marginal_weight}")
        if (self.loss == "laplace") != self.model.loss_scale:
            raise ValueError("loss=laplace and the network's loss_scale=true go together (the scale it learns)")
        if self.model.scale_head and not self.model.loss_scale:
            raise ValueError(
                "scale_head=true predicts the Laplace scale per sample: needs loss=laplace, loss_scale=true"
            )
        if not 0.0 <= self.mix_prob <= 1.0 or (self.mix_prob > 0 and not self.mix_pred_dir):
            raise ValueError(f"mix_prob {self.mix_prob} needs 0 <= mix_prob <= 1 and a mix_pred_dir")
        if not 0.0 <= self.mirror_prob <= 1.0:
            raise ValueError(f"mirror_prob must be in [0, 1], got {self.mirror_prob}")
        if self.mirror_prob > 0 and self.model.mode_embed_dim > 0:
            raise ValueError("mirror_prob > 0 cannot mirror a forecaster's per-mode embeddings (mode_embed_dim > 0)")
        if not 0.0 <= self.physics_prob <= 1.0:
            raise ValueError(f"physics_prob must be in [0, 1], got {self.physics_prob}")
        if not 0.0 <= self.degraded_prob <= 1.0 or (self.degraded_prob > 0 and not self.degraded_pred_dir):
            raise ValueError(
                f"degraded_prob {self.degraded_prob} needs 0 <= degraded_prob <= 1 and a degraded_pred_dir"
            )
        if self.distill_weight < 0 or (self.distill_weight > 0) != bool(self.teacher_checkpoint):
            raise ValueError(
                f"distill_weight {self.distill_weight} > 0 and a teacher_checkpoint go together (weight >= 0)"
            )
        if not 0.0 <= self.history_dropout <= 1.0:
            raise ValueError(f"history_dropout must be in [0, 1], got {self.history_dropout}")
        if self.model.mode_embed_dim > 0 and (
            self.mix_prob > 0
            or self.physics_prob > 0
            or self.degraded_prob > 0
            or self.augment_prob > 0
            or self.val_physics
        ):
            raise ValueError(
                "mode_embed_dim > 0 reads the embeddings of pred_dir's forecaster: mix_prob, physics_prob, "
                "degraded_prob, augment_prob and val_physics must be off (other modes have no matching embeddings)"
            )


REMOVED_KEYS = ("split",)  # never read; config.json files of runs before its removal still load


def load_config(path: str | Path, **overrides: Any) -> TrainConfig:
    """Read a TrainConfig JSON ({"model": {...}, ...}); non-None overrides replace top-level or model keys."""
    return load_train_config(TrainConfig, RefinerConfig, path, removed=REMOVED_KEYS, **overrides)


def config_to_dict(cfg: TrainConfig | RefinerConfig) -> dict[str, Any]:
    return asdict(cfg)


def refiner_config_from_dict(values: dict[str, Any]) -> RefinerConfig:
    return build(RefinerConfig, values)
