#!/bin/bash
# spy.sh OUT (NATIVE=1: --native, which py-spy allows only with the process paused at each sample): make serve's server (port 50072) under the load test for 20 s, py-spy sampling every thread of
# it meanwhile (--nonblocking, raw collapsed stacks with thread ids, --gil off) -> OUT.raw, OUT.json. Session 26.
cd /work/main; source .venv/bin/activate
OUT=$1
srefiner serve --host 127.0.0.1 --port 50072 --metrics-port 9475 > $OUT.srv.log 2>&1 & P=$!
for i in $(seq 1 240); do grep -q "listening\|serving\|SERVING" $OUT.srv.log && break; sleep 0.5; done; sleep 1
srefiner loadtest --target 127.0.0.1:50072 --concurrency 8 --duration 25 --scenes-per-request 1 --data-root /tmp/val_root \
    --recording DR_USA_Roundabout_FT/vehicle_tracks_008 --report $OUT.json > $OUT.log 2>&1 & C=$!
sleep 8  # the client's start-up (it computes the scenes' modes) before the load begins
py-spy record -p $P -d 15 -r 250 $([[ -n ${NATIVE:-} ]] && echo --native || echo --nonblocking) --threads -f raw -o $OUT.raw > $OUT.spy.log 2>&1
wait $C; kill -TERM $P; wait $P
