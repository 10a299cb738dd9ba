#!/bin/bash
# usage: absw.sh ROUNDS values... (SWITCH_S values; "def" = default 5 ms); trainings paused during each run
cd /work/main
R=$1; shift
PIDS=$(pgrep -f "train-refiner" | tr '\n' ' ')
for r in $(seq 1 $R); do
  for v in "$@"; do
    kill -STOP $PIDS 2>/dev/null
    (sleep 6; head -1 /proc/stat > /tmp/s10/st0; sleep 10; head -1 /proc/stat > /tmp/s10/st1) &
    if [ "$v" = def ]; then unset SWITCH_S; else export SWITCH_S=$v; fi
    res=$(bash /tmp/s10/lt2.sh artifacts 20 /tmp/s10/lt_sw${v}_$r.json 2>&1 | grep scenes_s)
    wait
    kill -CONT $PIDS 2>/dev/null
    idle=$(paste /tmp/s10/st0 /tmp/s10/st1 | awk '{t=0; for(i=2;i<=9;i++) t+=$(i+11)-$i; printf "%.2f", ($16-$5)/t}')
    bps=$(grep -E "^srefiner_batch_scenes_(sum|count)" /tmp/s10/metrics.txt | awk '{print $2}' | paste -sd' ' | awk '{printf "%.2f", $2/$1}')
    echo "switch=$v idle=$idle scenes/batch=$bps $res"
  done
done
