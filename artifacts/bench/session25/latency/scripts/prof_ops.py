import sys
from kernels import load_feeds, profile
node, op, shapes, cnt, runs = profile('artifacts/refiner.onnx', load_feeds(), lambda f: f['agent_mask'].sum() >= 13, 5,
                                      '/tmp/s25/po')
tot = sum(node.values())
print('kernel us/run %.0f, kernels/run %.0f' % (tot / runs, sum(cnt.values()) / runs))
for o in sys.argv[1:]:
    items = [(v, n) for n, v in node.items() if op[n] == o]
    print(f'== {o}: {100*sum(v for v,_ in items)/tot:.1f} %, {cnt[o]/runs:.0f} kernels/run')
    for v, n in sorted(items, reverse=True)[:12]: print(f'   {v/runs:6.1f} us {n} {shapes[n]}')
