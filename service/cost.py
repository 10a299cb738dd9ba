"""Batch cost model for admission: seconds per padded agent slot, learnt online per batch size.

A batch of B scenes padded to A agents has B x A agent slots. Its cost is not linear in the slots (fixed
overhead dominates small batches, agent-agent attention grows faster than linearly in large ones), so the
model keeps one exponentially weighted average of seconds-per-slot for each power-of-two size class and
estimates a batch from its own class, or, where that class was never measured, from the nearest measured one
(proportionally). Every executed batch updates its class, so the estimate follows what the server measures
now, and one huge batch cannot pin the estimate of small requests: they are judged by their own class as
soon as one of them has run. Before any measurement the model estimates 0 s (admission then admits).
"""

from __future__ import annotations

CLASSES = 16  # size classes 1, 2-3, 4-7, ..., >= 2**15 slots


class CostModel:
    """Online estimate of one batch's seconds from its padded agent slots (B x A_max)."""

    def __init__(self, decay: float = 0.7) -> None:
        if not 0.0 < decay < 1.0:
            raise ValueError(f"decay must be in (0, 1), got {decay}")
        self.decay = decay
        self._per_slot: list[float | None] = [None] * CLASSES

    @staticmethod
    def size_class(slots: int) -> int:
        return min(CLASSES - 1, max(1, slots).bit_length() - 1)

    def observe(self, slots: int, seconds: float) -> None:
        c = self.size_class(slots)
        rate = seconds / max(1, slots)
        old = self._per_slot[c]
        self._per_slot[c] = rate if old is None else self.decay * old + (1.0 - self.decay) * rate

    def per_slot(self, slots: int) -> float:
        """Seconds per slot for a batch of this size: its own class, else the nearest measured class."""
        c = self.size_class(slots)
        measured = [(abs(i - c), i) for i, r in enumerate(self._per_slot) if r is not None]
        if not measured:
            return 0.0
        return float(self._per_slot[min(measured)[1]])  # type: ignore[arg-type]

    def seconds(self, slots: int, batches: int = 1) -> float:
        """Estimated time of `batches` equal batches holding `slots` padded agent slots in all."""
        if slots <= 0 or batches <= 0:
            return 0.0
        return self.per_slot(max(1, slots // batches)) * slots
