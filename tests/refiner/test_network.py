"""SRefiner forward: masking, equivariance, ablation switches, overfitting real scenes."""

from __future__ import annotations

import copy
import math
from collections import Counter

import numpy as np
import pytest
import torch

from model.nn.embedding import MLP, FourierEmbedding
from model.nn.geometry import rotate, rotate_inv, rotation
from model.refiner.config import TOPOLOGIES, RefinerConfig
from model.refiner.loss import refinement_loss
from model.refiner.network import PATH_FRAME_BIAS_M, SRefiner, path_frame
from model.refiner.train import INPUTS


def model_args(x: dict[str, torch.Tensor]) -> tuple[torch.Tensor, ...]:
    return tuple(x[k] for k in INPUTS)


def _model(topology: str = "full", **kw) -> SRefiner:
    torch.manual_seed(0)
    return SRefiner(RefinerConfig(topology=topology, dropout=0.0, **kw)).eval()


def _pad(x: dict[str, torch.Tensor], agents: int, lanes: int) -> dict[str, torch.Tensor]:
    """Append padded (zero, masked) agents and lanes."""
    out = dict(x)
    for k in ("modes", "hist_xy", "hist_mask", "pose", "agent_mask"):
        out[k] = torch.cat([x[k], torch.zeros(x[k].shape[0], agents, *x[k].shape[2:], dtype=x[k].dtype)], 1)
    for k in ("lanes", "lane_attr", "lane_mask"):
        out[k] = torch.cat([x[k], torch.zeros(x[k].shape[0], lanes, *x[k].shape[2:], dtype=x[k].dtype)], 1)
    return out


def test_output_shape_and_first_iteration_is_a_refinement(real_inputs):
    x = real_inputs
    out = _model()(*model_args(x))
    b, a, k, t, _ = x["modes"].shape
    assert out.shape == (3, b, a, k, t, 2)
    assert torch.isfinite(out).all()
    assert (out[0] - x["modes"]).abs().amax() > 0  # the refiner actually moves the modes


@pytest.mark.parametrize(
    ("topology", "context", "tt_attention", "preselect_stride"),
    [
        *((t, False, "edge_keys", 10) for t in TOPOLOGIES),
        ("full", True, "edge_keys", 10),
        ("full_static", True, "edge_bias", 10),
        ("full_static", True, "edge_bias", 0),  # lanes once per agent, broadcast over the modes
        ("softbraid_tt", False, "edge_bias", 0),  # the same without the lambda term (no tl_lambda)
    ],
)
def test_padded_agents_and_lanes_do_not_change_real_outputs(
    real_inputs, topology, context, tt_attention, preselect_stride
):
    model = _model(topology, context=context, tt_attention=tt_attention, preselect_stride=preselect_stride)
    x = real_inputs
    with torch.no_grad():
        ref = model(*model_args(x))
        got = model(*model_args(_pad(x, agents=4, lanes=7)))
    m = x["agent_mask"]
    a = m.shape[1]
    torch.testing.assert_close(got[:, :, :a][:, m], ref[:, m], atol=1e-5, rtol=0)
    assert torch.isfinite(got).all()


@pytest.mark.parametrize(
    ("topology", "context", "tt_attention", "preselect_stride"),
    [
        ("full", False, "edge_keys", 10),
        ("braid", False, "edge_keys", 10),
        ("full", True, "edge_keys", 10),
        ("full", True, "edge_bias", 10),
        ("full_static", True, "edge_bias", 0),
    ],
)
def test_rotating_and_translating_the_scene_rotates_and_translates_the_result(
    real_inputs, topology, context, tt_attention, preselect_stride
):
    model = _model(topology, context=context, tt_attention=tt_attention, preselect_stride=preselect_stride)
    assert _equivariance_error(model, real_inputs) < 1e-9


def _equivariance_error(model: SRefiner, x: dict[str, torch.Tensor]) -> float:
    """Max |refine(move(scene)) - move(refine(scene))| over real agents (metres) for a rotation + translation,
    in float64: equivariance is exact up to rounding, and float32 rounding (which differs between CPUs' kernels)
    can flip a near-tie of the topology's argmins and move an output by a few 0.1 mm."""
    model = copy.deepcopy(model).double().eval()
    x = {k: v.double() if v.is_floating_point() else v for k, v in x.items()}
    phi, shift = 1.1, torch.tensor([37.0, -21.0], dtype=torch.float64)
    r = rotation(torch.tensor(phi, dtype=torch.float64))
    move = lambda p: rotate(p, r) + shift  # noqa: E731
    moved = {**x, "modes": move(x["modes"]), "lanes": move(x["lanes"]), "hist_xy": move(x["hist_xy"])}
    moved["pose"] = torch.cat([move(x["pose"][..., :2]), x["pose"][..., 2:] + phi], -1)
    with torch.no_grad():
        ref, got = model(*model_args(x))[-1], model(*model_args(moved))[-1]
    m = x["agent_mask"]
    return float((got[m] - move(ref)[m]).abs().max())


