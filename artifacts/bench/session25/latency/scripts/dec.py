import sys, os, time
sys.path.insert(1, '/work/main'); os.chdir('/work/main')
import numpy as np
from tools.client_cli import load_scenes, baseline_modes, to_protos
from service import codec, wire
from service.lane_cache import LaneCache
from service._proto import refiner_pb2 as pb
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64, '.cache/scenes')
modes, _ = baseline_modes(scenes, 'artifacts')
protos = to_protos(scenes, modes)
reqs = [pb.RefineRequest(scenes=[p]).SerializeToString() for p in protos]
cache = LaneCache(256)
def t(fn, n=5):
    best = 1e9
    for _ in range(n):
        t0 = time.perf_counter(); fn(); best = min(best, time.perf_counter() - t0)
    return best / len(protos) * 1e6
parsed = [pb.RefineRequest.FromString(r) for r in reqs]
print('parse us', t(lambda: [pb.RefineRequest.FromString(r) for r in reqs]))
print('decode_scene (cache hit) us', t(lambda: [codec.decode_scene(q.scenes[0], 0, True, False, cache) for q in parsed]))
print('scene_columns us', t(lambda: [wire.scene_columns(q.scenes[0]) for q in parsed]))
print('serialize scene us', t(lambda: [q.scenes[0].SerializeToString() for q in parsed]))
cols = [wire.scene_columns(q.scenes[0]) for q in parsed]
print('_agents us', t(lambda: [codec._agents(c, 'scenes[0]', True, False) for c in cols]))
print('bytes per request', np.mean([len(r) for r in reqs]))
