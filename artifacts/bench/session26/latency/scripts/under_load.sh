# under_load.sh, sourced by spy.sh and sys.sh: under_load OUT starts make serve's server on port 50072 (P = its PID)
# and, once it serves, the load test for 25 s in the background (C = its PID; report OUT.json). Session 26.
cd /work/main; source .venv/bin/activate
under_load() {
    srefiner serve --host 127.0.0.1 --port 50072 --metrics-port 9475 > $1.srv.log 2>&1 & P=$!
    for i in $(seq 1 240); do grep -q "listening\|serving\|SERVING" $1.srv.log && break; sleep 0.5; done; sleep 1
    srefiner loadtest --target 127.0.0.1:50072 --concurrency 8 --duration 25 --scenes-per-request 1 \
        --data-root /tmp/val_root --recording DR_USA_Roundabout_FT/vehicle_tracks_008 --report $1.json > $1.log 2>&1 &
    C=$!
}
