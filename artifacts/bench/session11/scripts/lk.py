import sys, os, time, hashlib
sys.path.insert(1, '/work/main'); os.chdir('/work/main')
from tools.client_cli import load_scenes, baseline_modes, to_protos
from service._proto import refiner_pb2 as pb
from service.lane_cache import lanes_key
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64)
modes, _ = baseline_modes(scenes, 'artifacts')
reqs = [pb.RefineRequest.FromString(pb.RefineRequest(scenes=[p]).SerializeToString()) for p in to_protos(scenes, modes)]
def k2(lanes):
    tmp = pb.Scene(); tmp.lanes.extend(lanes)
    return hashlib.blake2b(tmp.SerializeToString(), digest_size=16).digest()
def k3(lanes):
    return hashlib.blake2b(pb.Scene(lanes=lanes).SerializeToString(), digest_size=16).digest()
def t(fn):
    t0 = time.perf_counter()
    for r in reqs: fn(r.scenes[0].lanes)
    return (time.perf_counter() - t0) / len(reqs) * 1e6
for _ in range(5):
    print({f.__name__: round(t(f), 1) for f in (lanes_key, k2, k3)})
# injectivity sanity: distinct keys for distinct lane lists
print(len({k2(r.scenes[0].lanes) for r in reqs}), len({lanes_key(r.scenes[0].lanes) for r in reqs}))
