import json, numpy as np, collections
d = json.load(open('/tmp/s23/trace.json'))
job = {}
for b in d['bat']:
    n = len(b['jobs']); ag = [j[2] for j in b['jobs']]
    for task, enq, a in b['jobs']:
        job[task] = dict(enq=enq, start=b['start'], end=b['end'], n=n, agents=a, batch_agents=sum(ag), maxag=max(ag), thread=b['thread'])
rows = []
for r in d['req']:
    j = job.get(r['task'])
    if not j: continue
    rows.append([r['t_out'] - r['t_in'], j['enq'] - r['t_in'], j['start'] - j['enq'], j['end'] - j['start'], r['t_out'] - j['end'], j['n'], j['agents'], j['batch_agents']])
a = np.array(rows); a[:, :5] *= 1e3
tot = a[:, 0]
print('requests', len(a), 'server latency mean %.2f p50 %.2f p90 %.2f p99 %.2f ratio %.2f' % (tot.mean(), *np.percentile(tot, [50, 90, 99]), np.percentile(tot, 99) / tot.mean()))
names = ['total', 'decode+admit (in->enqueued)', 'queue (enqueued->batch start)', 'batch run', 'deliver (batch end->handler end)']
slow = tot >= np.percentile(tot, 99); mid = (tot >= np.percentile(tot, 45)) & (tot <= np.percentile(tot, 55))
for i, nme in enumerate(names):
    print(f'{nme:34s} all mean {a[:, i].mean():6.2f}  p50-band {a[mid, i].mean():6.2f}  slowest1% {a[slow, i].mean():6.2f}  p99 of part {np.percentile(a[:, i], 99):6.2f}')
print('batch scenes: all %.2f slowest %.2f ; own agents all %.1f slowest %.1f ; batch agents all %.1f slowest %.1f' % (a[:, 5].mean(), a[slow, 5].mean(), a[:, 6].mean(), a[slow, 6].mean(), a[:, 7].mean(), a[slow, 7].mean()))
# batch run time per agent-slot vs size
bt = np.array([(b['end'] - b['start']) * 1e3 for b in d['bat']]); bs = np.array([len(b['jobs']) for b in d['bat']]); ba = np.array([sum(j[2] for j in b['jobs']) for b in d['bat']])
for n in range(1, 5):
    m = bs == n
    if m.any(): print(f'batches of {n}: {m.sum()}  run mean {bt[m].mean():.2f} ms  p99 {np.percentile(bt[m], 99):.2f}  ms per agent {np.mean(bt[m] / ba[m]):.3f}')
# run time vs agents for single-scene batches: residual spread (preemption)
m = bs == 1
for lo, hi in [(6, 9), (9, 12), (12, 15), (15, 17)]:
    mm = m & (ba >= lo) & (ba < hi)
    if mm.any(): print(f'  1-scene batch, {lo}-{hi-1} agents: n {mm.sum()} run p50 {np.percentile(bt[mm], 50):.2f} p90 {np.percentile(bt[mm], 90):.2f} p99 {np.percentile(bt[mm], 99):.2f}')
