#!/bin/bash
# eval_cand.sh CKPT NAME : export a refiner checkpoint beside the shipped baseline, evaluate every forecaster on 2 cores (files under $EVAL_DIR, default /tmp/s15)
W=${EVAL_DIR:-/tmp/s15}; cd /work/main; CK=$1; N=$2; MD=$W/m_$N; mkdir -p $MD
.venv/bin/srefiner export --refiner-ckpt $CK --out $MD 2>&1 | tail -1; cp artifacts/baseline.onnx artifacts/baseline.json $MD/
E=".venv/bin/srefiner evaluate --data-root /tmp/val_root --threads 1 --model-dir $MD"
( taskset -c 0 $E --forecaster baseline --predictions $W/pred_$N.npz --report $W/e_${N}_baseline.json >/dev/null 2>&1
  taskset -c 0 $E --forecaster physics --report $W/e_${N}_physics.json >/dev/null 2>&1
  taskset -c 0 $E --no-history --report $W/e_${N}_baseline_refiner-no-history.json >/dev/null 2>&1 ) &
( taskset -c 1 $E --forecaster baseline-no-history --report $W/e_${N}_baseline-no-history.json >/dev/null 2>&1
  taskset -c 1 $E --forecaster baseline-no-map --report $W/e_${N}_baseline-no-map.json >/dev/null 2>&1 ) &
wait
for j in $W/e_${N}_*.json; do python3 -c "
import json; r=json.load(open('$j')); b,f=r['baseline'],r['refined']; print('$j'.split('/')[-1], round(b['minJointFDE'],5), round(f['minJointFDE'],5), f\"{100*(f['minJointFDE']/b['minJointFDE']-1):+.2f} %\", 'ADE', round(b['minJointADE'],4), round(f['minJointADE'],4), 'MR', round(b['minJointMR'],4), round(f['minJointMR'],4), 'MRp', round(b['minJointMR_paper'],4), round(f['minJointMR_paper'],4))"; done
