#!/bin/bash
# server under the standard load test, py-spy for 12 s (trainings paused)
cd /work/main; source .venv/bin/activate
PIDS=$(pgrep -f "train-refiner" | tr '\n' ' ')
kill -STOP $PIDS 2>/dev/null
srefiner serve --host 127.0.0.1 --port 50071 --metrics-port 9474 --model-dir artifacts > /tmp/s10/spy_server.log 2>&1 &
SP=$!
for i in $(seq 1 120); do grep -q "serving\|SERVING\|listening" /tmp/s10/spy_server.log && break; sleep 0.5; done
sleep 1
srefiner loadtest --target 127.0.0.1:50071 --concurrency 8 --duration 22 --scenes-per-request 1 --data-root /tmp/val_root --recording DR_USA_Roundabout_FT/vehicle_tracks_008 --report /tmp/s10/spy_lt.json > /tmp/s10/spy_client.log 2>&1 &
LP=$!
sleep 5
/tmp/pyspy/bin/py-spy record -p $SP -r 200 -d 12 --threads --nonblocking -f raw -o /tmp/s10/spy.txt > /tmp/s10/spy_rec.log 2>&1
wait $LP
kill -TERM $SP; wait $SP
kill -CONT $PIDS 2>/dev/null
python3 -c "import json; r=json.load(open('/tmp/s10/spy_lt.json')); print(r['throughput_scenes_per_s'], r['latency_ms'])"
