"""train_tiny.py DIM [srefiner train-refiner args...]: `srefiner train-refiner` with the student network replaced by
tiny.TinyRefiner(DIM) (the teacher, if any, stays the SRefiner of its checkpoint). Everything else (data, modes,
augmentation, Laplace loss with the per-step scale, distillation, validation, checkpoints, --resume) is the
project's. Needs model.scale_head=false (the tiny network has no per-sample scale head). Session 27."""
import sys
from pathlib import Path

sys.path.insert(0, "/work/main")
sys.path.insert(0, str(Path(__file__).resolve().parent))
import model.refiner.train as rt  # noqa: E402
from tiny import TinyRefiner  # noqa: E402
from tools.cli import main  # noqa: E402

DIM = int(sys.argv[1])
real = rt.SRefiner
calls = {"n": 0}


def factory(cfg):  # noqa: ANN001, ANN201
    calls["n"] += 1
    return TinyRefiner(DIM) if calls["n"] == 1 else real(cfg)  # RefinerTask builds the student first


rt.SRefiner = factory
sys.exit(main(["train-refiner", *sys.argv[2:]]))
