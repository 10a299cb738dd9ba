#!/bin/bash
# sys.sh OUT: make serve's server under the issue's load test (25 s, `under_load.sh`); 10 s into it, `strace -c` of the
# event-loop thread (the main thread) for 10 s (syscall counts; strace slows each syscall, so times are inflated)
# and /proc per-thread CPU over the same 10 s -> OUT.strace, OUT.threads. Session 26.
source "$(dirname "$0")/under_load.sh"
OUT=$1
under_load $OUT 25
sleep 9
snap() { for t in /proc/$P/task/*; do echo "$(basename $t) $(cat $t/comm | tr ' ' _) $(awk '{print $14+$15}' $t/stat)"; done; }
snap > $OUT.t0; r0=$(curl -s http://127.0.0.1:9475/metrics | awk '/^srefiner_requests_total/ {s+=$2} END {print s}')
timeout -s INT 10 strace -c -p $P -o $OUT.strace > /dev/null 2>&1
snap > $OUT.t1; r1=$(curl -s http://127.0.0.1:9475/metrics | awk '/^srefiner_requests_total/ {s+=$2} END {print s}')
echo "requests $r0 $r1" > $OUT.threads; paste $OUT.t0 $OUT.t1 >> $OUT.threads
wait $C; kill -TERM $P; wait $P
