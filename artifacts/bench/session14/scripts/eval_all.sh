#!/bin/bash
# Session 14: one model directory through `srefiner evaluate` on the validation recordings, every forecaster and
# the history-less refiner; prints minJointFDE before -> after and the change.
# usage: eval_all.sh MODEL_DIR OUT_PREFIX [taskset core]
cd /work/main; MD=$1; OUT=$2; CORE=${3:-0}
for f in baseline baseline-no-history baseline-no-map physics; do
  taskset -c $CORE .venv/bin/srefiner evaluate --data-root /tmp/val_root --threads 1 --model-dir $MD --forecaster $f \
    --report ${OUT}_$f.json > /dev/null 2>&1
done
taskset -c $CORE .venv/bin/srefiner evaluate --data-root /tmp/val_root --threads 1 --model-dir $MD --no-history \
  --report ${OUT}_baseline_refiner-no-history.json > /dev/null 2>&1
for j in ${OUT}_*.json; do
  python3 -c "
import json, sys; r = json.load(open('$j')); b, f = r['baseline'], r['refined']
print(f\"{'$j'.split('/')[-1]:60s} FDE {b['minJointFDE']:.5f} -> {f['minJointFDE']:.5f} ({100 * (f['minJointFDE'] / b['minJointFDE'] - 1):+.2f} %)  ADE {b['minJointADE']:.5f} -> {f['minJointADE']:.5f}  MR {b['minJointMR']:.4f} -> {f['minJointMR']:.4f}\")"
done
