#!/bin/bash
# final: make serve's defaults at the end of session 19 (pf) vs session 18's (old batcher, --max-batch-scenes 32)
cd /tmp/s19
for r in 1 2; do
 for v in old pf; do
  cp /tmp/s19/batcher_$v.py /work/main/service/batcher.py
  if [ $v = old ]; then cfg="--max-batch-scenes 32"; else cfg=""; fi
  echo "== c8 spr1 30s r$r $v $(./cpu.sh 30 /tmp/s19/ab7_c8_${r}_$v $cfg 2>/dev/null | head -1)"
  echo "== c2 spr8 r$r $v $(CONC=2 LT_ARGS='--scenes-per-request 8' ./cpu.sh 15 /tmp/s19/ab7_c2s8_${r}_$v $cfg 2>/dev/null | head -1)"
  echo "== c1 spr1 r$r $v $(CONC=1 ./cpu.sh 15 /tmp/s19/ab7_c1_${r}_$v $cfg 2>/dev/null | head -1)"
 done
done
cp /tmp/s19/batcher_pf.py /work/main/service/batcher.py
