#!/bin/bash
# ab_rel.sh: 2x overload 60 s (scripts/reliability.py, server pinned to one core), session 19's admission (HEAD) vs session 20's, alternated
cd /work/main
cp service/{batcher,cost,config,cli}.py /tmp/s20/new_service/
for v in old new new old; do
  cp /tmp/s20/${v}_service/{batcher,cost,config,cli}.py service/
  /tmp/s20/rel.sh ab_$v$((++i)) --overload-s 60
done
cp /tmp/s20/new_service/{batcher,cost,config,cli}.py service/
