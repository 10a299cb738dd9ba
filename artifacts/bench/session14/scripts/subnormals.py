"""Session 14 ad-hoc script: counts subnormal float32 values in every module output (torch, 32 real scenes of the
bench recording) and in the weights of each refiner checkpoint. Usage: .venv/bin/python subnormals.py A.pt B.pt"""
import sys, warnings; warnings.filterwarnings('ignore'); sys.path.insert(0, '.')
import torch, numpy as np
from tools.client_cli import load_scenes
from tools.bench import refiner_feeds
from model.refiner.network import build_from_checkpoint
torch.set_num_threads(1)
sc = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 32, '.cache/scenes')
feeds = refiner_feeds(sc, 'artifacts')
for ck in sys.argv[1:]:
    m, _ = build_from_checkpoint(ck)
    cnt = [0, 0]
    def hook(mod, inp, out):
        if isinstance(out, torch.Tensor) and out.dtype == torch.float32:
            a = out.abs(); cnt[0] += int(((a > 0) & (a < 1.1754944e-38)).sum()); cnt[1] += out.numel()
    hs = [mm.register_forward_hook(hook) for mm in m.modules()]
    with torch.inference_mode():
        for f in feeds: m(*[torch.from_numpy(f[k]) for k in ('modes','hist_xy','hist_mask','pose','agent_mask','lanes','lane_attr','lane_mask')])
    print(ck, 'subnormal module outputs', cnt[0], 'of', cnt[1])
    sd = m.state_dict(); w = torch.cat([v.flatten() for v in sd.values() if v.dtype == torch.float32]).abs()
    print('  subnormal weights', int(((w > 0) & (w < 1.1754944e-38)).sum()), 'tiny (<1e-30)', int(((w > 0) & (w < 1e-30)).sum()))
