"""Sampling many curves at many times at once, for the cost evaluation's hot path.

Key times never change during an optimization, so which segment holds each sample is found once;
each evaluation then only rebuilds the Bezier control points from the current tangents and solves
for the curve parameter, all channels and samples in one vectorized pass.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.curves import (
    FloatArray,
    T,
    V,
    sample_jerk,
    sample_jerk_rows,
    sample_rows,
    sample_segments,
    segment_index,
)


class CurveBatch:
    """C channels sampled at ``times`` (N,): one key table (Ktot, 5) split by ``key_offset`` (C+1,)."""

    def __init__(self, keys: FloatArray, key_offset: NDArray[np.intp], times: FloatArray) -> None:
        self.times = np.asarray(times, dtype=np.float64)
        self.channels = len(key_offset) - 1
        n = len(self.times)
        starts: list[NDArray[np.intp]] = []
        flat: list[NDArray[np.intp]] = []
        hold = np.zeros((self.channels, n))
        for c in range(self.channels):
            lo, hi = int(key_offset[c]), int(key_offset[c + 1])
            k = keys[lo:hi]
            hold[c] = np.where(self.times <= k[0, T], k[0, V], k[-1, V])
            if hi - lo < 2:
                continue
            seg, inside = segment_index(k[:, T], self.times)
            idx = np.nonzero(inside)[0]
            starts.append(lo + seg[idx])
            flat.append(c * n + idx)
        self._start = np.concatenate(starts) if starts else np.zeros(0, dtype=np.intp)
        self._flat = np.concatenate(flat) if flat else np.zeros(0, dtype=np.intp)
        self._t = np.tile(self.times, self.channels)[self._flat] if self.channels else np.zeros(0)
        self._hold = hold
        self._pairs: tuple[bytes, NDArray[np.intp], NDArray[np.intp]] | None = None

    def evaluate(self, keys: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Values, d/dt and d2/dt2 per frame, each (C, N), for the key table ``keys`` (same layout)."""
        value = self._hold.copy()
        d1 = np.zeros_like(value)
        d2 = np.zeros_like(value)
        if len(self._flat):
            v, a, b = sample_segments(keys, self._start, self._t)
            value.flat[self._flat] = v
            d1.flat[self._flat] = a
            d2.flat[self._flat] = b
        return value, d1, d2

    def jerk(self, keys: FloatArray) -> FloatArray:
        """d3/dt3 per frame^3, (C, N); zero outside the keyed range."""
        out = np.zeros_like(self._hold)
        if len(self._flat):
            out.flat[self._flat] = sample_jerk(keys, self._start, self._t)
        return out

    def sensitivity(
        self, keys: FloatArray, rows: NDArray[np.intp], cols: NDArray[np.intp], jerk: bool = False
    ) -> Sensitivity:
        """How each parameter (key row ``rows[i]``, column ``cols[i]`` of ``keys``) moves the samples it
        reaches: only those of the two segments beside its key are re-evaluated (central differences).
        """
        starts = self._start
        key = rows.tobytes()
        if self._pairs is None or self._pairs[0] != key:
            pair_lists = [np.nonzero((starts == r) | (starts == r - 1))[0] for r in rows]
            pairs = np.concatenate(pair_lists) if pair_lists else np.zeros(0, dtype=np.intp)
            param = np.repeat(np.arange(len(rows)), [len(p) for p in pair_lists])
            self._pairs = (key, pairs, param)
        _, pairs, param = self._pairs
        k0 = keys[starts[pairs]]
        k1 = keys[starts[pairs] + 1]
        t = self._t[pairs]
        on0 = starts[pairs] == rows[param]
        col = cols[param]
        h = np.where(col == 2, 1e-7, 1e-6 * np.maximum(np.abs(keys[rows[param], col]), 1.0))
        out: list[FloatArray] = []
        for sign in (1.0, -1.0):
            a, b = k0.copy(), k1.copy()
            idx = np.arange(len(pairs))
            a[idx[on0], col[on0]] += sign * h[on0]
            b[idx[~on0], col[~on0]] += sign * h[~on0]
            v, d1, d2 = sample_rows(a, b, t)
            out += [v, d1, d2]
            if jerk:
                out.append(sample_jerk_rows(a, b, t))
        width = 4 if jerk else 3
        plus, minus = out[:width], out[width:]
        deriv = [(p - m) / (2.0 * h) for p, m in zip(plus, minus, strict=True)]
        n = len(self.times)
        flat = self._flat[pairs]
        return Sensitivity(
            param=param,
            channel=flat // n,
            sample=flat % n,
            value=deriv[0],
            d1=deriv[1],
            d2=deriv[2],
            jerk=deriv[3] if jerk else None,
        )


@dataclass(frozen=True)
class Sensitivity:
    """d(sample)/d(parameter) for every (parameter, reached sample) pair, flattened (P,)."""

    param: NDArray[np.intp]
    channel: NDArray[np.intp]
    sample: NDArray[np.intp]
    value: FloatArray
    d1: FloatArray
    d2: FloatArray
    jerk: FloatArray | None
