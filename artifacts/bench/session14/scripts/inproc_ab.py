"""Session 14 ad-hoc script: the server's per-request path in process (decode with lane cache, refine_batch on one
scene, encode_result + serialise) for two model directories, alternating per scene; CPU ms per request.
Usage: .venv/bin/python artifacts/bench/session14/scripts/inproc_ab.py DIR_A DIR_B [PASSES]"""
import sys, time, os, numpy as np
sys.path.insert(1, '/work/main'); os.chdir('/work/main')
from pathlib import Path
from tools.client_cli import load_scenes, baseline_modes, to_protos
from service import codec, pipeline
from service.engine import Engine
from service.lane_cache import LaneCache
from service._proto import refiner_pb2 as pb
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64, '.cache/scenes')
modes, _ = baseline_modes(scenes, 'artifacts')
protos = to_protos(scenes, modes)
engines = [Engine.load(Path(d), 1, 1) for d in sys.argv[1:3]]
caches = [LaneCache(256), LaneCache(256)]
def one(k, i):
    arr = codec.decode_scene(protos[i], 0, True, False, caches[k])
    out = pipeline.refine_batch(engines[k], [arr])[0]
    res = pb.SceneResult(scene_id='x')
    codec.encode_result(res, arr.ids, out.refined)
    return res.SerializeToString()
tot = [[0.0, 0.0], [0.0, 0.0]]  # [model][decode+run, total]
for k in (0, 1):
    for i in range(len(protos)): one(k, i)
for p in range(int(sys.argv[3]) if len(sys.argv) > 3 else 6):
    for i in range(len(protos)):
        for k in ((0, 1) if (i + p) % 2 == 0 else (1, 0)):
            t0 = time.process_time(); one(k, i); tot[k][0] += time.process_time() - t0
n = (int(sys.argv[3]) if len(sys.argv) > 3 else 6) * len(protos)
print('A', sys.argv[1], 'ms/request', round(1e3 * tot[0][0] / n, 3), '| B', sys.argv[2], round(1e3 * tot[1][0] / n, 3), '| B/A', round(tot[1][0] / tot[0][0], 4))
