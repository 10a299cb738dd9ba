#!/bin/bash
# eval_cand.sh CKPT NAME [export flags...]: export a refiner checkpoint beside the shipped baseline, then
# `srefiner evaluate` on the validation recordings for every forecaster, the fold-0 baseline included
# (session 15's eval_cand.sh plus --forecaster-dir). Files under $EVAL_DIR (default /tmp/s17); this machine's
# paths (/work/main, /tmp/val_root = the 13 validation recordings, /tmp/s16/fold0_export = `srefiner export
# --baseline-ckpt artifacts/crossfit/fold_0.pt --out DIR --version 0.0.1`). CORES="0 1" or "0" (default both).
# CKPT may instead be a directory already holding refiner.onnx + baseline.onnx (and sidecars): evaluated as it is
# (session 27, for a network `srefiner export` does not build).
W=${EVAL_DIR:-/tmp/s17}; cd /work/main; CK=$1; N=$2; shift 2; MD=$W/m_$N; mkdir -p $W
if [ -d "$CK" ]; then MD=$CK; else
mkdir -p $MD
.venv/bin/srefiner export --refiner-ckpt $CK --out $MD --version ${VERSION:-0.0.0} "$@" 2>&1 | tail -1
cp artifacts/baseline.onnx artifacts/baseline.json $MD/
fi
E=".venv/bin/srefiner evaluate --data-root /tmp/val_root --threads 1 --model-dir $MD"
read -r C0 C1 <<< "${CORES:-0 1}"; C1=${C1:-$C0}
( taskset -c $C0 $E --forecaster baseline --predictions $W/pred_$N.npz --report $W/e_${N}_baseline.json >/dev/null 2>&1
  taskset -c $C0 $E --forecaster physics --report $W/e_${N}_physics.json >/dev/null 2>&1
  taskset -c $C0 $E --no-history --report $W/e_${N}_baseline_refiner-no-history.json >/dev/null 2>&1 ) &
( taskset -c $C1 $E --forecaster baseline-no-history --report $W/e_${N}_baseline-no-history.json >/dev/null 2>&1
  taskset -c $C1 $E --forecaster baseline-no-map --report $W/e_${N}_baseline-no-map.json >/dev/null 2>&1
  taskset -c $C1 $E --forecaster baseline --forecaster-dir /tmp/s16/fold0_export --report $W/e_${N}_fold0.json >/dev/null 2>&1 ) &
wait
for j in $W/e_${N}_*.json; do python3 -c "
import json; r=json.load(open('$j')); b,f=r['baseline'],r['refined']; s=r.get('safety',{})
print('$j'.split('/')[-1], round(b['minJointFDE'],5), round(f['minJointFDE'],5), f\"{100*(f['minJointFDE']/b['minJointFDE']-1):+.2f} %\", 'ADE', round(b['minJointADE'],4), round(f['minJointADE'],4), 'MR', round(b['minJointMR'],4), round(f['minJointMR'],4), 'MRp', round(b['minJointMR_paper'],4), round(f['minJointMR_paper'],4))"; done
