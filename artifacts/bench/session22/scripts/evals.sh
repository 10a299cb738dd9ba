#!/bin/bash
cd /work/main; source .venv/bin/activate
E="srefiner evaluate --data-root /tmp/val_root --threads 1"
$E --report artifacts/eval_val.json && \
$E --no-history --report artifacts/eval_val_no_history.json && \
$E --forecaster physics --report artifacts/eval_val_physics.json && \
$E --forecaster baseline-no-history --report artifacts/eval_val_baseline_no_history.json && \
$E --forecaster baseline-no-map --report artifacts/eval_val_baseline_no_map.json
echo EVALS DONE rc=$?
