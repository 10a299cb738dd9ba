#!/bin/bash
# ab_c8.sh: the issue's load test (cpu.sh 30 s, make serve's defaults), session 19's admission vs this session's, alternated
cd /work/main
for v in ${ORDER:-old new new old}; do
  cp /tmp/s20/${v}_service/{batcher,cost,config,cli}.py service/
  i=$((i+1)); echo "== $v $i"; /tmp/s20/cpu.sh 30 /tmp/s20/c8_${v}$i 2>&1 | head -3
done
cp /tmp/s20/new_service/{batcher,cost,config,cli}.py service/
