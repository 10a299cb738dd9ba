"""Weight interpolation ("model soup") of two refiner checkpoints of the same network, for issue 13's trade
between the baseline path and weak forecasters: w = (1 - a) * w_from + a * w_to for every shared tensor.

Both networks must have the same configuration (after defaults) apart from `scale_head`, which is training only;
a tensor only `--to` has (that head) is taken from it, and integer or boolean tensors must be equal. The config is
`--to`'s; the meta records the interpolation (meta["soup"]) and keeps no training figures of either end. One run
directory per `a` (`<out>/a<a>/last.pt` and `best.pt`), so that `srefiner refiner-report --runs <out>/a* --checkpoint
last` scores every point in one pass:

    .venv/bin/python scripts/soup.py --from 0.7.0.pt --to artifacts/refiner.pt --alphas 0,0.5,1 --out /tmp/soup
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import asdict
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from model.harness import load_checkpoint, save_checkpoint  # noqa: E402
from model.refiner.config import refiner_config_from_dict  # noqa: E402

TRAINING_ONLY = ("scale_head",)  # config keys that do not change forward()


def interpolate(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor], t: float) -> dict[str, torch.Tensor]:
    """(1 - t) * a + t * b over the keys of `b`; keys only in `b` are copied. Shapes must agree."""
    out = {}
    for k, vb in b.items():
        va = a.get(k)
        if va is None:
            out[k] = vb.clone()
        elif va.shape != vb.shape:
            raise SystemExit(f"{k}: shapes differ ({tuple(va.shape)} vs {tuple(vb.shape)}): not the same network")
        elif not vb.is_floating_point():
            if not torch.equal(va, vb):
                raise SystemExit(f"{k}: a non-floating tensor that differs between the checkpoints")
            out[k] = vb.clone()
        else:
            out[k] = ((1.0 - t) * va.double() + t * vb.double()).to(vb.dtype)
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--from", dest="src", type=Path, required=True, help="checkpoint at a = 0")
    p.add_argument("--to", dest="dst", type=Path, required=True, help="checkpoint at a = 1")
    p.add_argument("--alphas", required=True, help="comma-separated interpolation weights, e.g. 0,0.5,1")
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    a, b = load_checkpoint(args.src), load_checkpoint(args.dst)
    try:
        ca, cb = (asdict(refiner_config_from_dict(c["config"])) for c in (a, b))
    except ValueError as e:
        raise SystemExit(f"not two refiner checkpoints: {e}") from e
    differ = sorted(k for k in ca if ca[k] != cb[k] and k not in TRAINING_ONLY)
    if differ:
        raise SystemExit(f"the networks differ in {differ}: weights of different networks do not interpolate")
    if set(a["state_dict"]) - set(b["state_dict"]):
        raise SystemExit(f"--from has tensors --to lacks: {sorted(set(a['state_dict']) - set(b['state_dict']))}")
    for t in (float(x) for x in args.alphas.split(",")):
        meta = {"soup": {"from": str(args.src), "to": str(args.dst), "alpha": t}}
        sd = interpolate(a["state_dict"], b["state_dict"], t)
        for name in ("last.pt", "best.pt"):
            save_checkpoint(args.out / f"a{t:g}" / name, b["config"], sd, meta)
        print(f"a={t:g} -> {args.out / f'a{t:g}'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
