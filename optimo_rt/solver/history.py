"""The iterate history: every evaluation the optimizer made, in a fixed-capacity ring.

Written by the solver thread only; read from any thread (reads return immutable copies). Capacity
comes from a memory budget; when the ring is full the oldest probes are dropped, but the original
motion (iterate 0) and the best-so-far iterates (kept in a ring of their own) stay readable far longer.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.curves import FloatArray

DEFAULT_BUDGET_BYTES = 64 * 1024 * 1024
TERM_COUNT = 3  # torque, param, traj (scenes with extra terms have more)


@dataclass(frozen=True)
class Iterate:
    """One evaluation: its index (0 = the original motion), x, the total and each term."""

    index: int
    x: FloatArray
    total: float
    terms: tuple[float, ...]
    is_best: bool  # a new best of its generation when it was evaluated
    generation: int  # increments when the weights change (costs of different generations differ)


class _Ring:
    def __init__(self, capacity: int, n: int, term_count: int) -> None:
        self.capacity = max(int(capacity), 1)
        self.x = np.zeros((self.capacity, n))
        self.total = np.zeros(self.capacity)
        self.terms = np.zeros((self.capacity, term_count))
        self.index = np.full(self.capacity, -1, dtype=np.int64)
        self.best = np.zeros(self.capacity, dtype=bool)
        self.generation = np.zeros(self.capacity, dtype=np.int64)
        self.count = 0  # ever appended

    def append(self, it: Iterate) -> None:
        slot = self.count % self.capacity
        self.x[slot] = it.x
        self.total[slot] = it.total
        self.terms[slot] = it.terms
        self.index[slot] = it.index
        self.best[slot] = it.is_best
        self.generation[slot] = it.generation
        self.count += 1

    def order(self) -> NDArray[np.intp]:
        """Slots from oldest to newest."""
        if self.count <= self.capacity:
            return np.arange(self.count)
        start = self.count % self.capacity
        return (np.arange(self.capacity) + start) % self.capacity

    def read(self, slot: int) -> Iterate:
        x = self.x[slot].copy()
        x.setflags(write=False)
        return Iterate(
            int(self.index[slot]),
            x,
            float(self.total[slot]),
            tuple(float(v) for v in self.terms[slot]),
            bool(self.best[slot]),
            int(self.generation[slot]),
        )

    def find(self, index: int) -> int | None:
        guess = index % self.capacity  # the probe ring holds indices in order: usually a direct hit
        if self.index[guess] == index:
            return guess
        slots = np.nonzero(self.index[: min(self.count, self.capacity)] == index)[0]
        return int(slots[0]) if len(slots) else None


class IterateHistory:
    """Thread-safe record of the iterates of one optimization session."""

    @staticmethod
    def bytes_per_record(n: int, term_count: int = TERM_COUNT) -> int:
        return 8 * n + 8 * (term_count + 1) + 8 + 1 + 8

    def __init__(
        self, n: int, budget_bytes: int = DEFAULT_BUDGET_BYTES, term_count: int = TERM_COUNT
    ) -> None:
        """Three quarters of the budget hold every probe, one quarter the best-so-far iterates."""
        capacity = max(budget_bytes // self.bytes_per_record(n, term_count), 16)
        self.n = n
        self._all = _Ring(capacity * 3 // 4, n, term_count)
        self._best = _Ring(max(capacity // 4, 4), n, term_count)
        self._original: Iterate | None = None
        self._lock = threading.Lock()

    @property
    def capacity(self) -> int:
        return self._all.capacity

    def append(self, it: Iterate) -> None:
        with self._lock:
            if it.index == 0:
                self._original = it
            self._all.append(it)
            if it.is_best:
                self._best.append(it)

    def __len__(self) -> int:
        """Iterates ever recorded (some may have left the ring)."""
        with self._lock:
            return self._all.count

    @property
    def original(self) -> Iterate | None:
        return self._original

    def latest(self) -> Iterate | None:
        with self._lock:
            if self._all.count == 0:
                return None
            return self._all.read((self._all.count - 1) % self._all.capacity)

    def best(self) -> Iterate | None:
        """The newest best-so-far iterate (of the latest generation that has one)."""
        with self._lock:
            if self._best.count == 0:
                return self._original
            return self._best.read((self._best.count - 1) % self._best.capacity)

    def indices(self, best_only: bool = True) -> NDArray[np.int64]:
        """Indices still readable, oldest first: the best-so-far sequence, or every probe."""
        with self._lock:
            ring = self._best if best_only else self._all
            out = ring.index[ring.order()]
            if self._original is not None and (len(out) == 0 or out[0] != 0):
                out = np.concatenate([[0], out])
            return out.astype(np.int64)

    def totals(self, best_only: bool = False) -> tuple[NDArray[np.int64], FloatArray]:
        """Indices and totals still readable (for the cost-against-evaluation plot)."""
        with self._lock:
            ring = self._best if best_only else self._all
            order = ring.order()
            return ring.index[order].copy(), ring.total[order].copy()

    def generation_starts(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Where each generation after the first begins among the probes still readable: the index of
        its first probe, and its number (the weights changed there: a new objective)."""
        with self._lock:
            order = self._all.order()
            index, generation = self._all.index[order], self._all.generation[order]
            first = np.flatnonzero(np.diff(generation) != 0) + 1
            return index[first].astype(np.int64), generation[first].astype(np.int64)

    def get(self, index: int) -> Iterate:
        """The iterate with this index; KeyError when it has left the ring."""
        with self._lock:
            if index == 0 and self._original is not None:
                return self._original
            for ring in (self._all, self._best):
                slot = ring.find(index)
                if slot is not None:
                    return ring.read(slot)
        raise KeyError(f"iterate {index} is no longer in the history")
