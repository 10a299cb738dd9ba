#!/bin/bash
# spy0.sh OUT FRACTION: session 26's spy.sh (py-spy of every thread, 15 s at 250 Hz, --nonblocking) on
# emulate.py FRACTION with make serve's flags under the load test (under_load.sh). Session 27.
source /work/main/artifacts/bench/session26/latency/scripts/under_load.sh
OUT=$1
under_load $OUT 25 python artifacts/bench/session27/latency/scripts/emulate.py $2 --host 127.0.0.1 --port 50072 --metrics-port 9475
sleep 8
py-spy record -p $P -d 15 -r 250 --nonblocking --threads -f raw -o $OUT.raw > $OUT.spy.log 2>&1
wait $C; kill -TERM $P; wait $P
