#!/bin/bash
# usage: abenv.sh ROUNDS DUR "label1|ENVVAR=x" "label2|" ...
cd /work/main
R=$1; DUR=$2; shift 2
for r in $(seq 1 $R); do
  for spec in "$@"; do
    lab=${spec%%|*}; ev=${spec#*|}
    (sleep 6; head -1 /proc/stat > /tmp/s10/st0; sleep 10; head -1 /proc/stat > /tmp/s10/st1) &
    res=$(mkdir -p /tmp/s10; env $ev bash artifacts/bench/session10/scripts/lt2.sh artifacts $DUR /tmp/p11/lt_${lab}_$r.json 2>&1 | grep scenes_s)
    wait
    idle=$(paste /tmp/s10/st0 /tmp/s10/st1 | awk '{t=0; for(i=2;i<=9;i++) t+=$(i+11)-$i; printf "%.2f", ($16-$5)/t}')
    echo "$lab idle=$idle $res"
  done
done
