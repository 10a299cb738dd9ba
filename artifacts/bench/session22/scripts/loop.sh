#!/bin/bash
# loop.sh NAME: export artifacts/refiner.pt with the working tree's code, count kernels, compare to shipped ONNX
cd /work/main; source .venv/bin/activate
N=$1; mkdir -p /tmp/s22/exp_$N
T0=$(date +%s)
srefiner export --refiner-ckpt artifacts/refiner.pt --out /tmp/s22/exp_$N > /tmp/s22/exp_$N/log 2>&1 || { tail -20 /tmp/s22/exp_$N/log; exit 1; }
echo "export $(( $(date +%s) - T0 )) s"; grep -i "parity\|err" /tmp/s22/exp_$N/log | tail -2
python /tmp/s22/cmp.py /tmp/s22/exp_$N/refiner.onnx
