"""ONNX export of contract-shaped modules, parity check, sidecar JSON, and the `srefiner export` CLI.

Expected builder interface (implemented by the network owners, imported lazily):

    model.baseline.network.build_from_checkpoint(path) -> (nn.Module, dict)
    model.refiner.network.build_from_checkpoint(path) -> (nn.Module, dict)

The module is in eval mode; its `forward` takes the contract inputs *in contract order* as positional
tensors (masks as torch.bool) and returns the contract outputs in order (the baseline a tuple
`(modes, mode_logits)`, the refiner the final refined modes `(B, A, K, T, 2)`), all in the scene frame.
The dict is metadata copied into the sidecar JSON (e.g. {"version": ..., "training_data": ...}).
"""

from __future__ import annotations

import argparse
import datetime
import json
import re
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from model import io_spec, paths
from model.cli_args import parse_settings
from model.io_spec import ModelContract, sha256_file
from model.onnx_reshape import fold_self_shaped_reshapes

OPSET = 17
# Semantic version of each shipped model: major = tensor contract (model/io_spec.py), minor = a retrained or
# re-architected network, patch = the same weights re-exported. The version string adds the training data
# and the export date as semver build metadata, e.g. "1.0.0+interaction-train.20261216".
MODEL_SEMVER = {"baseline": "1.0.3", "refiner": "0.10.4"}


