"""Session 13 ad-hoc script, archived as it ran. The per-request Python work of the serving path, in process, on
the load test's 64 real scenes (FT 008, 11.1 agents, 52 lane pieces, the shipped baseline's modes): decode with a
warm lane cache and without, encode + serialise a 1-scene response. Run once per code version, e.g.
`PYTHONPATH=<old checkout> .venv/bin/python artifacts/bench/session13/scripts/codec_bench.py` and without."""
import sys, time, warnings; warnings.filterwarnings('ignore')
import numpy as np
from tools.client_cli import load_scenes, baseline_modes, to_protos
from tools.loadtest import build_requests
from service._proto import refiner_pb2 as pb
from service import codec, servicer
from service.lane_cache import LaneCache
from service.engine import Engine
from service.pipeline import refine_batch

print('codec from', codec.__file__)
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64, '.cache/scenes')
modes, _ = baseline_modes(scenes, 'artifacts')
parsed = [pb.RefineRequest.FromString(r) for r in build_requests(to_protos(scenes, modes), 1, 64)]
eng, cache = Engine.load('artifacts', 1, 1), LaneCache(256)


def timeit(name, fn, n=3000):
    for i in range(64):
        fn(i)
    t0 = time.perf_counter()
    for i in range(n):
        fn(i)
    print(f'{name:34s} {(time.perf_counter() - t0) / n * 1e6:8.1f} us')


dec = [codec.decode_scene(p.scenes[0], 0, True, False, cache) for p in parsed]
outs = [refine_batch(eng, [d])[0] for d in dec]


def fill(i):
    res = pb.SceneResult(scene_id='x')
    servicer._fill(res, dec[i % 64], outs[i % 64], True, eng)
    return pb.RefineResponse(results=[res]).SerializeToString()


for _ in range(2):
    timeit('decode_scene, lane cache hit', lambda i: codec.decode_scene(parsed[i % 64].scenes[0], 0, True, False, cache))
    timeit('decode_scene, no lane cache', lambda i: codec.decode_scene(parsed[i % 64].scenes[0], 0, True, False), 1000)
    timeit('fill + serialize response', fill)
