#!/usr/bin/env bash
# after_folds.sh: issue 13's last untried input, from the finished fold baselines to the A/B table, unattended.
# Run when runs/crossfit3/fold_{0,1,2}.pt exist (scripts/crossfit_recipe.sh F for F in 0 1 2); idempotent: run it
# again after an interruption (the predictions are redone only if their marker is missing; the fine-tunes resume).
#   1. the out-of-fold modes of every training scene from the three fold baselines -> .cache/predictions/oof3
#      (the shipped baseline's in-sample modes, .cache/predictions/baseline, must exist: `srefiner predict-cache`)
#   2. the two refiner arms of artifacts/bench/session24/scripts/oof3_ab.sh (oof3, oof3_only) in parallel, one core
#      each; the control arm ran in session 25 (runs/oof3_ab_control, `srefiner evaluate` reports in
#      artifacts/bench/session25/control/)
#   3. every arm's best.pt exported and evaluated on the validation recordings through ONNX
#      (artifacts/bench/session17/scripts/eval_cand.sh; /tmp/val_root and /tmp/s16/fold0_export as its header says)
set -euo pipefail
cd "$(dirname "$0")/../../../.."
S=.venv/bin/srefiner
for f in 0 1 2; do [[ -f runs/crossfit3/fold_$f.pt ]] || { echo "runs/crossfit3/fold_$f.pt missing" >&2; exit 2; }; done
[[ -d .cache/predictions/baseline ]] || $S predict-cache
if [[ ! -f .cache/predictions/oof3/.done ]]; then
    $S crossfit --folds 3 --from-checkpoints runs/crossfit3 --pred-dir .cache/predictions/oof3 --num-threads 1 \
        | tee runs/crossfit3/from_checkpoints.txt
    touch .cache/predictions/oof3/.done
fi
AB=artifacts/bench/session24/scripts/oof3_ab.sh
$AB oof3 > runs/oof3_ab_oof3.log 2>&1 &
$AB oof3_only > runs/oof3_ab_oof3_only.log 2>&1 &
wait
for arm in oof3 oof3_only; do
    EVAL_DIR=/tmp/s26/eval bash artifacts/bench/session17/scripts/eval_cand.sh "runs/oof3_ab_$arm/best.pt" "$arm"
done
