"""Session 12 ad-hoc script, archived as it ran. onnxruntime profile (1 thread, 10-agent FT scene, 200 runs) of each ONNX file given: share of kernel time by op type and by module. Usage: ... profile_graphs.py A.onnx [B.onnx ...]; profiles go to /tmp/s12/prof_<name>*.json"""
import sys, json, glob, os, collections, time
sys.path.insert(0,'.')
import numpy as np
from tools.client_cli import load_scenes
from tools.bench import refiner_feeds, resize_agents, session
scenes=load_scenes('/tmp/val_root','DR_USA_Roundabout_FT/vehicle_tracks_008',8,'.cache/scenes')
feeds=refiner_feeds(scenes,'artifacts')
f=resize_agents(feeds[0],10)
for name in sys.argv[1:]:
    s=session(f'{name}')
    names=[i.name for i in s.get_inputs()]
    if 'baseline' in name:
        from model import io_spec
        fd={k:f[k] for k in names if k in f}
        missing=[k for k in names if k not in f]
        if missing: print('baseline needs', missing); continue
    else: fd={k:f[k] for k in names}
    for _ in range(50): s.run(None,fd)
    t=time.perf_counter(); 
    for _ in range(200): s.run(None,fd)
    print(name,'p-mean ms %.3f'%((time.perf_counter()-t)/200*1e3))
    ps=session(f'{name}','/tmp/s12/prof_'+os.path.basename(name))
    for _ in range(30): ps.run(None,fd)
    for _ in range(200): ps.run(None,fd)
    p=ps.end_profiling(); ev=json.load(open(p))
    op=collections.Counter(); mod=collections.Counter(); n=collections.Counter()
    for e in ev:
        if e.get('cat')!='Node' or not e['name'].endswith('_kernel_time'): continue
        nm=e['name'][:-12]; o=e['args'].get('op_name','?')
        op[o]+=e['dur']; n[o]+=1
        parts=nm.strip('/').split('/'); key='/'.join(parts[:2]) if len(parts)>1 else '(top)'
        mod[key]+=e['dur']
    tot=sum(op.values())
    print(' kernels/inference', sum(n.values())/230, 'profiled us/inf %.0f'%(tot/230))
    for o,d in op.most_common(14): print('  op %-14s %5.1f%% n=%d'%(o,100*d/tot,n[o]/230))
    for o,d in mod.most_common(16): print('  mod %-40s %5.1f%%'%(o,100*d/tot))
