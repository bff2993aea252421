"""The Gauss-Newton model's normal equations, assembled group of residual rows by group.

The torque and trajectory terms are weighted sums of squares of residuals r_s at the quadrature's nodes
(a node's torques and joint positions), so their Gauss-Newton matrix is H = 2 sum_s J_s^T J_s with
J_s = A_s S_s: A_s the residuals' derivatives by the moved hinges' angle, velocity and acceleration
(from inverse dynamics, (R, 3 channels)), S_s the curves' sensitivities, which are block-diagonal by
channel: a node sees only the (at most ``width``) parameters of the keys on each side of it on each
channel, so J_s is formed channel by channel with 3 products an entry.

The residuals' rows see few channels each (a hand's torque moves with the arm's and the spine's
hinges, not the legs'; a joint's position with its ancestors' alone: :class:`ResidualRows`), so
J_s^T J_s is summed group of rows by group, each on its own columns (BLAS syrk): on a human skeleton
a seventh of the products of the full J_s^T J_s.

A node's parameters change only at a key, so H is banded in time: the nodes between two break points
(a "run") share their parameters, their blocks are summed first, and the runs' blocks are added to a
dense n x n matrix (small problems) or to a sparse one (:class:`NormalEquations`), whose size grows with
the clip's length alone.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.linalg.blas import dsyrk as syrk

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.sampling import Sensitivity

Hessian = Any  # FloatArray (n, n) or scipy.sparse.csc_matrix: scipy has no type information here
WINDOW_GROWTH = 3.0  # a sparse window gathers runs until it holds this many times a run's parameters


@dataclass(frozen=True)
class NodeParameters:
    """Which parameters each quadrature node depends on, channel by channel: ``columns[s, c]`` holds
    the parameters of channel c that node s sees (``n`` pads), ``slot`` places each sensitivity entry
    among them, ``runs`` starts each run of nodes with the same parameters. Fixed for a problem: keys do
    not move, so the segment a node lies on does not change."""

    sample: NDArray[np.intp]
    param: NDArray[np.intp]
    order: NDArray[np.intp]  # the sensitivity entries sorted by node
    sorted_sample: NDArray[np.intp]  # their nodes in that order
    slot: NDArray[np.intp]  # (E,) each entry's place among its node's and channel's parameters
    width: int  # the most parameters of one channel at one node
    columns: NDArray[np.intp]  # (N, C, width)
    runs: NDArray[np.intp]  # (R + 1,) first node of each run, then N

    @staticmethod
    def of(sens: Sensitivity, nodes: int, channels: int, n: int) -> NodeParameters:
        cell = sens.sample * channels + sens.channel
        pairs = cell * n + sens.param
        unique, inverse = np.unique(pairs, return_inverse=True)
        inverse = inverse.reshape(-1)
        cells = unique // n
        rank = np.arange(len(unique)) - np.searchsorted(cells, cells)
        width = int(rank.max()) + 1 if len(unique) else 1
        flat = np.full((nodes * channels, width), n, dtype=np.intp)
        flat[cells, rank] = unique % n
        columns = flat.reshape(nodes, channels, width)
        flat = flat.reshape(nodes, -1)
        change = np.nonzero(np.any(flat[1:] != flat[:-1], axis=1))[0] + 1
        runs = np.concatenate([[0], change, [nodes]]).astype(np.intp) if nodes else np.zeros(1, dtype=np.intp)
        order = np.argsort(sens.sample, kind="stable")
        slot = rank[inverse]
        return NodeParameters(
            sens.sample.copy(), sens.param.copy(), order, sens.sample[order], slot, width, columns, runs
        )

    def fits(self, sens: Sensitivity) -> bool:
        return np.array_equal(sens.sample, self.sample) and np.array_equal(sens.param, self.param)

    def runs_in(self, start: int, stop: int) -> list[tuple[int, int]]:
        """The runs' node ranges within [start, stop)."""
        lo = int(np.searchsorted(self.runs, start, side="right")) - 1
        hi = int(np.searchsorted(self.runs, stop, side="left"))
        edges = np.clip(self.runs[lo : hi + 1], start, stop)
        return [(int(a), int(b)) for a, b in itertools.pairwise(edges) if b > a]

    def curves(self, sens: Sensitivity, start: int, stop: int, spf: float, jerk: bool = False) -> FloatArray:
        """The curves' sensitivities of nodes [start, stop) as (B, C, 3, width): value, d/dt and d2/dt2
        (per second) of each channel by each of its parameters there; (B, C, 1, width) jerks (per
        second cubed) with ``jerk``."""
        lo, hi = np.searchsorted(self.sorted_sample, [start, stop])  # once a block: not the whole sort
        e = self.order[lo:hi]
        channels = self.columns.shape[1]
        s, c, k = sens.sample[e] - start, sens.channel[e], self.slot[e]
        if jerk:
            out = np.zeros((stop - start, channels, 1, self.width))
            if sens.jerk is not None:
                out[s, c, 0, k] = sens.jerk[e] / spf**3
            return out
        out = np.zeros((stop - start, channels, 3, self.width))
        out[s, c, 0, k] = sens.value[e]
        out[s, c, 1, k] = sens.d1[e] / spf
        out[s, c, 2, k] = sens.d2[e] / (spf * spf)
        return out


