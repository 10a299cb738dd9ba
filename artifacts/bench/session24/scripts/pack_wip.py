"""Pack what the next session needs to resume runs/crossfit3 exactly into artifacts/crossfit3_wip/ (same layout).

Per fold: every stage's config.json, log.jsonl and oof.json (a finished stage's oof.json is what makes
scripts/crossfit_recipe.sh skip it); the unfinished stage's last.pt with its training state (exact resume);
the checkpoint that stage was started from (`--init-from`, read again at resume for its network config and
lineage), without training state; epoch_E.pt files inside an averaging window (stage 2: 33-40, stage 3: 7-10);
RUNS/sN/folds.json and crossfit.json; and the non-progress-bar lines of RUNS/fold_F.log. Run from the repository root:
    .venv/bin/python artifacts/bench/session24/scripts/pack_wip.py
Resume (next session): mkdir -p runs && cp -r artifacts/crossfit3_wip runs/crossfit3 (unless runs/crossfit3 is
still here, which is newer), then scripts/crossfit_recipe.sh F 1 for F in 0 1 2, one process each.
"""

import shutil
from pathlib import Path

from model.harness import load_checkpoint, save_checkpoint

SRC, DST = Path("runs/crossfit3"), Path("artifacts/crossfit3_wip")  # not .../runs/: .gitignore has runs/
WINDOWS = {"s2": range(33, 41), "s3": range(7, 11)}
INIT = {"s2": "s1/fold_{f}/last.pt", "s3": "s2/fold_{f}/avg.pt"}


def weights_only(src: Path, dst: Path) -> None:
    ck = load_checkpoint(src)
    meta = {k: v for k, v in ck["meta"].items() if k != "train_state"}
    save_checkpoint(dst, ck["config"], ck["state_dict"], meta)


def main() -> None:
    if DST.exists():
        shutil.rmtree(DST)
    for stage in sorted(p for p in SRC.iterdir() if p.is_dir()):
        for name in ("folds.json", "crossfit.json"):
            if (stage / name).is_file():
                (DST / stage.name).mkdir(parents=True, exist_ok=True)
                shutil.copy2(stage / name, DST / stage.name / name)
        for run in sorted(stage.glob("fold_*")):
            out = DST / stage.name / run.name
            out.mkdir(parents=True, exist_ok=True)
            for name in ("config.json", "log.jsonl", "oof.json"):
                if (run / name).is_file():
                    shutil.copy2(run / name, out / name)
            if (run / "oof.json").is_file():
                continue  # finished: the next stage's init is packed with that stage
            f = run.name.split("_")[1]
            shutil.copy2(run / "last.pt", out / "last.pt")
            for e in WINDOWS.get(stage.name, ()):
                if (run / f"epoch_{e}.pt").is_file():
                    shutil.copy2(run / f"epoch_{e}.pt", out / f"epoch_{e}.pt")
            if stage.name in INIT:
                init = INIT[stage.name].format(f=f)
                weights_only(SRC / init, DST / init)
    for log in sorted(SRC.glob("fold_*.log")):
        lines = log.read_text(errors="replace").replace("\r", "\n").splitlines()
        kept = [ln for ln in lines if ln.strip() and "it/s" not in ln and "s/it" not in ln and "rec/s" not in ln
                and "s/rec" not in ln and "?it" not in ln]
        (DST / log.name).write_text("\n".join(kept) + "\n")
    total = sum(p.stat().st_size for p in DST.rglob("*") if p.is_file())
    print(f"{DST}: {total / 2**20:.1f} MiB")


if __name__ == "__main__":
    main()
