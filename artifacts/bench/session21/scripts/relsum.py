import json, sys
for n in sys.argv[1:]:
    try:
        c = json.load(open(f'/tmp/s21/rel/{n}/capacity.json')); u = json.load(open(f'/tmp/s21/rel/{n}/unloaded.json')); o = json.load(open(f'/tmp/s21/rel/{n}/overload.json'))
    except FileNotFoundError as e:
        print(n, 'missing', e); continue
    s = o['summary']
    print('%-5s cap %.1f unl p99 %.1f | offered %.0f rps goodput %.0f%% codes %s refused p50 %.2f admitted p99 %.1f (%.2fx) rec %s' % (
        n, c['throughput_scenes_per_s'], s['unloaded_p99_ms'], o['offered_rps'], 100 * s['goodput_over_capacity'], o['codes'], s['refused_p50_ms'], s['admitted_p99_ms'], s['admitted_p99_over_unloaded_p99'], o['recovery']))