class NormalEquations:
    """grad and H of 2 J^T r and 2 J^T J, summed block by block: dense (n, n), or sparse (CSC) once
    ``sparse``; a block of parameters ``cols`` (``n`` pads) adds ``h`` (len(cols) square) and ``g``."""

    def __init__(self, n: int, sparse: bool) -> None:
        self.n = n
        self.sparse = sparse
        self.grad = np.zeros(n + 1)
        self._dense = None if sparse else np.zeros((n + 1, n + 1))
        self._window: list[tuple[NDArray[np.intp], FloatArray]] = []
        self._window_cols: NDArray[np.intp] = np.zeros(0, dtype=np.intp)
        self._parts: list[tuple[NDArray[np.intp], NDArray[np.intp], FloatArray]] = []

    def add(self, cols: NDArray[np.intp], h: FloatArray, g: FloatArray) -> None:
        np.add.at(self.grad, cols, g)
        if self._dense is not None:
            _scatter_add(self._dense, cols, h)
            return
        union = np.union1d(self._window_cols, cols[cols < self.n])
        if self._window and len(union) > WINDOW_GROWTH * max(len(self._window[0][0]), 1):
            self._flush()
            union = np.unique(cols[cols < self.n])
        self._window.append((cols, h))
        self._window_cols = union

    def _flush(self) -> None:
        """The window's blocks summed in one dense square on the union of their parameters, its
        non-zero entries kept."""
        if not self._window:
            return
        union = self._window_cols
        size = len(union)
        square = np.zeros((size + 1, size + 1))
        for cols, h in self._window:
            at = np.where(cols < self.n, np.searchsorted(union, np.minimum(cols, self.n - 1)), size)
            _scatter_add(square, at, h)
        rows, columns = np.nonzero(square[:size, :size])
        self._parts.append((union[rows], union[columns], square[rows, columns]))
        self._window = []
        self._window_cols = np.zeros(0, dtype=np.intp)

    def add_diagonal(self, values: FloatArray) -> None:
        """H's diagonal += values (the regularization's exact curvature)."""
        if self._dense is not None:
            self._dense[np.arange(self.n), np.arange(self.n)] += values
        else:
            idx = np.arange(self.n, dtype=np.intp)
            self._parts.append((idx, idx, np.asarray(values, dtype=np.float64)))

    def result(self) -> tuple[FloatArray, Hessian]:
        grad = self.grad[: self.n].copy()
        if self._dense is not None:
            return grad, self._dense[: self.n, : self.n].copy()
        self._flush()
        if self._parts:
            rows = np.concatenate([p[0] for p in self._parts])
            cols = np.concatenate([p[1] for p in self._parts])
            data = np.concatenate([p[2] for p in self._parts])
        else:
            rows = cols = np.zeros(0, dtype=np.intp)
            data = np.zeros(0)
        return grad, sp.csc_matrix((data, (rows, cols)), shape=(self.n, self.n))


