#!/bin/bash
# ab.sh ROUNDS TAG: alternate base (HEAD worktree) and new (/work/main) 30 s load tests
for r in $(seq 1 $1); do
 for v in base new; do
  if [ $v = base ]; then S=/tmp/s22/base; else S=/work/main; fi
  echo "== $v round $r $(date +%T)"
  SRC=$S MODEL_DIR=/work/main/artifacts /tmp/s22/cpu.sh 30 /tmp/s22/lt/${2}_${v}_$r 2>&1 | grep -E "scenes/s|server ms|idle|batch_scenes|client"
 done
done
