#!/bin/bash
# session 19's first defaults (batcher_new) vs the same plus one batch handed over ahead per worker (batcher_pf)
cd /tmp/s19
for r in 1 2 3; do
 for v in new pf; do
  cp /tmp/s19/batcher_$v.py /work/main/service/batcher.py
  echo "== c8 spr1 30s r$r $v $(./cpu.sh 30 /tmp/s19/ab6_c8_${r}_$v 2>/dev/null | head -3 | tr '\n' ' ')"
  echo "== c2 spr8 r$r $v $(CONC=2 LT_ARGS='--scenes-per-request 8' ./cpu.sh 15 /tmp/s19/ab6_c2s8_${r}_$v 2>/dev/null | head -1)"
 done
done
cp /tmp/s19/batcher_pf.py /work/main/service/batcher.py