@pytest.mark.parametrize(
    ("topology", "tt_attention"), [*((t, "edge_keys") for t in TOPOLOGIES), ("braid", "edge_bias")]
)
def test_each_ablation_runs_forward_and_backward(real_inputs, topology, tt_attention):
    torch.manual_seed(0)
    model = SRefiner(RefinerConfig(topology=topology, tt_attention=tt_attention)).train()
    x = real_inputs
    out = model(*model_args(x))
    loss = refinement_loss(out, x["fut_xy"], x["fut_mask"], x["agent_mask"], x["scored"])
    loss.backward()
    grads = [p.grad for p in model.parameters()]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)
    assert sum(float(g.abs().sum()) for g in grads) > 0


def test_static_topology_differs_from_progressive(real_inputs):
    x = real_inputs
    full, static = _model("full"), _model("full_static")
    static.load_state_dict(full.state_dict())
    with torch.no_grad():
        a, b = full(*model_args(x)), static(*model_args(x))
    torch.testing.assert_close(a[0], b[0])  # iteration 1 uses Y0 in both
    assert (a[-1] - b[-1]).abs().amax() > 1e-6


def test_overfits_a_few_real_scenes(real_scenes, inputs_of):
    x = inputs_of(real_scenes[:4])
    torch.manual_seed(0)
    model = SRefiner(RefinerConfig(dropout=0.0)).train()
    opt = torch.optim.AdamW(model.parameters(), lr=2e-3)
    losses = []
    for _ in range(60):
        loss = refinement_loss(model(*model_args(x)), x["fut_xy"], x["fut_mask"], x["agent_mask"], x["scored"])
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert math.isfinite(losses[-1])
    assert losses[-1] < 0.5 * losses[0], losses[::10]


