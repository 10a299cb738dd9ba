"""Session 27 probe: random-weight refiner checkpoints, 0.10.4's configuration but for the named changes (timing
only; a context-free refiner cannot be exported under the contract: its history inputs go unused; session 15's width_probe.py with more variants). Writes /tmp/s27/probe/NAME.pt."""
import sys
from dataclasses import asdict
from pathlib import Path

sys.path.insert(0, "/work/main")
import torch  # noqa: E402

from model.harness import load_checkpoint, save_checkpoint  # noqa: E402
from model.refiner.network import SRefiner, refiner_config_from_dict  # noqa: E402

VARIANTS = {
    "w64": {},
    "w32": {"dim": 32, "heads": 4},
    "w16": {"dim": 16, "heads": 2},
    "w64_notopo": {"topology": "none"},
    "w16_notopo": {"dim": 16, "heads": 2, "topology": "none"},
    "w32_notopo": {"dim": 32, "heads": 4, "topology": "none"},
}
s = load_checkpoint("artifacts/refiner.pt")
out = Path("/tmp/s27/probe")
out.mkdir(parents=True, exist_ok=True)
torch.manual_seed(0)
for name, change in VARIANTS.items():
    cfg = refiner_config_from_dict({**s["config"], **change})
    save_checkpoint(str(out / f"{name}.pt"), asdict(cfg), SRefiner(cfg).state_dict(), s["meta"])
    print(name, change)
