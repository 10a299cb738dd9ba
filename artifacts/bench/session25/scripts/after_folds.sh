#!/usr/bin/env bash
# after_folds.sh: issue 13's last untried input, from the finished fold baselines to the arms' evaluations, unattended.
# Run when runs/crossfit3/fold_{0,1,2}.pt and runs/crossfit3/folds.json exist (scripts/crossfit_recipe.sh F for
# F in 0 1 2); run it again after an interruption (the predictions are redone only if their marker is missing; the
# fine-tunes resume; the evaluations are redone).
#   1. the out-of-fold modes of every training scene from the three fold baselines -> .cache/predictions/oof3
#      (and the shipped baseline's in-sample modes, .cache/predictions/baseline, if missing: `srefiner predict-cache`)
#   2. the two refiner arms of artifacts/bench/session24/scripts/oof3_ab.sh (oof3, oof3_only) in parallel, one core
#      each; the control arm ran in session 25 (its `srefiner evaluate` reports: artifacts/bench/session25/control/)
#   3. every arm's best.pt exported and evaluated on the validation recordings through ONNX
#      (artifacts/bench/session17/scripts/eval_cand.sh; reports in /tmp/s26/eval_ARM/, one folder per arm)
# Needs /tmp/val_root (the 13 validation recordings as symlinks: eval_cand.sh's header); /tmp/s16/fold0_export is
# made here when missing.
set -euo pipefail
cd "$(dirname "$0")/../../../.."
S=.venv/bin/srefiner
for f in runs/crossfit3/fold_0.pt runs/crossfit3/fold_1.pt runs/crossfit3/fold_2.pt runs/crossfit3/folds.json; do
    [[ -f $f ]] || { echo "$f missing: the folds are not done" >&2; exit 2; }
done
[[ -d /tmp/val_root/recorded_trackfiles ]] || { echo "/tmp/val_root missing (see eval_cand.sh's header)" >&2; exit 2; }
[[ -f /tmp/s16/fold0_export/baseline.onnx ]] ||
    $S export --baseline-ckpt artifacts/crossfit/fold_0.pt --out /tmp/s16/fold0_export --version 0.0.1
[[ -d .cache/predictions/baseline ]] || $S predict-cache
if [[ ! -f .cache/predictions/oof3/.done ]]; then
    $S crossfit --folds 3 --from-checkpoints runs/crossfit3 --pred-dir .cache/predictions/oof3 --num-threads 1 \
        | tee runs/crossfit3/from_checkpoints.txt
    touch .cache/predictions/oof3/.done
fi
AB=artifacts/bench/session24/scripts/oof3_ab.sh
$AB oof3 > runs/oof3_ab_oof3.log 2>&1 &
p1=$!
$AB oof3_only > runs/oof3_ab_oof3_only.log 2>&1 &
p2=$!
wait $p1  # a failed arm stops the script here (set -e), its log says why
wait $p2
for arm in oof3 oof3_only; do
    [[ -f runs/oof3_ab_$arm/best.pt ]] || { echo "runs/oof3_ab_$arm/best.pt missing" >&2; exit 1; }
    EVAL_DIR=/tmp/s26/eval_$arm bash artifacts/bench/session17/scripts/eval_cand.sh "runs/oof3_ab_$arm/best.pt" "$arm"
done
