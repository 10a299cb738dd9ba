#!/bin/bash
cd /tmp/s19
for r in 1 2 3; do
 for v in old new; do
  cp /tmp/s19/batcher_$v.py /work/main/service/batcher.py
  echo "== c1 r$r $v $(CONC=1 ./cpu.sh 15 /tmp/s19/ab3_c1_${r}_$v 2>/dev/null | head -1)"
  LT_ARGS='--rate 150' ./cpu.sh 15 /tmp/s19/ab3_r150_${r}_$v > /dev/null 2>&1
  python3 -c "
import json; r=json.load(open('/tmp/s19/ab3_r150_${r}_$v.json')); print('== rate150 r$r $v', round(r['goodput_scenes_per_s'],1), {k:round(v,1) for k,v in r['ok_latency_ms'].items()})"
  echo "== c8 r$r $v $(./cpu.sh 20 /tmp/s19/ab3_c8_${r}_$v 2>/dev/null | head -1)"
 done
done
cp /tmp/s19/batcher_new.py /work/main/service/batcher.py