def _without_history(x: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Only the present step valid (what a Refine request without history_xy becomes), garbage elsewhere."""
    out = dict(x)
    out["hist_mask"] = torch.zeros_like(x["hist_mask"])
    out["hist_mask"][..., -1] = x["agent_mask"]
    out["hist_xy"] = torch.where(out["hist_mask"][..., None], x["hist_xy"], torch.full_like(x["hist_xy"], 1e4))
    return out


def test_context_refiner_reads_history_and_ignores_masked_steps(real_inputs):
    model = _model(context=True, heads=8, layers_per_iter=2, shared_iterations=False)
    x = real_inputs
    no_hist = _without_history(x)
    zeroed = dict(no_hist, hist_xy=torch.where(no_hist["hist_mask"][..., None], x["hist_xy"], 0.0))
    with torch.no_grad():
        full, blind, blind_zero = (model(*model_args(v))[-1] for v in (x, no_hist, zeroed))
    m = x["agent_mask"]
    assert torch.isfinite(blind).all()
    torch.testing.assert_close(blind[m], blind_zero[m], atol=1e-5, rtol=0)  # masked steps are never read
    assert (full[m] - blind[m]).abs().amax() > 1e-4  # the history does change the refinement


def test_context_free_refiner_ignores_history(real_inputs):
    model = _model()
    x = real_inputs
    with torch.no_grad():
        a, b = model(*model_args(x))[-1], model(*model_args(_without_history(x)))[-1]
    torch.testing.assert_close(a, b, atol=0, rtol=0)


def test_layers_per_iteration_must_be_positive():
    with pytest.raises(ValueError, match="layers_per_iter"):
        RefinerConfig(layers_per_iter=0)


def test_embedding_aware_refiner_reads_the_mode_embeddings(real_inputs):
    model = _model(context=True, mode_embed_dim=16)
    x = real_inputs
    b, a, k = x["modes"].shape[:3]
    emb = torch.randn(b, a, k, 16, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        one, two = model(*model_args(x), mode_embed=emb)[-1], model(*model_args(x), mode_embed=2 * emb)[-1]
    m = x["agent_mask"]
    assert torch.isfinite(one).all() and (one[m] - two[m]).abs().amax() > 1e-4
    with pytest.raises(ValueError, match="mode_embed"):
        model(*model_args(x))


def test_a_context_refiner_warm_starts_the_embedding_aware_variant_exactly(real_inputs):
    """init_checkpoint from a refiner without embeddings: the new input starts as a zero residual."""
    from model.refiner.train import load_init_weights

    base = _model(context=True)
    x = real_inputs
    b, a, k = x["modes"].shape[:3]
    emb = torch.randn(b, a, k, 16, generator=torch.Generator().manual_seed(0))
    variant = _model(context=True, mode_embed_dim=16)
    load_init_weights(variant, base.state_dict())
    with torch.no_grad():
        want, got = base(*model_args(x))[-1], variant(*model_args(x), mode_embed=emb)[-1]
    torch.testing.assert_close(got, want, rtol=0, atol=0)
    assert any(p.abs().sum() > 0 for p in variant.embed_in.parameters())  # only its last layer is zeroed
    with pytest.raises(ValueError, match="does not fit"):
        load_init_weights(_model(context=True, dim=32), base.state_dict())
    with pytest.raises(ValueError, match="unexpected"):
        load_init_weights(base, variant.state_dict())


def test_a_refiner_warm_starts_a_scale_head_variant_at_its_own_outputs_and_scale(real_inputs):
    """init_checkpoint without a per-sample scale head: loading accepts it, zeroes the head's last layer (a zero
    offset to the checkpoint's per-step scale) and keeps every shared weight, so the outputs are the checkpoint's."""
    from model.refiner.train import load_init_weights

    base = _model(context=True, loss_scale=True)
    variant = _model(context=True, loss_scale=True, scale_head=True)
    with torch.no_grad():
        variant.scale_head[-1].bias.fill_(1.0)  # what loading must reset
    load_init_weights(variant, base.state_dict())
    with torch.no_grad():
        want = base(*model_args(real_inputs))
        got, scale = variant(*model_args(real_inputs), with_scale=True)
    torch.testing.assert_close(got, want, rtol=0, atol=0)
    assert scale.shape == got.shape[:-1] and scale.abs().amax() == 0
    assert any(p.abs().sum() > 0 for p in variant.scale_head.parameters())  # only its last layer is zeroed


def test_embedding_aware_training_refuses_modes_without_embeddings():
    from model.refiner.config import TrainConfig

    with pytest.raises(ValueError, match="mode_embed_dim"):
        TrainConfig(model=RefinerConfig(mode_embed_dim=128), mix_pred_dir="x", mix_prob=0.5)


@pytest.mark.parametrize("mode_attention", [False, True])
def test_modes_interact_only_with_mode_attention(real_inputs, mode_attention):
    model = _model(context=True, mode_attention=mode_attention)
    x = real_inputs
    moved = dict(x, modes=x["modes"].clone())
    moved["modes"][:, :, 1] += 3.0  # move mode 1 of every agent
    with torch.no_grad():
        a, b = model(*model_args(x))[-1], model(*model_args(moved))[-1]
    m = x["agent_mask"]
    change = (a[m][:, 0] - b[m][:, 0]).abs().amax().item()  # mode 0 of every real agent
    assert (change > 1e-4) if mode_attention else (change == 0.0)


def test_the_config_cannot_change_the_tensor_contract():

    with pytest.raises(ValueError, match="tensor contract"):
        RefinerConfig(fut_steps=20)
    with pytest.raises(ValueError, match="tensor contract"):
        RefinerConfig(modes=3)


def test_fourier_linear_is_the_linear_layer_of_the_fourier_features():
    """The trajectory encoder's first layer without the (..., 60 * 13) feature tensor: same values, gradients."""
    torch.manual_seed(0)
    pe = FourierEmbedding(6, in_features=60)
    layer = torch.nn.Linear(60 * pe.expansion, 32)
    x = (torch.randn(2, 5, 6, 60) * 40.0).requires_grad_(True)  # metres, up to ~150 m from the agent
    fused, plain = pe.linear(x, layer), layer(pe(x))
    assert torch.allclose(fused, plain, atol=2e-5, rtol=1e-5)
    g_fused = torch.autograd.grad(fused.square().sum(), (x, layer.weight, layer.bias))
    g_plain = torch.autograd.grad(plain.square().sum(), (x, layer.weight, layer.bias))
    for a, b in zip(g_fused, g_plain, strict=True):
        assert torch.allclose(a, b, atol=1e-3, rtol=1e-4)
    with pytest.raises(ValueError, match="in_features=60"):
        FourierEmbedding(6).linear(x, layer)
    with pytest.raises(ValueError, match="reads 780 features, not 60 x 9"):
        FourierEmbedding(4, in_features=60).linear(x, layer)


def test_mlps_run_on_rows_with_the_same_values_and_keep_dynamic_sizes_in_onnx(tmp_path):
    """MLP.forward flattens its input to (N, C) rows (one Gemm per Linear in onnxruntime); an MLP exported and
    simplified as the shipped models are still accepts other leading sizes than the example's."""
    import warnings

    import onnx
    import onnxruntime as ort

    from model.export import simplified

    torch.manual_seed(0)
    mlp = MLP((11, 16, 8)).eval()
    x = torch.randn(2, 3, 5, 5, 11)
    assert torch.allclose(mlp(x), mlp[3](mlp[2](mlp[1](mlp[0](x)))), atol=1e-6)
    path = tmp_path / "mlp.onnx"
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # TorchScript-exporter deprecation
        axes = {"x": {0: "b", 1: "a", 2: "i", 3: "j"}}
        torch.onnx.export(mlp, (x,), str(path), input_names=["x"], dynamic_axes=axes, dynamo=False)
    proto = simplified(onnx.load(str(path)))
    ops = Counter(n.op_type for n in proto.graph.node)
    assert ops["Gemm"] == 2 and ops["MatMul"] == 0 and ops["Add"] == 0  # both biases inside 2-D products
    assert sum(ops.values()) <= 2 + 2 + 5, ops  # + LayerNorm, ReLU + Flatten, Shape, Slice, Concat, Reshape
    other = torch.randn(3, 7, 2, 4, 11)
    got = ort.InferenceSession(proto.SerializeToString(), providers=["CPUExecutionProvider"]).run(
        None, {"x": other.numpy()}
    )[0]
    assert got.shape == (3, 7, 2, 4, 8)
    assert np.abs(got - mlp(other).detach().numpy()).max() < 1e-5


def test_segments_refine_piecewise_with_padding_invariance_equivariance_and_gradients(real_inputs):
    """segments=3: per iteration three stages, each on the topology of its 10 steps and writing their deltas."""
    torch.manual_seed(0)
    cfg = RefinerConfig(
        topology="full",
        context=True,
        tt_attention="edge_bias",
        segments=3,
        shared_iterations=False,
        loss_scale=True,
        scale_head=True,
        dropout=0.0,
    )
    model = SRefiner(cfg).eval()
    assert len(model.stages) == cfg.iters * 3 and model.head[-1].out_features == 10 * 2
    x = real_inputs
    b, a, k, t, _ = x["modes"].shape
    with torch.no_grad():
        out, scales = model(*model_args(x), with_scale=True)
        padded = model(*model_args(_pad(x, agents=4, lanes=7)))
    assert out.shape == (cfg.iters, b, a, k, t, 2) and scales.shape == (cfg.iters, b, a, k, t)
    m = x["agent_mask"]
    torch.testing.assert_close(padded[:, :, :a][:, m], out[:, m], atol=1e-5, rtol=0)
    assert _equivariance_error(model, x) < 1e-9
    model.train()
    out, scales = model(*model_args(x), with_scale=True)
    log_scale = model.log_scale
    assert log_scale is not None
    refinement_loss(
        out, x["fut_xy"], x["fut_mask"], x["agent_mask"], x["scored"], log_scale=log_scale, sample_log_scale=scales
    ).backward()
    unused = {n for n, p in model.named_parameters() if p.grad is None or not p.grad.abs().sum() > 0}
    # every stage of every (iteration, segment) and the segment embedding learn; the scale head's last layer
    # starts at zero, so only it gets a gradient on the first step
    assert unused == {f"scale_head.{i}.{w}" for i in (0, 1) for w in ("weight", "bias")}, unused


def test_segments_must_divide_the_horizon():
    with pytest.raises(ValueError, match="segments must divide the 30 future steps"):
        RefinerConfig(segments=7)
    assert RefinerConfig(segments=5).segments == 5


def test_path_frame_is_each_steps_direction_of_travel_and_the_heading_when_standing():
    ys = torch.tensor([0.0, 1.0, 0.0, 2.0, -1.0, 2.0])  # 1 m to the left (+y), again, then 1 m back (-x)
    stand = torch.zeros(6)  # an agent that does not move
    got = path_frame(torch.stack([ys, stand]))
    bias = PATH_FRAME_BIAS_M
    want = torch.tensor([[bias, 1.0], [bias, 1.0], [bias - 1.0, 0.0]])
    torch.testing.assert_close(got[0], want / want.norm(dim=-1, keepdim=True))
    torch.testing.assert_close(got[1], torch.tensor([[1.0, 0.0]] * 3))


def test_deltas_in_the_path_frame_keep_padding_invariance_and_equivariance(real_inputs):
    model = _model("full_static", context=True, tt_attention="edge_bias", delta_frame="path")
    agent = _model("full_static", context=True, tt_attention="edge_bias")
    x = real_inputs
    with torch.no_grad():
        out = model(*model_args(x))
        padded = model(*model_args(_pad(x, agents=4, lanes=7)))
        same_weights = agent(*model_args(x))
    m, a = x["agent_mask"], x["agent_mask"].shape[1]
    torch.testing.assert_close(padded[:, :, :a][:, m], out[:, m], atol=1e-5, rtol=0)
    assert _equivariance_error(model, x) < 1e-9
    assert (out - same_weights)[:, m].abs().amax() > 1e-4  # the same network, its deltas turned per step
    with pytest.raises(ValueError, match="delta_frame must be one of"):
        RefinerConfig(delta_frame="lane")


def test_path_frame_deltas_move_each_step_along_its_direction_of_travel(real_inputs):
    """A head that outputs (along, across) = (1 m, 0) for every step moves each waypoint 1 m along path_frame of the
    input modes, in the scene frame: fails if the per-step rotation (`rotation_of`) turns the other way."""
    model = _model("full_static", context=True, tt_attention="edge_bias", delta_frame="path", iters=1)
    piece = model.head[-1].bias.shape[0]
    with torch.no_grad():
        model.head[-1].weight.zero_()
        model.head[-1].bias.copy_(torch.tensor([1.0, 0.0]).repeat(piece // 2))
        out = model(*model_args(real_inputs))[0]
    x = real_inputs
    rot = rotation(x["pose"][..., 2])[:, :, None, None]
    local = rotate_inv(x["modes"] - x["pose"][:, :, None, None, :2], rot)
    direction = path_frame(local.flatten(-2))  # (B, A, K, T, 2) agent frame
    want = rotate(direction, rot)  # unit steps along the travel direction, scene frame
    m = x["agent_mask"]
    assert direction[m][..., 1].abs().amax() > 0.1  # the modes turn away from the heading: a sign error would show
    torch.testing.assert_close((out - x["modes"])[m], want[m], atol=1e-4, rtol=0)


@pytest.mark.parametrize("tt_attention", ["edge_keys", "edge_bias"])
def test_the_tt_keys_are_the_edge_mlp_or_its_hidden_layers_for_the_folding_attention(real_inputs, tt_attention):
    """Edge-keys attention adds tt_phi(sigma) to the keys; edge-bias attention gets tt_phi without its last Linear
    and folds that Linear into its pair projection (`EdgeBiasSelfAttention.pair_terms(..., after=)`)."""
    from model.refiner import topology as topo

    model = _model("full_static", context=True, tt_attention=tt_attention)
    x = real_inputs
    origin, rot = x["pose"][..., :2], rotation(x["pose"][..., 2])
    table = topo.lane_table(x["lanes"], x["lane_attr"], x["lane_mask"], 16)
    kin = topo.kinematics(x["modes"], origin, model.cfg.dt)
    with torch.no_grad():
        tt_edge = model._topology(kin, origin, rot, table, x["agent_mask"], None)[0]
        feat = topo.traj_traj(kin, rot).feat
        full, hidden = model.tt_phi(feat), model.tt_phi.hidden(feat)
    assert not torch.allclose(full, hidden)
    torch.testing.assert_close(tt_edge, full if tt_attention == "edge_keys" else hidden, rtol=0, atol=0)


def test_present_pose_lanes_export_with_torch_parity(real_inputs, tmp_path):
    """preselect_stride=0 (one set of lanes per agent, broadcast over its modes) exports and matches torch at sizes
    other than the export example's."""
    from model import io_spec
    from model.export import example_inputs, export_onnx, parity_max_abs_err
    from model.refiner.network import ExportWrapper

    torch.manual_seed(0)
    module = ExportWrapper(
        SRefiner(RefinerConfig(topology="full_static", context=True, dim=16, heads=2, dropout=0.0, preselect_stride=0))
    ).eval()
    path = tmp_path / "refiner.onnx"
    contract = io_spec.REFINER_CONTRACT
    export_onnx(module, contract, example_inputs(contract), path, {"version": "0.0.1", "training_data": "x"})
    for b, a, lanes in ((1, 1, 1), (2, 9, 30)):
        assert parity_max_abs_err(module, contract, path, example_inputs(contract, b, a, lanes, seed=b)) < 1e-4
