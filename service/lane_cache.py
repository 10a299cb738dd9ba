"""Cache of decoded lanes keyed by their bytes: a planning stack resends the same map region every cycle.

A scene's lanes decode to (pieces (L, P, 2) float32, attributes (L, C) float32) by a pure function of the
serialized `Lane` messages (validation, cutting, resampling: `service.codec`), so equal bytes give equal arrays.
The key is a 128-bit BLAKE2b digest of the lanes' serialized bytes in request order. Only lanes that decoded
without error are stored; an entry holds read-only arrays, shared by every scene that hits it.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from collections.abc import Sequence

import numpy as np

from service import metrics as m

Decoded = tuple[np.ndarray, np.ndarray]


def lanes_key(lanes: Sequence[bytes]) -> bytes:
    """Digest of the serialized `Lane`s (`service.wire.SceneColumns.lanes`); order matters: the pieces keep the
    request's lane order."""
    lengths = np.array([len(b) for b in lanes], "<u4").tobytes()  # with them, no two lane lists share a byte stream
    h = hashlib.blake2b(lengths, digest_size=16)
    h.update(b"".join(lanes))
    return h.digest()


class LaneCache:
    """Thread-safe LRU of decoded lanes; `capacity` entries (0 = off: every lookup misses, nothing is kept)."""

    def __init__(self, capacity: int) -> None:
        if capacity < 0:
            raise ValueError(f"lane cache capacity must be >= 0, got {capacity}")
        self.capacity = capacity
        self._items: OrderedDict[bytes, Decoded] = OrderedDict()
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._items)

    def get(self, key: bytes) -> Decoded | None:
        with self._lock:
            hit = self._items.get(key)
            if hit is not None:
                self._items.move_to_end(key)
        m.LANE_CACHE.labels("hit" if hit is not None else "miss").inc()
        return hit

    def put(self, key: bytes, value: Decoded) -> Decoded:
        """Store `value` (its arrays made read-only, as every later hit shares them) and return it."""
        for a in value:
            a.flags.writeable = False
        if self.capacity == 0:
            return value
        with self._lock:
            self._items[key] = value
            self._items.move_to_end(key)
            while len(self._items) > self.capacity:
                self._items.popitem(last=False)
        return value
