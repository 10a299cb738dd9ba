#!/usr/bin/env bash
# fill_cores.sh: what issue 13's arms need, started as soon as a core frees, then the arms themselves, unattended.
# Run beside the three `scripts/crossfit_recipe.sh F 1` processes (session 26). In order, one process at a time,
# nice 19:
#   1. when the first fold baseline (runs/crossfit3/fold_F.pt) exists: the shipped baseline's in-sample modes
#      (.cache/predictions/baseline, `srefiner predict-cache`, if missing) and the fold-0 export that eval_cand.sh reads
#   2. each fold's out-of-fold modes as soon as its fold_F.pt exists
#      (`srefiner crossfit --from-checkpoints runs/crossfit3 --fold F --pred-dir .cache/predictions/oof3`; the call
#      that completes the folds also writes the validation modes); output runs/crossfit3/from_checkpoints_F.txt
#   3. .cache/predictions/oof3/.done, then artifacts/bench/session25/scripts/after_folds.sh (which then skips the
#      predictions: the two arms, their exports and evaluations)
# Rerun after an interruption: finished steps are skipped (markers: fold_F.json in the prediction folder).
set -euo pipefail
cd "$(dirname "$0")/../../../.."
S=.venv/bin/srefiner
R=runs/crossfit3
P=.cache/predictions/oof3
ready() { [[ -f $R/fold_$1.pt && -f $R/folds.json ]]; }
until ready 0 || ready 1 || ready 2; do sleep 30; done
[[ -d .cache/predictions/baseline ]] || nice -n 19 $S predict-cache --threads 1
[[ -f /tmp/s16/fold0_export/baseline.onnx ]] ||
    nice -n 19 $S export --baseline-ckpt artifacts/crossfit/fold_0.pt --out /tmp/s16/fold0_export --version 0.0.1
left=(0 1 2)
while ((${#left[@]})); do
    rest=()
    for f in "${left[@]}"; do
        if [[ -f $P/fold_$f.json ]]; then
            continue
        elif ready "$f"; then
            nice -n 19 $S crossfit --folds 3 --from-checkpoints $R --fold "$f" --pred-dir $P --num-threads 1 \
                | tee $R/from_checkpoints_$f.txt
        else
            rest+=("$f")
        fi
    done
    left=("${rest[@]}")
    ((${#left[@]})) && sleep 30
done
grep -h '^{' $R/from_checkpoints_[012].txt > $R/from_checkpoints.txt
grep -q '"validation"' $R/from_checkpoints.txt || { echo "no validation modes written" >&2; exit 1; }
touch $P/.done
exec artifacts/bench/session25/scripts/after_folds.sh
