"""`srefiner serve` with the refiner replaced by a stand-in that costs FRACTION of the real one's CPU time
(issue 14: how cheap must the model get for the load-test targets?). Session 27.

The first REAL_RUNS runs of each batch shape (scenes, agents, lanes) run the real refiner and record its thread CPU
time (median); later runs of that shape burn FRACTION x that time in C (spin.c through ctypes, GIL released like
onnxruntime's run) and return the input modes (same shapes and bytes as a real answer). Everything else (gRPC,
decode, batcher, encode, metrics) is make serve's own code.

    python emulate.py FRACTION [srefiner serve flags...]
"""

from __future__ import annotations

import ctypes
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REAL_RUNS = 3


def _spin_lib() -> ctypes.CDLL:
    so = Path("/tmp/s27_spin.so")
    if not so.exists():
        subprocess.run(["gcc", "-O1", "-shared", "-fPIC", "-o", str(so), str(HERE / "spin.c")], check=True)
    lib = ctypes.CDLL(str(so))
    lib.spin.argtypes = [ctypes.c_double]
    return lib


def main() -> int:
    fraction = float(sys.argv[1])
    lib = _spin_lib()
    from service import cli, engine

    real_run = engine.OnnxModel.run
    seen: dict[tuple, list[float]] = {}
    lock = threading.Lock()

    def run(self: engine.OnnxModel, feeds: dict[str, np.ndarray]) -> list[np.ndarray]:
        if self.contract.name != "refiner":
            return real_run(self, feeds)
        key = (feeds["agent_mask"].shape, feeds["lane_mask"].shape if "lane_mask" in feeds else None)
        with lock:
            times = seen.setdefault(key, [])
            learn = len(times) < REAL_RUNS
        if learn:
            t0 = time.thread_time()
            out = real_run(self, feeds)
            with lock:
                times.append(time.thread_time() - t0)
            return out
        lib.spin(fraction * statistics.median(times))
        return [np.array(feeds["modes"], np.float32, copy=True)]

    engine.OnnxModel.run = run
    return cli.main(sys.argv[2:])


if __name__ == "__main__":
    raise SystemExit(main())
