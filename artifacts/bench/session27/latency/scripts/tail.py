"""Where does the issue's p99 come from? The issue's closed loop (8 workers, 1 scene per request, the loadtest's
64 real scenes of DR_USA_Roundabout_FT/vehicle_tracks_008), every request's latency kept with its scene's agent and
lane counts. Prints latency percentiles overall and per agent-count group, and the share of the slowest 1 % that
are each size. Session 27.

    python tail.py TARGET SECONDS OUT.json
"""

from __future__ import annotations

import asyncio
import json
import sys
import time
from collections import Counter

import grpc
import numpy as np

from service.client import channel_options
from tools.client_cli import baseline_modes, load_scenes, to_protos
from tools.loadtest import METHOD
from service._proto import refiner_pb2 as pb


async def main(target: str, secs: float, out: str) -> None:
    scenes = load_scenes("/tmp/val_root", "DR_USA_Roundabout_FT/vehicle_tracks_008", 64, ".cache/scenes")
    modes, _ = baseline_modes(scenes, "artifacts")
    protos = to_protos(scenes, modes)
    bodies = [pb.RefineRequest(scenes=[s]).SerializeToString() for s in protos]
    agents = [len(s.agents) for s in protos]
    lanes = [len(s.lanes) for s in protos]
    rec: list[tuple[int, float]] = []
    async with grpc.aio.insecure_channel(target, options=channel_options()) as ch:
        call = ch.unary_unary(METHOD)
        await ch.channel_ready()
        end = time.perf_counter() + secs
        counter = iter(range(10**9))

        async def worker(w: int) -> None:
            while time.perf_counter() < end:
                i = (next(counter) + w) % len(bodies)
                t0 = time.perf_counter()
                await call(bodies[i], timeout=1.0)
                rec.append((i, time.perf_counter() - t0))

        t0 = time.perf_counter()
        await asyncio.gather(*(worker(w) for w in range(8)))
        wall = time.perf_counter() - t0
    idx = np.array([r[0] for r in rec])
    lat = np.array([r[1] for r in rec]) * 1e3
    a = np.array(agents)[idx]
    cut = np.percentile(lat, 99)
    groups = [(1, 8), (9, 12), (13, 16), (17, 24), (25, 1000)]
    rows = []
    for lo, hi in groups:
        m = (a >= lo) & (a <= hi)
        if m.any():
            rows.append({"agents": f"{lo}-{hi}", "share": float(m.mean()), "p50": float(np.percentile(lat[m], 50)),
                         "p99": float(np.percentile(lat[m], 99)), "share_of_slowest_1pct": float((m & (lat >= cut)).sum() / max(1, (lat >= cut).sum()))})
    report = {"requests": len(rec), "scenes_per_s": len(rec) / wall, "p50": float(np.percentile(lat, 50)),
              "p90": float(np.percentile(lat, 90)), "p99": float(cut), "max": float(lat.max()),
              "agents_hist": dict(Counter(agents)), "lanes_mean": float(np.mean(lanes)), "by_agents": rows}
    # latency over time in 0.5 s bins of completion order (bursts?)
    json.dump(report, open(out, "w"), indent=1)
    print(json.dumps({k: v for k, v in report.items() if k != "agents_hist"}, indent=1))
    print("agents per scene:", sorted(Counter(agents).items()))


if __name__ == "__main__":
    asyncio.run(main(sys.argv[1], float(sys.argv[2]), sys.argv[3]))
