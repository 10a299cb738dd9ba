# under_load.sh, sourced by floor.sh, spy.sh and sys.sh. under_load OUT SECONDS [CMD...] starts server CMD (default
# make serve's server on port 50072; it must print "ready" (srefiner serve, once its models are loaded), "serving" or a
# line "listening" (floor.py) when ready; P = its PID) and then, in the background, the issue's load test against port
# 50072 for SECONDS (C = its PID; report OUT.json, log OUT.log, the client's user and system CPU seconds in
# OUT.client; env METRICS_URL: also --metrics-url, the server histogram's agreement). Session 26; session 27 added
# METRICS_URL and waits for srefiner serve's "ready" instead of its earlier "listening" line (sweep.sh uses it too).
cd /work/main; source .venv/bin/activate
under_load() {
    local out=$1 secs=$2
    shift 2
    (($#)) || set -- srefiner serve --host 127.0.0.1 --port 50072 --metrics-port 9475
    PYTHONPATH=/work/main "$@" > $out.srv.log 2>&1 & P=$!
    for i in $(seq 1 240); do grep -q "ready\|serving\|SERVING\|^listening$" $out.srv.log && break; sleep 0.5; done; sleep 1
    /usr/bin/time -f "%U %S" -o $out.client srefiner loadtest --target 127.0.0.1:50072 --concurrency 8 \
        --duration $secs --scenes-per-request 1 --data-root /tmp/val_root \
        --recording DR_USA_Roundabout_FT/vehicle_tracks_008 ${METRICS_URL:+--metrics-url $METRICS_URL} \
        --report $out.json > $out.log 2>&1 &
    C=$!
}
