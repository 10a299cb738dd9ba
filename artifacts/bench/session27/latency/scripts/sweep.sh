#!/bin/bash
# sweep.sh OUTDIR LABEL:FRACTION[:EXTRA,SERVE,FLAGS] ...: for each, make serve's server (FRACTION "real" = srefiner
# serve itself, else emulate.py FRACTION) on port 50072 under the issue's load test (session 26's under_load.sh:
# srefiner loadtest --concurrency 8 --scenes-per-request 1, DR_USA_Roundabout_FT/vehicle_tracks_008, here with
# --metrics-url) for DUR s (default 30); one line per run in OUTDIR/summary.txt. Session 27.
source /work/main/artifacts/bench/session26/latency/scripts/under_load.sh
out=$1; shift; mkdir -p $out
for arm in "$@"; do
    IFS=: read -r label f extra <<< "$arm"
    flags="--host 127.0.0.1 --port 50072 --metrics-port 9475 ${extra//,/ }"
    if [ "$f" = real ]; then cmd="srefiner serve $flags"; else cmd="python artifacts/bench/session27/latency/scripts/emulate.py $f $flags"; fi
    METRICS_URL=http://127.0.0.1:9475/metrics under_load $out/$label ${DUR:-30} $cmd
    wait $C; kill $P; wait $P 2>/dev/null
    python -c "import json,sys; r=json.load(open('$out/$label.json')); l=r['latency_ms']; h=r.get('server_histogram',{});
print('$label', 'scenes/s %.1f p50 %.2f p99 %.2f max %.1f err %s hist/client %.3f' % (r['throughput_scenes_per_s'], l['p50'], l['p99'], l['max'], r['errors'], h.get('ratio', float('nan'))))" | tee -a $out/summary.txt
done
