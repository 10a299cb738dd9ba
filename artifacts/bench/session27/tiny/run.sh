#!/usr/bin/env bash
# Session 27: TinyRefiner (tiny.py) trained from scratch on the oof3 recipe's inputs (k = 3 out-of-fold + in-sample
# modes, physics modes in 10 %, history dropout 20 %), distilled from the shipped refiner (weight 5, as the width-32
# students of sessions 15-16), lr 1e-3 with warm-up and cosine over EPOCHS. Then:
#   python artifacts/bench/session27/tiny/export_tiny.py /tmp/s27/m_tiny runs/tiny/best.pt
#   EVAL_DIR=/tmp/s27/eval_tiny ... srefiner evaluate --model-dir /tmp/s27/m_tiny (see eval_tiny.sh)
set -euo pipefail
cd "$(dirname "$0")/../../../.."
.venv/bin/python artifacts/bench/session27/tiny/train_tiny.py ${DIM:-32} --config model/configs/refiner.json \
    --epochs ${EPOCHS:-20} --set iters=1 --set scale_head=false --set physics_prob=0.10 --set val_physics=true \
    --set lr=0.001 --set warmup_steps=500 --set pred_dir=.cache/predictions/oof3 \
    --set teacher_checkpoint=artifacts/refiner.pt --set distill_weight=5 --num-threads 2 --max-val-scenes 1000 \
    --resume --out ${OUT:-runs/tiny}
