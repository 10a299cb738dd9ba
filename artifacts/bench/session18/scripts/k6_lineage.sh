#!/bin/bash
# 0.10.0's two fine-tune stages from 0.9.1 (s14_ft091, s14_ft091b) with lane_topk=6, on core 1
cd /work/main
C="taskset -c 1 .venv/bin/srefiner train-refiner --config model/configs/refiner.json --set iters=1 --set scale_head=true --set lane_topk=6 --set val_physics=true --num-threads 1"
$C --epochs 4 --set lr=0.0002 --set warmup_steps=200 --set physics_prob=0.15 --set init_checkpoint=runs/s18_091.pt --out runs/s18_k6_a > runs/s18_k6_a.log 2>&1 || exit 1
$C --epochs 3 --set lr=0.0001 --set warmup_steps=100 --set physics_prob=0.10 --set init_checkpoint=runs/s18_k6_a/last.pt --out runs/s18_k6_b > runs/s18_k6_b.log 2>&1
