#!/bin/bash
# usage: abflags.sh ROUNDS "label1|flags1" "label2|flags2" ...
cd /work/main
R=$1; shift
for r in $(seq 1 $R); do
  for spec in "$@"; do
    lab=${spec%%|*}; fl=${spec#*|}
    (sleep 6; head -1 /proc/stat > /tmp/s10/st0; sleep 10; head -1 /proc/stat > /tmp/s10/st1) &
    res=$(bash /tmp/s10/lt2.sh artifacts 20 /tmp/s10/lt_${lab}_$r.json $fl 2>&1 | grep scenes_s)
    wait
    idle=$(paste /tmp/s10/st0 /tmp/s10/st1 | awk '{t=0; for(i=2;i<=9;i++) t+=$(i+11)-$i; printf "%.2f", ($16-$5)/t}')
    bps=$(grep -E "^srefiner_batch_scenes_(sum|count)" /tmp/s10/metrics.txt | awk '{print $2}' | paste -sd' ' | awk '{printf "%.2f", $2/$1}')
    echo "$lab idle=$idle scenes/batch=$bps $res"
  done
done
