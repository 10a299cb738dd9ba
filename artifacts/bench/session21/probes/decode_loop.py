import sys, time, argparse
from tools.loadtest import _scenes
from service.codec import decode_scene
ns = argparse.Namespace(synthetic=False, data_root='/tmp/val_root', recording='DR_USA_Roundabout_FT/vehicle_tracks_008', num_scenes=32, cache_dir='.cache/scenes', model_dir='artifacts')
p = _scenes(ns); t = time.time(); n = 0
while time.time() - t < float(sys.argv[1]):
    for s in p: decode_scene(s, 0, True, False); n += 1
print('decodes/s', n / float(sys.argv[1]))