def example_inputs(
    contract: ModelContract, scenes: int = 2, agents: int = 8, lanes: int = 16, seed: int = 0
) -> dict[str, np.ndarray]:
    """Random contract-shaped numpy inputs (scene frame, metres); the last scene is half padded."""
    rng = np.random.default_rng(seed)
    sizes = {"B": scenes, "A": agents, "L": lanes}
    out: dict[str, np.ndarray] = {}
    for spec in contract.inputs:
        shape = tuple(sizes[a] if isinstance(a, str) else a for a in spec.axes)
        if spec.dtype == "bool":
            out[spec.name] = np.ones(shape, dtype=bool)
        else:
            out[spec.name] = (rng.standard_normal(shape) * 10.0).astype(np.float32)
    for name, n in (("agent_mask", agents), ("lane_mask", lanes)):
        out[name][-1, max(1, n // 2) :] = False
    if "hist_mask" in out:
        out["hist_mask"][..., : io_spec.HIST_STEPS // 3] = False
    return out


def _to_torch(inputs: Mapping[str, np.ndarray], contract: ModelContract) -> tuple[Any, ...]:
    import torch

    return tuple(torch.from_numpy(np.ascontiguousarray(inputs[t.name])) for t in contract.inputs)


def export_onnx(
    module: Any,
    contract: ModelContract,
    example: Mapping[str, np.ndarray],
    path: str | Path,
    metadata: Mapping[str, Any],
) -> dict[str, Any]:
    """Export `module` to `path` (ONNX opset 17) with the contract's names and dynamic axes.

    Uses the TorchScript exporter (`dynamo=False`, still available in torch 2.13), simplifies the graph
    (`simplified`), runs `onnx.checker`, and writes `<path stem>.json` next to it. Returns the sidecar dict.
    """
    import onnx
    import torch

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    module.eval()
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # TorchScript-exporter deprecation and tracer warnings
        torch.onnx.export(
            module,
            _to_torch(example, contract),
            str(path),
            input_names=list(contract.input_names),
            output_names=[t.name for t in contract.outputs],
            dynamic_axes=contract.dynamic_axes(),
            opset_version=OPSET,
            dynamo=False,
        )
    proto = simplified(onnx.load(str(path)))
    _pin_static_output_dims(proto, contract)
    onnx.save(proto, str(path))
    onnx.checker.check_model(proto, full_check=True)
    names = ([i.name for i in proto.graph.input], [o.name for o in proto.graph.output])
    want = (list(contract.input_names), [t.name for t in contract.outputs])
    if names != want:  # the TorchScript exporter silently drops inputs that forward() does not use
        raise ValueError(f"{contract.name}: exported I/O {names} != contract {want} (unused inputs are dropped)")
    sidecar = sidecar_dict(contract, path, metadata)
    path.with_suffix(".json").write_text(json.dumps(sidecar, indent=2, sort_keys=True, default=str) + "\n")
    return sidecar


# onnx-simplifier passes left out: the batched MatMul + Add -> Reshape + Gemm + Reshape rewrite adds five shape
# nodes per linear layer on a rank >= 3 input (100 of the 888 nodes of refiner 0.6.0). Its one gain, the bias
# inside the Gemm, comes from running the MLPs on 2-D rows instead (`model.nn.rows.on_rows`); skipping it without
# that made a 64-agent refinement 8 % slower (docs/latency_history.md, session 8).
SKIPPED_SIMPLIFIER_PASSES = ("fuse_matmul_add_bias_into_gemm_batched",)


def simplified(proto: Any) -> Any:
    """The graph after onnx-simplifier (constant folding of the exporter's shape arithmetic; about 1/2 fewer nodes
    and 3-5 % less time per refiner inference on this machine), without `SKIPPED_SIMPLIFIER_PASSES`, then with
    the reshapes that compute their target from their own input given constant targets
    (`model.onnx_reshape`: 19 of the refiner's 34 dynamic reshapes, 57 fewer kernels); only the reshape pass when
    the simplifier cannot verify its result. Parity with torch is checked on the saved file either way."""
    import onnxsim

    out, ok = onnxsim.simplify(proto, skipped_optimizers=list(SKIPPED_SIMPLIFIER_PASSES))
    if ok:
        del out.graph.value_info[:]  # its intermediate shape annotations can be wrong (rank 0 for a 5-D tensor)
    else:
        out = proto
    fold_self_shaped_reshapes(out)
    return out


def _pin_static_output_dims(proto: Any, contract: ModelContract) -> None:
    """Write the contract's fixed output sizes (K, T, 2) into the graph outputs: the exporter can lose them
    behind gathers, and the service checks them at start. Parity tests guarantee the values."""
    specs = {t.name: t for t in contract.outputs}
    for out in proto.graph.output:
        spec = specs.get(out.name)
        dims = out.type.tensor_type.shape.dim
        if spec is None or len(dims) != len(spec.axes):
            continue
        for dim, axis in zip(dims, spec.axes, strict=True):
            if isinstance(axis, int):
                dim.Clear()
                dim.dim_value = axis
            elif not dim.HasField("dim_value"):
                dim.dim_param = axis


SEMVER = re.compile(r"(0|[1-9][0-9]*)\.(0|[1-9][0-9]*)\.(0|[1-9][0-9]*)")


def checked_semver(text: str) -> str:
    """`text` if it is MAJOR.MINOR.PATCH (ASCII digits, no leading zeros), else ValueError."""
    if not SEMVER.fullmatch(text):
        raise ValueError(f"version must be MAJOR.MINOR.PATCH (e.g. 0.8.0), got {text!r}")
    return text


def model_version(name: str, day: datetime.date | None = None, semver: str | None = None) -> str:
    """`<semver>+<training data tag>.<YYYYMMDD>` for a model exported on `day`; semver defaults to the shipped
    model's (MODEL_SEMVER). Raises ValueError unless semver is MAJOR.MINOR.PATCH."""
    from model.data.split import TRAINING_TAG

    semver = checked_semver(MODEL_SEMVER[name] if semver is None else semver)
    return f"{semver}+{TRAINING_TAG}.{(day or datetime.date.today()):%Y%m%d}"


def _semver_arg(text: str) -> str:
    try:
        return checked_semver(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def sidecar_dict(contract: ModelContract, path: Path, metadata: Mapping[str, Any]) -> dict[str, Any]:
    import torch

    return {
        "model": contract.name,
        "version": str(metadata.get("version") or model_version(contract.name)),
        "sha256": sha256_file(path),
        "onnx_file": path.name,
        "opset": OPSET,
        "torch_version": torch.__version__,
        "hist_steps": io_spec.HIST_STEPS,
        "fut_steps": io_spec.FUT_STEPS,
        "num_modes": io_spec.NUM_MODES,
        "dt": io_spec.DT,
        "tt_radius": io_spec.TT_RADIUS,
        "tl_radius": io_spec.TL_RADIUS,
        "lane_points": io_spec.LANE_POINTS,
        "training_data": metadata.get("training_data") or _training_data(),
        "metadata": {k: v for k, v in metadata.items() if k not in ("version", "training_data")},
    }


def _training_data() -> str:
    from model.data.split import TRAINING_DATA

    return TRAINING_DATA


def parity_max_abs_err(
    module: Any, contract: ModelContract, path: str | Path, inputs: Mapping[str, np.ndarray]
) -> float:
    """Max |onnxruntime - torch| over all outputs, on real-valued entries of the first output's mask."""
    import onnxruntime as ort
    import torch

    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    got = sess.run(None, contract.feeds(inputs))
    with torch.no_grad():
        ref = module(*_to_torch(inputs, contract))
    ref = ref if isinstance(ref, tuple | list) else (ref,)
    return max(float(np.max(np.abs(g - r.numpy()))) for g, r in zip(got, ref, strict=True))


def _export_one(
    kind: str,
    ckpt: Path,
    contract: ModelContract,
    out: Path,
    atol: float,
    overrides: dict | None = None,
    semver: str | None = None,
) -> None:
    import importlib

    version = model_version(kind, semver=semver)  # a malformed --version fails before the export
    builder = importlib.import_module(f"model.{kind}.network").build_from_checkpoint
    module, meta = builder(ckpt, overrides) if overrides else builder(ckpt)
    meta = {**meta, "version": version, "checkpoint": ckpt.name}
    meta.update({"inference_overrides": overrides} if overrides else {})
    example = example_inputs(contract, scenes=2, agents=8, lanes=16)
    onnx_path = out / f"{kind}.onnx"
    side = export_onnx(module, contract, example, onnx_path, meta)
    check = example_inputs(contract, scenes=3, agents=13, lanes=21, seed=1)
    err = parity_max_abs_err(module, contract, onnx_path, check)
    print(f"{kind}: {onnx_path} sha256={side['sha256'][:12]} parity max|err|={err:.2e}")
    if err > atol:
        raise SystemExit(f"{kind}: parity error {err:.2e} > {atol:.1e}")


def run(args: argparse.Namespace) -> int:
    import torch

    torch.set_num_threads(1)
    out = Path(args.out)
    if args.baseline_ckpt and args.refiner_ckpt and args.version:
        raise SystemExit("--version names one model: export the baseline and the refiner in separate calls")
    if args.baseline_ckpt:
        _export_one("baseline", Path(args.baseline_ckpt), io_spec.BASELINE_CONTRACT, out, args.atol, None, args.version)
    if args.refiner_ckpt:
        overrides = parse_settings(args.refiner_override, "--refiner-override")
        _export_one(
            "refiner", Path(args.refiner_ckpt), io_spec.REFINER_CONTRACT, out, args.atol, overrides, args.version
        )
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("export", help="export baseline/refiner checkpoints to ONNX + sidecar JSON")
    p.add_argument("--baseline-ckpt", help="baseline checkpoint (model.baseline.network.build_from_checkpoint)")
    p.add_argument("--refiner-ckpt", help="refiner checkpoint (model.refiner.network.build_from_checkpoint)")
    p.add_argument(
        "--refiner-override",
        action="append",
        default=[],
        metavar="KEY=JSON",
        help="inference-time change of the refiner (model.refiner.network.INFERENCE_OVERRIDES), e.g. "
        "topology=full_static: the topology computed once, measured in README 'Fast refinement'",
    )
    p.add_argument("--out", default=str(paths.ARTIFACTS), help="output directory (default: artifacts/)")
    p.add_argument("--atol", type=float, default=1e-3, help="max allowed onnxruntime-vs-torch abs error (m)")
    p.add_argument(
        "--version",
        type=_semver_arg,
        help="MAJOR.MINOR.PATCH of the one model exported (default: the shipped model's, "
        f"{MODEL_SEMVER}); the sidecar records <version>+<training data tag>.<export date>, the tag and the "
        "training data being this project's",
    )
    p.set_defaults(func=run)
