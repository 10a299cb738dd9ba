#!/bin/bash
cd /work/main
taskset -c 0 .venv/bin/srefiner train-refiner --config model/configs/refiner.json --epochs 12 --set dim=48 --set heads=8 --set iters=1 --set scale_head=true --set physics_prob=0.10 --set val_physics=true --num-threads 1 --out runs/s18_w48 > runs/s18_w48.log 2>&1
