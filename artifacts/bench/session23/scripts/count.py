import sys, json, collections
ev = json.load(open(sys.argv[1]))
cnt = collections.Counter(); dur = collections.Counter(); seen=collections.Counter()
for e in ev:
    if e.get('cat') == 'Node' and e['name'].endswith('_kernel_time'):
        seen[e['name']] += 1
runs = max(seen.values())
for e in ev:
    if e.get('cat') == 'Node' and e['name'].endswith('_kernel_time'):
        cnt[e['args']['op_name']] += 1; dur[e['args']['op_name']] += e['dur']
tot = sum(dur.values())
print('kernels/run', sum(cnt.values()) / runs, 'runs', runs)
for k, v in cnt.most_common(): print(f'{k:22s} {v/runs:6.1f} kernels {100*dur[k]/tot:5.1f} % time {dur[k]/cnt[k]:6.1f} us each')
