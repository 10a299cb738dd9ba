#!/usr/bin/env bash
# The paper's ablation rows on the scene-aware refiner, one protocol for every row: model/configs/refiner.json,
# 5,000 training scenes, 3 epochs, training inputs mixed per scene (out-of-fold / served baseline / physics
# reference 1/3), best epoch on 1,000 validation scenes; then every validation scene scored by refiner-report
# on the served baseline's modes and on the physics reference's. Resumable: rerun the same command.
# Usage: scripts/ablations_scene_aware.sh [CPU]   (pins the one-thread job to that core, default 1)
set -euo pipefail
cd "$(dirname "$0")/.."
CPU=${1:-1}
OUT=runs/ablations_sa
RUN="taskset -c $CPU .venv/bin/srefiner"
COMMON=(--max-train-scenes 5000 --max-val-scenes 1000 --epochs 3 --num-threads 1 --set physics_prob=0.33 --resume)
$RUN ablations "${COMMON[@]}" --out "$OUT"
$RUN train-refiner "${COMMON[@]}" --set context=false --out "$OUT/no_context"
RUNS=("$OUT"/none "$OUT"/braid "$OUT"/softbraid_tt "$OUT"/full_static "$OUT"/full "$OUT"/no_context)
$RUN refiner-report --runs "${RUNS[@]}" --threads 1 --out artifacts/ablations_scene_aware_val.json
$RUN refiner-report --runs "${RUNS[@]}" --threads 1 --forecaster physics --out artifacts/ablations_scene_aware_val_physics.json
