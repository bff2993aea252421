"""Sampling many curves at many times at once, for the cost evaluation's hot path.

Key times never change during an optimization, so which segment holds each sample is found once;
each evaluation then only rebuilds the Bezier control points from the current tangents and solves
for the curve parameter, all channels and samples in one vectorized pass.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.curves import (
    T_B,
    T_F,
    THETA,
    FloatArray,
    T,
    V,
    _segment_at,
    _SegmentAt,
    sample_jerk,
    sample_jerk_rows,
    sample_rows,
    segment_index,
    segment_rates,
)
from optimo_rt.model.scene import Scene

SENSITIVITY_CHUNK = 200_000  # (parameter, sample) pairs a gradient differentiates at once


class CurveBatch:
    """C channels sampled at ``times`` (N,): one key table (Ktot, 7) split by ``key_offset`` (C+1,)."""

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
        self._at: tuple[bytes, _SegmentAt] | None = None

    def evaluate(self, keys: FloatArray, keep: bool = False) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Values, d/dt and d2/dt2 per frame, each (C, N), for the key table ``keys`` (same layout).
        ``keep``: keep the solved segments for the sensitivities of the same table (a gradient's); a
        plain evaluation leaves no such copy behind (it is as large as the nodes x channels)."""
        value = self._hold.copy()
        d1 = np.zeros_like(value)
        d2 = np.zeros_like(value)
        if len(self._flat):
            cached = keep or (self._at is not None and self._at[0] == keys.tobytes())
            solved = (
                self._segments_at(keys)
                if cached
                else _segment_at(keys[self._start], keys[self._start + 1], self._t)
            )
            v, a, b = segment_rates(solved)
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
        pairs, param = self._reach(rows)
        return self._sensitivity(keys, rows, cols, pairs, param, jerk)

    def sensitivity_chunks(
        self,
        keys: FloatArray,
        rows: NDArray[np.intp],
        cols: NDArray[np.intp],
        jerk: bool = False,
        chunk: int = SENSITIVITY_CHUNK,
    ) -> Iterator[Sensitivity]:
        """:meth:`sensitivity` in pieces of at most ``chunk`` (parameter, sample) pairs, so that its
        temporaries (about 350 bytes a pair) stay bounded on long scenes."""
        pairs, param = self._reach(rows)
        for start in range(0, max(len(pairs), 1), chunk):
            part = slice(start, start + chunk)
            yield self._sensitivity(keys, rows, cols, pairs[part], param[part], jerk)

    def pair_count(self, rows: NDArray[np.intp]) -> int:
        """How many (parameter, sample) pairs :meth:`sensitivity_chunks` yields in all."""
        return len(self._reach(rows)[0])

    def _reach(self, rows: NDArray[np.intp]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """The (segment sample, parameter) pairs: each parameter reaches the samples of the segments
        that start at its key or end there."""
        key = rows.tobytes()
        if self._pairs is None or self._pairs[0] != key:
            starts = self._start
            order = np.argsort(starts, kind="stable")
            sorted_starts = starts[order]
            pair_lists = []
            for r in rows:
                lo, hi = np.searchsorted(sorted_starts, [r - 1, r + 1])
                pair_lists.append(np.sort(order[lo:hi]))
            pairs = np.concatenate(pair_lists) if pair_lists else np.zeros(0, dtype=np.intp)
            param = np.repeat(np.arange(len(rows)), [len(p) for p in pair_lists])
            self._pairs = (key, pairs, param)
        return self._pairs[1], self._pairs[2]

    def _sensitivity(
        self,
        keys: FloatArray,
        rows: NDArray[np.intp],
        cols: NDArray[np.intp],
        pairs: NDArray[np.intp],
        param: NDArray[np.intp],
        jerk: bool,
        exact: bool = True,
    ) -> Sensitivity:
        """Each pair's derivatives: in closed form, or (for the jerk, or ``exact=False``) by central
        differences of re-evaluated segments."""
        starts = self._start
        k0, k1 = keys[starts[pairs]], keys[starts[pairs] + 1]
        on0 = starts[pairs] == rows[param]  # the parameter belongs to the segment's first key
        col = cols[param]
        if exact and not jerk:
            deriv = self._exact(pairs, k0, k1, on0, col, self._segments_at(keys))
        else:
            h = np.where(col == THETA, 1e-7, 1e-6 * np.maximum(np.abs(keys[rows[param], col]), 1.0))
            deriv = self._by_differences(self._t[pairs], k0, k1, on0, col, h, jerk)
        n = len(self.times)
        flat = self._flat[pairs]
        return Sensitivity(
            param, flat // n, flat % n, deriv[0], deriv[1], deriv[2], deriv[3] if jerk else None
        )

    @staticmethod
    def _exact(
        pairs: NDArray[np.intp],
        k0: FloatArray,
        k1: FloatArray,
        on0: NDArray[np.bool_],
        col: NDArray[np.intp],
        at: _SegmentAt,
    ) -> list[FloatArray]:
        """The derivatives in closed form. A handle moves the power-basis coefficients of x(s) and v(s)
        by fixed multiples (out handle (3, -6, 3), in handle (-3, 3, 0) for (a, b, c)); with the node's
        time fixed, x(s) = t moves s by ds = -dx(s) / x'(s), and value, v'/x' and (v'' x' - v' x'') / x'^3
        follow by the chain rule. ``at``: each (channel, node)'s segment, once per gradient."""
        s, x1, x2, v1, v2, a, av = (q[pairs] for q in (at.s, at.dx, at.ddx, at.dv, at.ddv, at.a, at.av))
        tan0, tan1 = np.tan(k0[:, THETA]), np.tan(k1[:, THETA])
        # the parameter's change of the out handle (k0's forward) and the in handle (k1's backward)
        d_out_x = np.where(on0 & (col == T_F), 1.0, 0.0)
        d_in_x = np.where(~on0 & (col == T_B), 1.0, 0.0)
        d_out_v = d_out_x * tan0 + np.where(on0 & (col == THETA), k0[:, T_F] * (1.0 + tan0 * tan0), 0.0)
        d_in_v = d_in_x * tan1 + np.where(~on0 & (col == THETA), k1[:, T_B] * (1.0 + tan1 * tan1), 0.0)
        da, db, dc = 3.0 * (d_out_x - d_in_x), 3.0 * d_in_x - 6.0 * d_out_x, 3.0 * d_out_x
        dav, dbv, dcv = 3.0 * (d_out_v - d_in_v), 3.0 * d_in_v - 6.0 * d_out_v, 3.0 * d_out_v
        ds = -((da * s + db) * s + dc) * s / x1
        dx1 = (3.0 * da * s + 2.0 * db) * s + dc + x2 * ds
        dv1 = (3.0 * dav * s + 2.0 * dbv) * s + dcv + v2 * ds
        dx2 = 6.0 * da * s + 2.0 * db + 6.0 * a * ds
        dv2 = 6.0 * dav * s + 2.0 * dbv + 6.0 * av * ds
        value = ((dav * s + dbv) * s + dcv) * s + v1 * ds
        d1 = (dv1 * x1 - v1 * dx1) / (x1 * x1)
        big_a = v2 * x1 - v1 * x2
        d_big_a = dv2 * x1 + v2 * dx1 - dv1 * x2 - v1 * dx2
        d2 = d_big_a / x1**3 - 3.0 * big_a * dx1 / x1**4
        return [value, d1, d2]

    def _segments_at(self, keys: FloatArray) -> _SegmentAt:
        """Every (channel, node) inside a segment solved for ``keys``: kept for the last table, which an
        evaluation and the sensitivities of its gradient (all their chunks) share."""
        stamp = keys.tobytes()
        if self._at is None or self._at[0] != stamp:
            self._at = (stamp, _segment_at(keys[self._start], keys[self._start + 1], self._t))
        return self._at[1]

    @staticmethod
    def _by_differences(
        t: FloatArray,
        k0: FloatArray,
        k1: FloatArray,
        on0: NDArray[np.bool_],
        col: NDArray[np.intp],
        h: FloatArray,
        jerk: bool,
    ) -> list[FloatArray]:
        """Central differences of re-evaluated segments (the jerk's derivative needs them)."""
        out: list[FloatArray] = []
        idx = np.arange(len(t))
        for sign in (1.0, -1.0):
            a, b = k0.copy(), k1.copy()
            a[idx[on0], col[on0]] += sign * h[on0]
            b[idx[~on0], col[~on0]] += sign * h[~on0]
            v, d1, d2 = sample_rows(a, b, t)
            out += [v, d1, d2]
            if jerk:
                out.append(sample_jerk_rows(a, b, t))
        width = 4 if jerk else 3
        plus, minus = out[:width], out[width:]
        return [(p - m) / (2.0 * h) for p, m in zip(plus, minus, strict=True)]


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

    @staticmethod
    def joined(parts: list[Sensitivity]) -> Sensitivity:
        """The pieces of :meth:`CurveBatch.sensitivity_chunks` as the one :meth:`CurveBatch.sensitivity`
        gives (each pair's numbers are its own)."""
        if len(parts) == 1:
            return parts[0]
        jerks = [p.jerk for p in parts if p.jerk is not None]
        return Sensitivity(
            np.concatenate([p.param for p in parts]),
            np.concatenate([p.channel for p in parts]),
            np.concatenate([p.sample for p in parts]),
            np.concatenate([p.value for p in parts]),
            np.concatenate([p.d1 for p in parts]),
            np.concatenate([p.d2 for p in parts]),
            np.concatenate(jerks) if len(jerks) == len(parts) else None,
        )


# -- where the cost integral is evaluated -------------------------------------------------------------

# 6 nodes on pieces of at most 2 frames: within 3e-4 of a 16-node, 1/8-frame reference on every
# scene's original and on motions inside the bounds, handles at their shortest included
# (benchmarks/quadrature.py; 4 nodes per frame were off by up to 7e-3)
GAUSS_ORDER = 6  # Gauss-Legendre nodes per piece
PIECE_FRAMES = 2.0  # longest piece between break points, frames
SHORTEST_HANDLE_FRACTION = 1.0 / 6.0  # of its gap: the shortest handle the optimizer may set
GRADING_FLOOR = 2.0**-60  # of PIECE_FRAMES: the narrowest graded piece (scenes keep handles >= 1e-6 frames)


@dataclass(frozen=True)
class Quadrature:
    """Nodes and weights of the cost integral over [min_frame, max_frame], and the display bins.

    Every key time of every channel that drives the motion is a break point: between two consecutive
    break points each curve is one smooth Bezier piece, so Gauss-Legendre converges there; no node
    sits on a key, so both one-sided limits at a key are approached and neither is read for the other.
    Each interval is split into pieces graded towards its ends (:func:`piece_edges`), at most
    ``PIECE_FRAMES`` long, with ``GAUSS_ORDER`` nodes each; ``refine`` cuts every piece in as many.

    ``display_times`` are the uniform samples the heat band and the torque display read (the scene's
    ``samples_per_frame``); :meth:`display` turns node values into each display sample's mean over
    its cell (half-way to its neighbours): the cell's integral divided by its width, so a spike
    between two display samples still shows where it happens.
    """

    times: FloatArray  # (N,) frames, increasing
    weights: FloatArray  # (N,) frames: sum(weights * f(times)) ~ the integral of f over the range
    breaks: FloatArray  # (B,) the interval ends, min_frame and max_frame included
    display_times: FloatArray  # (D,) frames

    def display(self, values: FloatArray) -> FloatArray:
        """Cell means at the display samples of per-node ``values`` (N, ...): (D, ...)."""
        flat = values.reshape(len(self.times), -1)
        d = len(self.display_times)
        edges = np.concatenate(
            [[-np.inf], 0.5 * (self.display_times[1:] + self.display_times[:-1]), [np.inf]]
        )
        bounds = np.searchsorted(self.times, edges)  # nodes of cell k: bounds[k] .. bounds[k+1]
        total = np.concatenate([[0.0], np.cumsum(self.weights)])
        sums = np.concatenate([np.zeros((1, flat.shape[1])), np.cumsum(flat * self.weights[:, None], axis=0)])
        width = total[bounds[1:]] - total[bounds[:-1]]
        out = (sums[bounds[1:]] - sums[bounds[:-1]]) / np.where(width > 0, width, 1.0)[:, None]
        empty = np.nonzero(width <= 0.0)[0]  # a cell without a node reads its nearest node
        if len(empty):
            nearest = np.clip(np.searchsorted(self.times, self.display_times[empty]), 0, len(self.times) - 1)
            out[empty] = flat[nearest]
        return np.asarray(out.reshape((d, *values.shape[1:])))


def piece_edges(
    breaks: FloatArray, start_scale: FloatArray, end_scale: FloatArray, piece_frames: float
) -> FloatArray:
    """Edges of the pieces: every interval between break points, graded towards its ends.

    ``start_scale[i]`` / ``end_scale[i]``: the width (frames) of the sharpest feature a curve can have
    just after / before break i (see :func:`feature_scale`). Next to a break the pieces start at half
    that width and double until they reach ``piece_frames``; the rest of the interval is cut evenly.
    """
    edges: list[float] = [float(breaks[0])]
    for i in range(len(breaks) - 1):
        a, b = float(breaks[i]), float(breaks[i + 1])
        length = b - a
        left = _graded(0.5 * float(start_scale[i]), piece_frames, 0.5 * length)
        right = _graded(0.5 * float(end_scale[i + 1]), piece_frames, 0.5 * length)
        lo, hi = a + (left[-1] if left else 0.0), b - (right[-1] if right else 0.0)
        middle = max(int(np.ceil((hi - lo) / piece_frames - 1e-9)), 1) if hi - lo > 1e-12 else 0
        edges += [a + d for d in left]
        edges += list(np.linspace(lo, hi, middle + 1)[1:]) if middle else []
        edges += [b - d for d in reversed(right[:-1])] + ([b] if right else [])
    return np.asarray(edges)


def _graded(first: float, longest: float, reach: float) -> list[float]:
    """Distances from a break of the graded pieces' edges: first, 2 first, 4 first ... while the
    pieces are shorter than ``longest`` and inside ``reach``."""
    out: list[float] = []
    d, width = 0.0, max(first, longest * GRADING_FLOOR)  # at most 60 pieces, whatever the handle
    while width < longest and d + width < reach:
        d += width
        out.append(d)
        width *= 2.0
    return out


def gauss_legendre_nodes(edges: FloatArray, refine: int, order: int) -> tuple[FloatArray, FloatArray]:
    """Nodes and weights of ``order``-point Gauss-Legendre on every piece between ``edges``, each piece
    cut into ``refine`` equal parts."""
    x, w = np.polynomial.legendre.leggauss(order)
    widths = np.repeat(np.diff(edges) / refine, refine)
    starts = np.repeat(edges[:-1], refine) + np.tile(np.arange(refine), len(edges) - 1) * widths
    times = (starts[:, None] + 0.5 * widths[:, None] * (x[None, :] + 1.0)).reshape(-1)
    weights = (0.5 * widths[:, None] * w[None, :]).reshape(-1)
    return times, weights


def break_points(key_times: FloatArray, lo: float, hi: float) -> FloatArray:
    """The range's ends and every key time strictly inside it, sorted, without repeats."""
    inner = key_times[(key_times > lo) & (key_times < hi)]
    return np.unique(np.concatenate([[lo, hi], inner]))


def feature_scale(handle: FloatArray, gap: FloatArray, shortest_fraction: float) -> FloatArray:
    """Width (frames) of the sharpest feature next to a key whose handle into a segment of width
    ``gap`` may shrink to ``min(handle, shortest_fraction * gap)``.

    Near the key x(s) ~ 3 h s + 3 gap s^2, so the time curve bends over t ~ 6 h^2 / gap: there the
    acceleration changes by its order of magnitude.
    """
    h = np.minimum(np.abs(handle), shortest_fraction * gap)
    return np.asarray(6.0 * h * h / gap)


def scene_quadrature(
    scene: Scene,
    refine: int = 1,
    order: int = GAUSS_ORDER,
    piece_frames: float = PIECE_FRAMES,
    shortest_fraction: float = SHORTEST_HANDLE_FRACTION,
) -> Quadrature:
    """The cost integral's quadrature for ``scene``: break points at the keys of every channel (joint
    rotations and translations, IK handles' own joint channels and targets alike) and, with a free root,
    at the contact schedule's edges, pieces graded to
    the sharpest feature the handles allow (``shortest_fraction`` of their gap, or the original's, if
    shorter); display samples per the scene's ``samples_per_frame``. ``refine`` multiplies the nodes."""
    lo, hi = scene.min_frame, scene.max_frame
    channels = [c for j in scene.rig.joints for c in j.channels]
    channels += [c for h in scene.rig.ik_handles for c in h.channels]
    channels += [c for j in scene.rig.joints for c in j.translation or ()]  # they move the physics too
    keyed = [c.keys for c in channels if len(c.keys) >= 2]
    key_times = np.concatenate([k[:, T] for k in keyed]) if keyed else np.zeros(0)
    if scene.settings.root == "free":  # a contact begins or ends: the forces jump there
        key_times = np.concatenate([key_times, scene.settings.contacts.break_frames()])
    breaks = break_points(key_times, lo, hi)
    start_scale = np.full(len(breaks), np.inf)
    end_scale = np.full(len(breaks), np.inf)
    for keys in keyed:
        gap = np.diff(keys[:, T])
        for times, handle, scale in (
            (keys[:-1, T], keys[:-1, T_F], start_scale),
            (keys[1:, T], keys[1:, T_B], end_scale),
        ):
            at = np.searchsorted(breaks, times)
            on = (at < len(breaks)) & (breaks[np.minimum(at, len(breaks) - 1)] == times)
            np.minimum.at(scale, at[on], feature_scale(handle[on], gap[on], shortest_fraction))
    edges = piece_edges(breaks, start_scale, end_scale, piece_frames)
    times, weights = gauss_legendre_nodes(edges, refine, order)
    return Quadrature(times, weights, breaks, np.asarray(scene.sample_times(), dtype=np.float64))
