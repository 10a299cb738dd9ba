"""Pack what the next session needs to resume runs/crossfit3 exactly into artifacts/crossfit3_wip/ (same layout).

Every stage's folds.json, crossfit.json and, per fold, config.json, log.jsonl and oof.json (a finished stage's
oof.json is what makes scripts/crossfit_recipe.sh skip it); per fold, the inputs of its first missing output: the
unfinished stage's last.pt with its training state (exact resume), its epoch_E.pt files inside the averaging window
(stage 2: 33-40, stage 3: 7-10) and the checkpoint it started from (`--init-from`, read again at resume for its
network config and lineage) without training state; or what a missing average reads; or the finished fold_F.pt;
and the lines of RUNS/fold_F.log that are not progress bars. Run from the repository root:
    .venv/bin/python artifacts/bench/session24/scripts/pack_wip.py
Resume (next session): mkdir -p runs && cp -r artifacts/crossfit3_wip runs/crossfit3 (unless runs/crossfit3 is
still here, which is newer), then for F in 0 1 2:
    nohup nice -n 19 scripts/crossfit_recipe.sh F 1 >> runs/crossfit3/fold_F.log 2>&1 &
"""

import shutil
from pathlib import Path

from model.harness import load_checkpoint, save_checkpoint

SRC, DST = Path("runs/crossfit3"), Path("artifacts/crossfit3_wip")  # not .../runs/: .gitignore has runs/


def pack_fold(f: str) -> None:
    """The inputs of fold f's first missing output (s1 -> s2 -> s2 average -> s3 -> fold_f.pt)."""
    run = {n: SRC / f"s{n}" / f"fold_{f}" for n in (1, 2, 3)}
    avg2, final = run[2] / "avg.pt", SRC / f"fold_{f}.pt"
    done = {n: (run[n] / "oof.json").is_file() for n in (1, 2, 3)}
    if final.is_file():
        copy(final)
    elif (run[3] / "last.pt").is_file():  # in stage 3, or trained with its average missing
        copy(run[3] / "last.pt", *window(run[3], 7, 10))
        if not done[3]:
            weights_only(avg2)
    elif avg2.is_file():  # stage 3 not started
        copy(avg2)
    elif (run[2] / "last.pt").is_file():  # in stage 2, or trained with its average missing
        copy(run[2] / "last.pt", *window(run[2], 33, 40))
        if not done[2]:
            weights_only(run[1] / "last.pt")
    elif done[1]:  # stage 2 not started
        weights_only(run[1] / "last.pt")
    elif (run[1] / "last.pt").is_file():  # in stage 1
        copy(run[1] / "last.pt")


def window(run: Path, first: int, last: int) -> list[Path]:
    return [p for e in range(first, last + 1) if (p := run / f"epoch_{e}.pt").is_file()]


def copy(*paths: Path) -> None:
    for p in paths:
        dst = DST / p.relative_to(SRC)
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(p, dst)


def weights_only(src: Path) -> None:
    """`src` without its training state (a stage's `--init-from`, read again at resume for config and lineage)."""
    ck = load_checkpoint(src)
    meta = {k: v for k, v in ck["meta"].items() if k != "train_state"}
    save_checkpoint(DST / src.relative_to(SRC), ck["config"], ck["state_dict"], meta)


def main() -> None:
    if DST.exists():
        shutil.rmtree(DST)
    small = [
        "folds.json",
        "s*/folds.json",
        "s*/crossfit.json",
        "s*/fold_*/config.json",
        "s*/fold_*/log.jsonl",
        "s*/fold_*/oof.json",
    ]
    copy(*sorted(p for pattern in small for p in SRC.glob(pattern)))
    for f in sorted({p.name.split("_")[1] for p in SRC.glob("s1/fold_*")}):
        pack_fold(f)
    for log in sorted(SRC.glob("fold_*.log")):
        lines = log.read_text(errors="replace").replace("\r", "\n").splitlines()
        bars = ("it/s", "s/it", "rec/s", "s/rec", "?it")
        (DST / log.name).write_text(
            "\n".join(ln for ln in lines if ln.strip() and not any(b in ln for b in bars)) + "\n"
        )
    total = sum(p.stat().st_size for p in DST.rglob("*") if p.is_file())
    print(f"{DST}: {total / 2**20:.1f} MiB")


if __name__ == "__main__":
    main()
