"""Server-side decomposition of the issue's load test: scrape /metrics before and after a run of tail.py and
print, per histogram, the count, the mean and bucket-interpolated p50/p99 of what happened in between. Session 27.

    python decomp.py METRICS_URL -- CMD...    (CMD: the load, e.g. python tail.py ...)
"""

from __future__ import annotations

import subprocess
import sys
import urllib.request
from collections import defaultdict

from prometheus_client.parser import text_string_to_metric_families

NAMES = ("srefiner_request_latency_seconds", "srefiner_scene_latency_seconds", "srefiner_queue_time_seconds",
         "srefiner_inference_seconds", "srefiner_batch_scenes", "srefiner_batch_agents")


def scrape(url: str) -> dict:
    text = urllib.request.urlopen(url, timeout=5).read().decode()
    out: dict = defaultdict(lambda: {"buckets": defaultdict(float), "sum": 0.0, "count": 0.0})
    for fam in text_string_to_metric_families(text):
        if fam.name not in NAMES:
            continue
        for s in fam.samples:
            key = (fam.name, s.labels.get("model") or s.labels.get("method") or "")
            if s.name.endswith("_bucket"):
                out[key]["buckets"][float(s.labels["le"])] += s.value
            elif s.name.endswith("_sum"):
                out[key]["sum"] += s.value
            elif s.name.endswith("_count"):
                out[key]["count"] += s.value
    return out


def quantile(b: dict, q: float) -> float:
    les = sorted(b)
    total = b[les[-1]]
    if total <= 0:
        return float("nan")
    prev_le, prev_c = 0.0, 0.0
    for le in les:
        if b[le] >= q * total:
            if le == float("inf"):
                return prev_le
            return prev_le + (le - prev_le) * (q * total - prev_c) / max(b[le] - prev_c, 1e-12)
        prev_le, prev_c = le, b[le]
    return les[-1]


def main() -> None:
    url, cmd = sys.argv[1], sys.argv[sys.argv.index("--") + 1:]
    before = scrape(url)
    subprocess.run(cmd, check=True)
    after = scrape(url)
    for key in sorted(after):
        a, b0 = after[key], before.get(key, {"buckets": defaultdict(float), "sum": 0.0, "count": 0.0})
        n = a["count"] - b0["count"]
        if n <= 0:
            continue
        d = {le: a["buckets"][le] - b0["buckets"].get(le, 0.0) for le in a["buckets"]}
        scale = 1e3 if key[0].endswith("_seconds") else 1.0
        unit = "ms" if scale == 1e3 else ""
        print(f"{key[0]:36s} {key[1]:10s} n {n:7.0f} mean {scale * (a['sum'] - b0['sum']) / n:8.2f}{unit} "
              f"p50 {scale * quantile(d, 0.5):8.2f} p99 {scale * quantile(d, 0.99):8.2f}")


if __name__ == "__main__":
    main()
