#!/bin/bash
# alternate old/new batcher, N rounds of 20 s loadtests
cd /work/main
for r in $(seq 1 $1); do
  for v in old new; do
    cp /tmp/s10/batcher_$v.py service/batcher.py
    echo -n "$v "; bash /tmp/s10/lt2.sh artifacts 20 /tmp/s10/lt_$v$r.json 2>&1 | grep scenes_s
    grep -E "^srefiner_batch_scenes_(sum|count)" /tmp/s10/metrics.txt | awk '{print $2}' | paste -sd' ' | awk '{print "   scenes/batch", $2/$1}'
  done
done
cp /tmp/s10/batcher_new.py service/batcher.py
