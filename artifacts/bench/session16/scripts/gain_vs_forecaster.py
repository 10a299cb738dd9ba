"""Session 16 ad-hoc figure: the shipped refiner's relative minJointFDE change against the input forecaster's
minJointFDE, on the validation recordings (our `srefiner evaluate` reports, through ONNX), beside the paper's
published INTERACTION val pairs (SRefiner paper Table 1 as quoted in shared/docs/research/
interaction_data_and_metrics.md; official val split, not ours, so only the trend compares).
Usage: .venv/bin/python artifacts/bench/session16/scripts/gain_vs_forecaster.py OUT.png"""
import json, sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt

S = "artifacts/refiner_attempts/s16_w32_a05/eval_val_"  # the width-32 student's reports, same forecasters
STUDENT = [S + "baseline.json", S + "fold0_baseline.json", S + "baseline-no-map.json", S + "physics.json",
           S + "baseline-no-history.json"]
OURS = {  # label -> (report, seen in the refiner's training?)
    "shipped baseline": ("artifacts/eval_val.json", True),
    "fold-0 baseline (half the data)": ("artifacts/bench/session16/eval/eval_val_fold0_baseline_refined_by_0.10.0.json", True),
    "baseline without map": ("artifacts/eval_val_baseline_no_map.json", False),
    "physics reference": ("artifacts/eval_val_physics.json", True),
    "baseline without history": ("artifacts/eval_val_baseline_no_history.json", False),
}
PAPER = {"HPNet": (0.558, 0.548), "FJMP": (0.630, 0.579), "AutoBots": (0.683, 0.611)}  # (input, + SRefiner)

fig, ax = plt.subplots(figsize=(8.5, 4.8))
MARKERS = iter("ovDP*^sX")
for label, (path, seen) in OURS.items():
    r = json.load(open(path))
    b, f = r["baseline"]["minJointFDE"], r["refined"]["minJointFDE"]
    g = 100 * (f / b - 1)
    ax.scatter(b, g, marker=next(MARKERS), s=45, color="C0" if seen else "C1", zorder=3,
               label=f"{label} ({'seen' if seen else 'unseen'}): {b:.3f} m, {g:+.1f} %")
for i, path in enumerate(STUDENT):
    r = json.load(open(path))
    b, f = r["baseline"]["minJointFDE"], r["refined"]["minJointFDE"]
    ax.scatter(b, 100 * (f / b - 1), marker="o", s=30, facecolors="none", edgecolors="k", zorder=4,
               label=None if i else "width-32 student (s16_w32_a05), the same five forecasters")
for label, (b, f) in PAPER.items():
    g = 100 * (f / b - 1)
    ax.scatter(b, g, marker=next(MARKERS), s=45, color="C2", zorder=3, label=f"{label} + SRefiner (paper, official val): {b:.3f} m, {g:+.1f} %")
ax.legend(fontsize=7, loc="lower left")
ax.axhline(-5, color="grey", ls="--", lw=0.8)
ax.text(3.0, -5.4, "issue 13 target (-5 %)", fontsize=7, va="top", color="grey")
ax.set_xscale("log")
ax.set_xticks([0.5, 0.7, 1, 2, 3, 5], ["0.5", "0.7", "1", "2", "3", "5"])
ax.minorticks_off()
ax.set_xlabel("input forecaster's minJointFDE (m, log scale)")
ax.set_ylabel("refined minus input (%)")
ax.set_title("Refiners through ONNX on the validation recordings (filled: 0.10.0, hollow: width-32 student)\n"
             "blue: forecaster seen in training, orange: unseen, green: the paper's pairs (another split)", fontsize=9)
ax.grid(alpha=0.3)
fig.tight_layout()
fig.savefig(sys.argv[1], dpi=120)
