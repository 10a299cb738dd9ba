#!/bin/bash
cd /work/main; source .venv/bin/activate
PIDS=$(pgrep -f "train-refiner" | tr '\n' ' ')
kill -STOP $PIDS 2>/dev/null
srefiner serve --host 127.0.0.1 --port 50071 --metrics-port 9474 --model-dir artifacts > /tmp/s10/th_server.log 2>&1 &
SP=$!
for i in $(seq 1 120); do grep -q "serving\|SERVING\|listening" /tmp/s10/th_server.log && break; sleep 0.5; done
sleep 1
srefiner loadtest --target 127.0.0.1:50071 --concurrency 8 --duration 20 --scenes-per-request 1 --data-root /tmp/val_root --recording DR_USA_Roundabout_FT/vehicle_tracks_008 --report /tmp/s10/th_lt.json > /tmp/s10/th_client.log 2>&1 &
LP=$!
sleep 6
snap() { for t in /proc/$SP/task/*; do echo "$(basename $t) $(cat $t/comm | tr ' ' _) $(awk '{print $14+$15}' $t/stat) $(grep -E '^(voluntary|nonvoluntary)_ctxt_switches' $t/status | awk '{print $2}' | paste -sd' ')"; done; }
snap > /tmp/s10/th0; head -1 /proc/stat > /tmp/s10/st0; T0=$(date +%s.%N)
sleep 10
snap > /tmp/s10/th1; head -1 /proc/stat > /tmp/s10/st1; T1=$(date +%s.%N)
wait $LP
kill -TERM $SP; wait $SP
kill -CONT $PIDS 2>/dev/null
echo "wall $(echo "$T1 - $T0" | bc)"
join <(sort /tmp/s10/th0) <(sort /tmp/s10/th1) | awk '{d=($7-$3)/100; if (d>0.05) printf "%-22s cpu_s %.2f vol_cs %d invol_cs %d\n", $2, d, $8-$4, $9-$5}'
paste /tmp/s10/st0 /tmp/s10/st1 | awk '{t=0; for(i=2;i<=9;i++) t+=$(i+11)-$i; printf "idle %.2f\n", ($16-$5)/t}'
python3 -c "import json; r=json.load(open('/tmp/s10/th_lt.json')); print(r['throughput_scenes_per_s'])"
