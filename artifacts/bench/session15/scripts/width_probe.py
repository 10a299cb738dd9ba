"""Session 15 probe: random-weight refiner checkpoints at width 32 and 48 (0.10.0's config otherwise), for timing only."""
import sys, torch
sys.path.insert(0, '/work/main')
from model.harness import load_checkpoint, save_checkpoint
from model.refiner.network import SRefiner, refiner_config_from_dict
from dataclasses import asdict
s = load_checkpoint('artifacts/refiner.pt')
for dim, heads in ((32, 4), (48, 8)):
    cfg = refiner_config_from_dict({**s['config'], 'dim': dim, 'heads': heads})
    m = SRefiner(cfg)
    save_checkpoint(f'/tmp/s15/w{dim}.pt', asdict(cfg), m.state_dict(), s['meta'])
