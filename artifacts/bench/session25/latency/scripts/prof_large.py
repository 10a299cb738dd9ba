import collections, sys
from kernels import load_feeds, profile
onnx = sys.argv[1] if len(sys.argv) > 1 else 'artifacts/refiner.onnx'
lo = int(sys.argv[2]) if len(sys.argv) > 2 else 13
feeds = load_feeds()
na = [int(f['agent_mask'].sum()) for f in feeds]; nl=[int(f['lane_mask'].sum()) for f in feeds]
print('agents', na); print('lanes', nl)
print(sum(a >= lo for a in na), 'scenes with >=', lo)
node, op, shapes, _, runs = profile(onnx, feeds, lambda f: f['agent_mask'].sum() >= lo, 3, '/tmp/s25/pl')
by = collections.Counter()
for n, v in node.items(): by[op[n]] += v
tot = sum(by.values())
print('kernel us/run', tot / runs)
for k, v in by.most_common(20): print(f'{k:20s} {100*v/tot:5.1f} %')
for k, v in node.most_common(30): print(f'{100*v/tot:5.2f} % {v/runs:7.1f} us {k} {shapes[k]}')
grp = collections.Counter()
for k, v in node.items():
    p = k.split('/')
    g = p[2] if len(p) > 3 else 'top:' + (k.split('/')[-1].rstrip('_0123456789'))
    grp[g.split('.')[0]] += v
for k, v in grp.most_common(40): print(f'{100*v/tot:5.1f} % {v/runs:7.1f} us {k}')
print('--- context')
grp = collections.Counter(); sh={}
for k, v in node.items():
    p = k.split('/')
    if len(p) > 3 and p[2].startswith('context'):
        g='/'.join(p[2:4]) if len(p)>4 else p[2]+'/'+p[3].rstrip('_0123456789'); grp[g] += v
for k, v in grp.most_common(30): print(f'{100*v/tot:5.1f} % {v/runs:7.1f} us {k}')