def _scatter_add(total: FloatArray, at: NDArray[np.intp], h: FloatArray) -> None:
    """total[at][:, at] += h, repeated places summed (numpy's ufunc.at: 8x a fancy-index +=)."""
    size = total.shape[1]
    np.add.at(total.reshape(-1), (at[:, None] * size + at[None, :]).reshape(-1), h.reshape(-1))


def scaled(h: Hessian, scale: FloatArray) -> Hessian:
    """diag(scale) H diag(scale): the matrix in the solver's unit coordinates."""
    if sp.issparse(h):
        d = sp.diags(scale, format="csc")
        return sp.csc_matrix(d @ h @ d)
    return np.asarray(h * scale[:, None] * scale[None, :])


# A group's fixed cost (Python and numpy calls a run) in units of its product's rows x channels^2: two
# groups merge where the merged product costs less than theirs and this (a run's typical nodes, keys'
# parameters a channel and the machine's syrk rate make it about 20,000: benchmarks/sparse_lm.py).
GROUP_COST = 20_000


@dataclass(frozen=True)
class ResidualRows:
    """The residual rows (torques, then joint positions) grouped by the channels they see: ``rows[i]``
    depend only on the channels ``channels[i]``, whose hinges among the moved ones are ``hinges[i]``. A
    hinge's torque moves with the hinges on its own root-to-leaf paths alone (the rows of a hand see
    the arm and the spine, not the legs), a joint's position with its ancestors' hinges alone."""

    rows: tuple[NDArray[np.intp], ...]
    channels: tuple[NDArray[np.intp], ...]
    hinges: tuple[NDArray[np.intp], ...]

    @staticmethod
    def of(coupled: NDArray[np.bool_], hinge: NDArray[np.intp]) -> ResidualRows:
        """From ``coupled`` (R, D): whether row r moves with moved hinge d; and each channel's moved
        hinge ``hinge`` (C,) (-1: none, a channel no residual sees). Rows seeing the same channels
        share a group; then groups merge while that lowers their cost (:data:`GROUP_COST`)."""
        on = hinge >= 0
        sees = np.zeros((len(coupled), len(hinge)), dtype=bool)
        sees[:, on] = coupled[:, hinge[on]]
        unique, inverse = np.unique(sees, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        # (rows, channels as a bit set) per group; merge the pair that saves most until none saves
        groups = [
            (np.flatnonzero(inverse == i), sum(1 << int(c) for c in np.flatnonzero(unique[i])))
            for i in range(len(unique))
            if unique[i].any()
        ]

        def cost(rows: int, channels: int) -> int:
            return GROUP_COST + rows * channels.bit_count() ** 2

        while len(groups) > 1:
            best, pair = 0, (0, 0)
            for i, j in itertools.combinations(range(len(groups)), 2):
                (ri, ci), (rj, cj) = groups[i], groups[j]
                saving = cost(len(ri), ci) + cost(len(rj), cj) - cost(len(ri) + len(rj), ci | cj)
                if saving > best:
                    best, pair = saving, (i, j)
            if best <= 0:
                break
            i, j = pair
            merged = (np.sort(np.concatenate([groups[i][0], groups[j][0]])), groups[i][1] | groups[j][1])
            groups = [g for k, g in enumerate(groups) if k not in pair] + [merged]
        channels = tuple(
            np.array([c for c in range(len(hinge)) if bits >> c & 1], dtype=np.intp) for _, bits in groups
        )
        return ResidualRows(tuple(r for r, _ in groups), channels, tuple(hinge[c] for c in channels))


def group_jacobians(
    groups: ResidualRows, by_state: FloatArray, weights: FloatArray, curves: FloatArray
) -> list[FloatArray]:
    """Each group's rows of J for a block of B nodes, (B, R', C' x width): J_s = A_s S_s on the group's
    channels (3 products an entry: S_s is block-diagonal by channel), its residuals weighted.
    ``by_state`` (B, R, D, 3): the residuals' derivatives by each moved hinge's angle, velocity and
    acceleration; ``weights`` (B, R) the square roots of their weights; ``curves`` (B, C, 3, width)
    the curves' sensitivities. A channel's slots past its keys' parameters hold zeros."""
    out = []
    by_hinge = by_state.transpose(0, 2, 1, 3)  # (B, D, R, 3)
    for rows, channels, hinges in zip(groups.rows, groups.channels, groups.hinges, strict=True):
        a = by_hinge[:, hinges[:, None], rows[None, :]] * weights[:, None, rows, None]  # (B, C', R', 3)
        x = (a @ curves[:, channels]).transpose(0, 2, 1, 3)  # (B, R', C', width)
        out.append(np.ascontiguousarray(x).reshape(len(x), len(rows), -1))
    return out


def add_run(
    out: NormalEquations,
    cols: NDArray[np.intp],
    jacobians: list[FloatArray],
    residual: FloatArray,
    groups: ResidualRows,
) -> None:
    """The torques' and joint positions' share of one run of m nodes with the same parameters ``cols``
    (C x width, ``n`` pads): ``jacobians`` each group's rows of J at the run's nodes (m, R', C' x
    width: :func:`group_jacobians`), ``residual`` (m, R) the weighted residuals.

    Group of rows by group, on the group's own parameters (a channel's slots past its keys'
    parameters are padding, left out), the run's J^T J in one symmetric rank-k update (BLAS syrk)
    over its nodes' rows: a group that sees a fraction f of the columns costs f^2 of the full product
    (a seventh in all on a human skeleton)."""
    width = cols.shape[1]
    flat = cols.reshape(-1)
    own = np.flatnonzero(flat < out.n)
    if not len(own):
        return  # the run sees no parameter
    place = np.full(len(flat), -1, dtype=np.intp)
    place[own] = np.arange(len(own))
    upper = np.zeros((len(own), len(own)))
    g = np.zeros(len(own))
    for rows, channels, jac in zip(groups.rows, groups.channels, jacobians, strict=True):
        seen = (channels[:, None] * width + np.arange(width)[None, :]).reshape(-1)
        kept = place[seen] >= 0
        if not kept.any():
            continue
        part = jac.reshape(-1, len(seen))  # (m R', own columns): a view where no slot pads
        if not kept.all():
            part = part[:, kept]
        at = place[seen[kept]]
        # 2 J^T J, its upper triangle; J^T is J's memory in Fortran order, which BLAS takes without a copy
        _add_upper(upper, syrk(2.0, part.T, trans=0), at)
        g[at] += 2.0 * (residual[:, rows].reshape(-1) @ part)
    out.add(flat[own], upper + np.triu(upper, 1).T, g)


def _add_upper(total: FloatArray, square: FloatArray, at: NDArray[np.intp]) -> None:
    """total's upper triangle += square's at the ascending places ``at``: piece by contiguous piece of
    ``at`` (a subtree's channels are consecutive), slices instead of a scatter of every entry."""
    cut = np.flatnonzero(np.diff(at) != 1) + 1
    edges = np.concatenate([[0], cut, [len(at)]])
    for i, (a0, a1) in enumerate(itertools.pairwise(edges)):
        r0 = at[a0]
        total[r0 : r0 + a1 - a0, r0 : r0 + a1 - a0] += square[a0:a1, a0:a1]  # syrk leaves its lower part 0
        for b0, b1 in itertools.pairwise(edges[i + 1 :]):
            c0 = at[b0]
            total[r0 : r0 + a1 - a0, c0 : c0 + b1 - b0] += square[a0:a1, b0:b1]


def add_diagonal_run(
    out: NormalEquations, cols: NDArray[np.intp], rows: FloatArray, w: FloatArray, we: FloatArray
) -> None:
    """Terms sum_s sum_c w[s, c] e[s, c]^2 whose deviation e[s, c] moves with one row of channel c's
    curves alone (``rows`` (m, C, width)): grad += 2 rows^T (w e), H += 2 rows^T diag(w) rows."""
    _, c, width = rows.shape
    block = np.einsum("mcp,mc,mcq->cpq", rows, w, rows)
    h = np.zeros((c, width, c, width))
    h[np.arange(c), :, np.arange(c), :] = block
    g = np.einsum("mcp,mc->cp", rows, we).reshape(-1)
    out.add(cols.reshape(-1), 2.0 * h.reshape(c * width, c * width), 2.0 * g)
