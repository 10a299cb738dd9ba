import sys,time,numpy as np, os
sys.path.insert(1,'/work/main'); os.chdir('/work/main')
import onnxruntime as ort
from tools.bench import refiner_feeds, resize_agents
from tools.client_cli import load_scenes
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 4, '.cache/scenes')
f0 = refiner_feeds(scenes, 'artifacts')[0]
def mk(**kw):
    o = ort.SessionOptions(); o.intra_op_num_threads = o.inter_op_num_threads = 1
    o.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    o.graph_optimization_level = kw.pop('level', ort.GraphOptimizationLevel.ORT_ENABLE_ALL)
    for k, v in kw.pop('cfg', {}).items(): o.add_session_config_entry(k, v)
    for k, v in kw.items(): setattr(o, k, v)
    return ort.InferenceSession('artifacts/refiner.onnx', o, providers=['CPUExecutionProvider'])
vars_ = {
 'default': mk(),
 'no_mem_pattern': mk(enable_mem_pattern=False),
 'no_arena': mk(enable_cpu_mem_arena=False),
 'daz': mk(cfg={'session.set_denormal_as_zero': '1'}),
 'no_spin': mk(cfg={'session.intra_op.allow_spinning': '0'}),
 'extended': mk(level=ort.GraphOptimizationLevel.ORT_ENABLE_EXTENDED),
}
names=[i.name for i in vars_['default'].get_inputs()]
for n in (int(a) for a in sys.argv[1:] or ['10']):
    f = resize_agents(f0, n); fd = {k: f[k] for k in names}
    for s in vars_.values():
        for _ in range(20): s.run(None, fd)
    res = {k: [] for k in vars_}
    for rep in range(6):
        for k, s in vars_.items():
            t = []
            for _ in range(60):
                t0 = time.perf_counter(); s.run(None, fd); t.append(time.perf_counter() - t0)
            res[k].append(np.median(t))
    base = np.median(res['default'])
    print(n, {k: f'{1e3*np.median(v):.3f} ({np.median(v)/base:.3f})' for k, v in res.items()})
