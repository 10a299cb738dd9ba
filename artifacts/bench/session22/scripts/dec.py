import sys, time, argparse, cProfile, pstats
sys.path.insert(1, '/work/main')
from tools.loadtest import _scenes
from service.codec import decode_scene
from service.lane_cache import LaneCache
ns = argparse.Namespace(synthetic=False, data_root='/tmp/val_root', recording='DR_USA_Roundabout_FT/vehicle_tracks_008', num_scenes=64, cache_dir='.cache/scenes', model_dir='artifacts')
sc = _scenes(ns); cache = LaneCache(256)
for s in sc: decode_scene(s, 0, True, False, cache)
t = time.perf_counter(); R = 20
for _ in range(R):
    for s in sc: decode_scene(s, 0, True, False, cache)
print('decode_scene with lane cache: %.1f us/scene' % ((time.perf_counter() - t) / R / len(sc) * 1e6))
pr = cProfile.Profile(); pr.enable()
for _ in range(R):
    for s in sc: decode_scene(s, 0, True, False, cache)
pr.disable(); pstats.Stats(pr).sort_stats('tottime').print_stats(18)
