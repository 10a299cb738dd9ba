#!/bin/bash
cd /tmp/s19
for r in 1 2; do
 for cap in 32 4 2; do
  echo "== c8 spr1 r$r cap$cap $(./cpu.sh 20 /tmp/s19/ab4_c8_${r}_$cap --max-batch-scenes $cap 2>/dev/null | head -1)"
  echo "== c2 spr8 r$r cap$cap $(CONC=2 LT_ARGS='--scenes-per-request 8' ./cpu.sh 15 /tmp/s19/ab4_c2s8_${r}_$cap --max-batch-scenes $cap 2>/dev/null | head -1)"
  echo "== c1 spr32 r$r cap$cap $(CONC=1 LT_ARGS='--scenes-per-request 32' ./cpu.sh 15 /tmp/s19/ab4_c1s32_${r}_$cap --max-batch-scenes $cap 2>/dev/null | head -1)"
 done
done
