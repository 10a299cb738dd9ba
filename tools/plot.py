"""`srefiner plot`: one scene like the paper's Fig. 5 (lanes, history, baseline and refined modes, ground truth)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from model import io_spec
from model.cli_args import add_data_args
from model.paths import ARTIFACTS


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot", help="plot one scene with baseline and refined modes (PNG)")
    add_data_args(p)
    p.add_argument("--recording", required=True, help="LOCATION/vehicle_tracks_NNN or a track file path")
    p.add_argument("--window", type=int, required=True, help="window index in the recording (Scene.window)")
    p.add_argument("--out", type=Path, required=True, help="PNG file")
    p.add_argument("--model-dir", type=Path, default=ARTIFACTS)
    p.set_defaults(func=main)


def recording_name(arg: str) -> str:
    """'DIR/recorded_trackfiles/LOC/vehicle_tracks_000.csv.gz' or 'LOC/vehicle_tracks_000' -> the latter."""
    path = Path(arg)
    stem = path.name.split(".")[0]
    return f"{path.parent.name}/{stem}" if path.parent.name else stem


def find_scene(dataset, window: int):  # noqa: ANN001, ANN201
    windows = [dataset.scene_id(i)[1] for i in range(len(dataset))]
    if window not in windows:
        raise SystemExit(
            f"window {window} is not a scene (windows with >= {io_spec.MIN_SCORED_AGENTS} scored "
            f"agents: {windows[:10]}{' ...' if len(windows) > 10 else ''})"
        )
    return dataset[windows.index(window)]


def draw(ax, scene, baseline: np.ndarray, refined: np.ndarray | None) -> None:  # noqa: ANN001
    """Draw one scene; the best joint world (by minJointFDE of the refined or baseline modes) is bold."""
    for lane in scene.lanes:
        ax.plot(lane[:, 0], lane[:, 1], color="0.8", lw=0.8, zorder=0)
    s = scene.scored
    for a in np.nonzero(s)[0]:
        h = scene.hist_xy[a][scene.hist_mask[a]]
        ax.plot(h[:, 0], h[:, 1], color="k", lw=1.5)
        ax.plot(scene.fut_xy[a, :, 0], scene.fut_xy[a, :, 1], color="tab:green", lw=2, label="ground truth")
    sets = [(baseline, "tab:blue", "baseline")] + ([(refined, "tab:red", "SRefiner")] if refined is not None else [])
    for modes, color, name in sets:
        fde = np.linalg.norm(modes[s][:, :, -1] - scene.fut_xy[s][:, None, -1], axis=-1).mean(0)
        best = int(fde.argmin())
        for k in range(modes.shape[1]):
            for a in np.nonzero(s)[0]:
                ax.plot(
                    modes[a, k, :, 0],
                    modes[a, k, :, 1],
                    color=color,
                    lw=2.0 if k == best else 0.6,
                    alpha=1.0 if k == best else 0.35,
                    ls="-" if k == best else "--",
                    label=f"{name} (best world, FDE {fde[best]:.2f} m)"
                    if k == best and a == np.nonzero(s)[0][0]
                    else None,
                )
    pts = np.concatenate([scene.fut_xy[s].reshape(-1, 2), scene.hist_xy[s][scene.hist_mask[s]]])
    lo, hi = pts.min(0) - 15, pts.max(0) + 15
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    handles, labels = ax.get_legend_handles_labels()
    uniq = dict(zip(labels, handles, strict=True))
    ax.legend(uniq.values(), uniq.keys(), loc="best", fontsize=7)


def main(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from model.data.dataset import SceneDataset
    from model.data.scene import collate
    from tools.shipped_models import baseline_modes, load_baseline, load_refiner, refined_modes

    rec = recording_name(args.recording)
    scene = find_scene(SceneDataset(args.cache_dir, [rec], data_root=args.data_root), args.window)
    batch = collate([scene])
    base = baseline_modes(load_baseline(args.model_dir), batch)
    ref = load_refiner(args.model_dir)
    refined = refined_modes(ref, batch, base)[0] if ref is not None else None
    fig, ax = plt.subplots(figsize=(7, 7), dpi=120)
    draw(ax, scene, base[0], refined)
    scored = int(scene.scored.sum())
    title = f"{rec} window {args.window}\n{scored} scored agents, K = {io_spec.NUM_MODES} joint worlds"
    ax.set_title(title, fontsize=10)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(args.out, bbox_inches="tight")
    print(f"wrote {args.out}")
    return 0
