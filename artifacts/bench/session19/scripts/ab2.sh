#!/bin/bash
cd /tmp/s19
for r in 1 2 3; do
 for old in 1 0; do
  if [ $old = 1 ]; then cfg="--max-queue-delay-ms 2"; else cfg=""; fi
  echo "== c1 r$r [$cfg] $(CONC=1 ./cpu.sh 15 /tmp/s19/ab2_c1_${r}_$old $cfg 2>/dev/null | head -1)"
  echo "== rate150 r$r [$cfg] $(LT_ARGS='--rate 150' ./cpu.sh 15 /tmp/s19/ab2_r150_${r}_$old $cfg 2>/dev/null | head -1)"
  echo "== c8 r$r [$cfg] $(./cpu.sh 20 /tmp/s19/ab2_c8_${r}_$old $cfg 2>/dev/null | head -1)"
 done
done
