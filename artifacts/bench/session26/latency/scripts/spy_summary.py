"""spy_summary.py RAW [THREAD]: share of a thread's py-spy samples (raw collapsed stacks recorded with --threads) in
each function, inclusive and exclusive; THREAD is a substring of the thread's name (default MainThread).
Reads RAW or RAW.gz. Session 26, issue 14."""

from __future__ import annotations

import collections
import gzip
import re
import sys
from pathlib import Path


def main(raw: str, thread: str = "MainThread") -> None:
    path = Path(raw)
    text = gzip.open(path, "rt").read() if path.suffix == ".gz" else path.read_text()
    incl: collections.Counter[str] = collections.Counter()
    excl: collections.Counter[str] = collections.Counter()
    threads: collections.Counter[str] = collections.Counter()
    n = 0
    for line in text.splitlines():
        stack, count = line.rsplit(" ", 1)
        frames = stack.split(";")
        threads[frames[0]] += int(count)
        if thread not in frames[0]:
            continue
        n += int(count)
        names = [re.sub(r" \(.*?:\d+\)$", "", f) for f in frames[1:]] or ["(no Python frame)"]
        excl[names[-1]] += int(count)
        for f in set(names):
            incl[f] += int(count)
    print("samples per thread:", dict(threads.most_common()))
    print(f"{thread}: {n} samples")
    for title, counts, top in (("inclusive", incl, 40), ("exclusive", excl, 20)):
        print(f"--- {title}")
        for name, c in counts.most_common(top):
            print(f"{100 * c / n:5.1f} % {name[:110]}")


if __name__ == "__main__":
    main(*sys.argv[1:])
