#!/usr/bin/env bash
# The refiner on the full-recipe out-of-fold modes (issue 13's last untried input), against a control with the
# old ones. Not run in session 24 (the fold baselines were still training); written then for the next session.
#   oof3_ab.sh ARM      ARM = control | oof3 | oof3_only; one core each, three arms in parallel on two cores is fine
# Every arm: the shipped refiner (artifacts/refiner.pt, 0.10.4) fine-tuned 4 epochs (README "How 0.10.0 was made":
# iters 1, scale head; lr 2e-4 and warm-up 200 as in its first stage, physics modes in 10 % of the scenes as in its
# last two), best epoch on 1,000 validation scenes. Only the training modes differ:
#   control:   .cache/predictions/oof  (the k = 2, 16-epoch fold baselines of artifacts/crossfit) + in-sample, half and half
#   oof3:      .cache/predictions/oof3 (the k = 3 full-recipe folds of scripts/crossfit_recipe.sh) + in-sample, half and half
#   oof3_only: .cache/predictions/oof3 alone (mix_prob 0)
# Before: srefiner crossfit --folds 2 --from-checkpoints artifacts/crossfit --pred-dir .cache/predictions/oof
#         srefiner crossfit --folds 3 --from-checkpoints runs/crossfit3 --pred-dir .cache/predictions/oof3
#         srefiner predict-cache   (in-sample modes of the shipped baseline: .cache/predictions/baseline)
# After: export + `srefiner evaluate` of each arm's best.pt (artifacts/bench/session17/scripts/eval_cand.sh CKPT NAME;
# it reads /tmp/val_root, the validation recordings as symlinks, and /tmp/s16/fold0_export: see its header).
set -euo pipefail
cd "$(dirname "$0")/../../../.."
ARM=${1:?usage: oof3_ab.sh control|oof3|oof3_only}
case $ARM in
    control) src=(--set pred_dir=.cache/predictions/oof) ;;
    oof3) src=(--set pred_dir=.cache/predictions/oof3) ;;
    oof3_only) src=(--set pred_dir=.cache/predictions/oof3 --set mix_prob=0) ;;
    *) echo "unknown arm $ARM" >&2; exit 2 ;;
esac
.venv/bin/srefiner train-refiner --config model/configs/refiner.json --epochs 4 --set iters=1 --set scale_head=true \
    --set physics_prob=0.10 --set val_physics=true --set lr=0.0002 --set warmup_steps=200 \
    --set init_checkpoint=artifacts/refiner.pt --num-threads 1 --max-val-scenes 1000 "${src[@]}" \
    --resume --out "runs/oof3_ab_$ARM"
