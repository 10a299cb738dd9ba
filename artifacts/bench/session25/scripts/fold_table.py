"""fold_table.py [RUNS]: the k = 3 full-recipe fold baselines' held-out figures, stage by stage, as a markdown table.

Reads RUNS/s{1,2,3}/fold_F/oof.json (written by `srefiner crossfit --fold F` when a stage ends: the stage's winner
on its whole held-out fold) and, for unfinished stages, the last epoch record of log.jsonl (the 1,000-scene
monitor, marked "monitor"). RUNS defaults to runs/crossfit3 (scripts/crossfit_recipe.sh)."""

import json
import sys
from pathlib import Path

from model.curves import epoch_records

runs = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/crossfit3")
KEYS = ("minJointADE", "minJointFDE", "minJointMR", "minJointMR_paper")
print("| fold | stage | epochs | scenes | " + " | ".join(KEYS) + " |")
print("|---" * (4 + len(KEYS)) + "|")
for fold in range(3):
    for stage in (1, 2, 3):
        d = runs / f"s{stage}" / f"fold_{fold}"
        if (d / "oof.json").is_file():
            r = json.loads((d / "oof.json").read_text())
            h, what = r["held_out"], f"{r['epochs']} (held-out fold)"
        elif (d / "log.jsonl").is_file():
            try:
                last = epoch_records(d)[-1]
            except SystemExit:  # no validated epoch yet
                continue
            h, what = last, f"{last['epoch']} so far (monitor)"
        else:
            continue
        vals = " | ".join(f"{h[k]:.4f}" for k in KEYS)
        print(f"| {fold} | {stage} | {what} | {int(h['scenes'])} | {vals} |")
