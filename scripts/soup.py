"""Weight interpolation ("model soup") of two refiner checkpoints of the same network, for issue 13's trade
between the baseline path and weak forecasters: w = (1 - a) * w_from + a * w_to for every shared tensor.

A tensor only `--to` has (e.g. a training-only `scale_head`) is taken from it; the config and meta are `--to`'s,
with the interpolation recorded in meta["soup"]. One run directory per `a` (`<out>/a<a>/last.pt` and `best.pt`)
so that `srefiner refiner-report --runs <out>/a* --checkpoint last` scores every point in one pass:

    .venv/bin/python scripts/soup.py --from 0.7.0.pt --to artifacts/refiner.pt --alphas 0,0.5,1 --out /tmp/soup
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from model.harness import load_checkpoint, save_checkpoint, shippable  # noqa: E402


def interpolate(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor], t: float) -> dict[str, torch.Tensor]:
    """(1 - t) * a + t * b over the keys of `b`; keys only in `b` are copied. Shapes must agree."""
    out = {}
    for k, vb in b.items():
        va = a.get(k)
        if va is None:
            out[k] = vb.clone()
        elif va.shape != vb.shape:
            raise SystemExit(f"{k}: shapes differ ({tuple(va.shape)} vs {tuple(vb.shape)}): not the same network")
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
    if set(a["state_dict"]) - set(b["state_dict"]):
        raise SystemExit(f"--from has tensors --to lacks: {sorted(set(a['state_dict']) - set(b['state_dict']))}")
    for t in (float(x) for x in args.alphas.split(",")):
        ckpt = shippable(b)
        meta = {**ckpt["meta"], "soup": {"from": str(args.src), "to": str(args.dst), "alpha": t}}
        sd = interpolate(a["state_dict"], b["state_dict"], t)
        for name in ("last.pt", "best.pt"):
            save_checkpoint(args.out / f"a{t:g}" / name, ckpt["config"], sd, meta)
        print(f"a={t:g} -> {args.out / f'a{t:g}'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
