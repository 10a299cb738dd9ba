#!/bin/bash
# sweep.sh OUTDIR LABEL:FRACTION[:EXTRA,SERVE,FLAGS] ...: for each, make serve's server (FRACTION "real" = srefiner serve itself, else
# emulate.py FRACTION) on port 50072, the issue's load test for 30 s (default 30 s, env DUR; srefiner loadtest --concurrency 8
# --scenes-per-request 1 --metrics-url, DR_USA_Roundabout_FT/vehicle_tracks_008), one line per run. Session 27.
cd /work/main; source .venv/bin/activate
out=$1; shift; mkdir -p $out
for arm in "$@"; do
    IFS=: read -r label f extra <<< "$arm"
    flags="--host 127.0.0.1 --port 50072 --metrics-port 9475 ${extra//,/ }"
    if [ "$f" = real ]; then cmd="srefiner serve $flags"; else cmd="python artifacts/bench/session27/latency/scripts/emulate.py $f $flags"; fi
    PYTHONPATH=/work/main $cmd > $out/$label.srv.log 2>&1 & P=$!
    for i in $(seq 1 240); do grep -q "ready" $out/$label.srv.log && break; sleep 0.5; done; sleep 1
    srefiner loadtest --target 127.0.0.1:50072 --concurrency 8 --duration ${DUR:-30} --scenes-per-request 1 \
        --data-root /tmp/val_root --recording DR_USA_Roundabout_FT/vehicle_tracks_008 \
        --metrics-url http://127.0.0.1:9475/metrics --report $out/$label.json > $out/$label.log 2>&1
    kill $P; wait $P 2>/dev/null
    python -c "import json,sys; r=json.load(open('$out/$label.json')); l=r['latency_ms']; h=r.get('server_histogram',{});
print('$label', 'scenes/s %.1f p50 %.2f p99 %.2f max %.1f err %s hist/client %.3f' % (r['throughput_scenes_per_s'], l['p50'], l['p99'], l['max'], r['errors'], h.get('ratio', float('nan'))))" | tee -a $out/summary.txt
done
