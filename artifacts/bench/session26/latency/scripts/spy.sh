#!/bin/bash
# spy.sh OUT: make serve's server under the issue's load test (25 s, `under_load.sh`); 8 s into it, py-spy
# samples every thread for 15 s at 250 Hz (--nonblocking; NATIVE=1: --native, which py-spy allows only with the
# process paused at each sample), raw collapsed stacks with thread ids -> OUT.raw; load test report OUT.json. Session 26.
source "$(dirname "$0")/under_load.sh"
OUT=$1
under_load $OUT 25
sleep 8  # the client's start-up (it computes the scenes' modes) before the load begins
py-spy record -p $P -d 15 -r 250 $([[ -n ${NATIVE:-} ]] && echo --native || echo --nonblocking) --threads -f raw -o $OUT.raw > $OUT.spy.log 2>&1
wait $C; kill -TERM $P; wait $P
