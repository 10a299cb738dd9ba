#!/usr/bin/env bash
# Session 27: mirrored scenes as training data (TrainConfig.mirror_prob), the one change against session 26's
# oof3 arm (artifacts/bench/session24/scripts/oof3_ab.sh oof3: the shipped refiner fine-tuned 4 epochs on the k = 3
# out-of-fold modes + in-sample, half and half, physics modes in 10 %). Needs .cache/predictions/oof3 and
# .cache/predictions/baseline (see oof3_ab.sh). Then: EVAL_DIR=/tmp/s27/eval_mirror
# artifacts/bench/session17/scripts/eval_cand.sh runs/mirror_ab/best.pt mirror
set -euo pipefail
cd "$(dirname "$0")/../../../.."
.venv/bin/srefiner train-refiner --config model/configs/refiner.json --epochs 4 --set iters=1 --set scale_head=true \
    --set physics_prob=0.10 --set val_physics=true --set lr=0.0002 --set warmup_steps=200 \
    --set init_checkpoint=artifacts/refiner.pt --num-threads ${THREADS:-2} --max-val-scenes 1000 \
    --set pred_dir=.cache/predictions/oof3 --set mirror_prob=${MIRROR:-0.5} --resume --out runs/mirror_ab
