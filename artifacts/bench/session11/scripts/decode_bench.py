import sys, os, time
sys.path.insert(1, '/work/main'); os.chdir('/work/main')
import numpy as np
from tools.client_cli import load_scenes, baseline_modes, to_protos
from service._proto import refiner_pb2 as pb
from service import codec
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64)
modes, _ = baseline_modes(scenes, 'artifacts')
protos = to_protos(scenes, modes)
raw = [pb.RefineRequest(scenes=[p]).SerializeToString() for p in protos]
reqs = [pb.RefineRequest.FromString(r) for r in raw]
def t(fn, reps=5):
    best = 1e9
    for _ in range(reps):
        t0 = time.perf_counter()
        for r in reqs: fn(r.scenes[0])
        best = min(best, (time.perf_counter() - t0) / len(reqs))
    return round(best * 1e6, 1)
F = 360
def arr_list(s):  # current
    return np.array([a.modes_xy for a in s.agents], dtype=np.float32)
def arr_fromiter(s):
    n = len(s.agents)
    return np.fromiter((x for a in s.agents for x in a.modes_xy), np.float32, count=n * F)
def arr_each(s):
    return np.stack([np.asarray(a.modes_xy, np.float32) for a in s.agents])
def arr_fromiter_each(s):
    out = np.empty((len(s.agents), F), np.float32)
    for i, a in enumerate(s.agents): out[i] = np.fromiter(a.modes_xy, np.float32, count=F)
    return out
def arr_list_list(s):
    return np.array([list(a.modes_xy) for a in s.agents], dtype=np.float32)
import array
def arr_array(s):
    return np.frombuffer(b"".join(array.array('f', a.modes_xy).tobytes() for a in s.agents), np.float32)
print("agents", np.mean([len(r.scenes[0].agents) for r in reqs]), "lanes", np.mean([len(r.scenes[0].lanes) for r in reqs]))
for _ in range(2):
    print({f.__name__: t(f) for f in (arr_list, arr_fromiter, arr_each, arr_fromiter_each, arr_list_list, arr_array)})
    print("decode_scene nocache", t(lambda s: codec.decode_scene(s, 0, True, False, None)))
    from service.lane_cache import LaneCache
    lc = LaneCache(256)
    print("decode_scene cache", t(lambda s: codec.decode_scene(s, 0, True, False, lc)))
    print("_agents", t(lambda s: codec._agents(s, "p", True, False)))
import cProfile, pstats
pr = cProfile.Profile(); pr.enable()
for _ in range(20):
    for r in reqs: codec.decode_scene(r.scenes[0], 0, True, False, lc)
pr.disable(); pstats.Stats(pr).sort_stats("tottime").print_stats(18)
