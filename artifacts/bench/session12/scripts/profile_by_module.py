"""Session 12 ad-hoc script, archived as it ran. Break down a profile of profile_graphs.py: ... profile_by_module.py <onnx file name> <node-name prefix> <depth>"""
import json, glob, collections, sys
p=sorted(glob.glob(f'/tmp/s12/prof_{sys.argv[1]}*.json'))[-1]; ev=json.load(open(p))
pre=sys.argv[2]; depth=int(sys.argv[3])
mod=collections.Counter(); n=collections.Counter(); tot=0; ops=collections.Counter()
for e in ev:
    if e.get('cat')!='Node' or not e['name'].endswith('_kernel_time'): continue
    nm=e['name'][:-12]; tot+=e['dur']
    if not nm.strip('/').startswith(pre): continue
    parts=nm.strip('/').split('/'); key='/'.join(parts[:depth])
    mod[key]+=e['dur']; n[key]+=1; ops[(key,e['args'].get('op_name'))]+=e['dur']
for o,d in mod.most_common(25): print('  %-60s %5.1f%% n=%d'%(o,100*d/tot,n[o]/230))
print('top ops')
for o,d in ops.most_common(15): print('  %-70s %5.1f%%'%(o,100*d/tot))
