#!/bin/bash
# sys.sh OUT: make serve's server (port 50072) under the issue's load test; 10 s into it, `strace -c` of the
# event-loop thread (the main thread) for 10 s (syscall counts; strace slows each syscall, so times are inflated)
# and /proc per-thread CPU over the same 10 s -> OUT.strace, OUT.threads. Session 26.
cd /work/main; source .venv/bin/activate
OUT=$1
srefiner serve --host 127.0.0.1 --port 50072 --metrics-port 9475 > $OUT.srv.log 2>&1 & P=$!
for i in $(seq 1 240); do grep -q "listening\|serving\|SERVING" $OUT.srv.log && break; sleep 0.5; done; sleep 1
srefiner loadtest --target 127.0.0.1:50072 --concurrency 8 --duration 25 --scenes-per-request 1 --data-root /tmp/val_root \
    --recording DR_USA_Roundabout_FT/vehicle_tracks_008 --report $OUT.json > $OUT.log 2>&1 & C=$!
sleep 9
snap() { for t in /proc/$P/task/*; do echo "$(basename $t) $(cat $t/comm | tr ' ' _) $(awk '{print $14+$15}' $t/stat)"; done; }
snap > $OUT.t0; r0=$(curl -s http://127.0.0.1:9475/metrics | awk '/^srefiner_requests_total/ {s+=$2} END {print s}')
timeout -s INT 10 strace -c -p $P -o $OUT.strace > /dev/null 2>&1
snap > $OUT.t1; r1=$(curl -s http://127.0.0.1:9475/metrics | awk '/^srefiner_requests_total/ {s+=$2} END {print s}')
echo "requests $r0 $r1" > $OUT.threads; paste $OUT.t0 $OUT.t1 >> $OUT.threads
wait $C; kill -TERM $P; wait $P
