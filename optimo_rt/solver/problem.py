"""The optimization problem: x <-> the free tangent parameters of the selected keys, bounds, scales.

x holds ``(theta, t_b, t_f)`` for every key of every animated channel whose joint (or IK handle) is
selected, channel by channel, key by key. Keys ``(t, v)`` are never part of x, so they never move.

Box bounds keep every segment a function of time: each inner control point stays inside its segment
(``0 < t_f(i) <= gap``, ``0 < -t_b(i+1) <= gap``) with margins, and ``|theta| < pi/2`` with a margin.
An original handle already outside those margins widens its own bound to include it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.curves import T_B, T_F, THETA, FloatArray
from optimo_rt.model.scene import ChannelRef, Scene

HANDLE_MIN_FRACTION = 0.02  # of the gap: a handle never collapses to a point
HANDLE_MAX_FRACTION = 0.9  # of the gap: x'(s) stays well away from 0 mid-segment
THETA_MARGIN = 0.02  # radians short of vertical
THETA_SCALE_MAX = 0.5
ROTATION_VALUE_FLOOR = 0.1  # radians: the least value range a rotation channel is measured by
POSITION_VALUE_FLOOR = 0.02  # of the rig's size


@dataclass(frozen=True)
class Problem:
    """Immutable description of x for one scene and selection; safe to share between threads."""

    scene: Scene
    refs: tuple[ChannelRef, ...]  # parametrized channels, in x order
    key_offset: NDArray[np.intp]  # (C+1,): first key row of each channel in the concatenated key table
    keys: FloatArray  # (Ktot, 5) concatenated keys of the parametrized channels (original values)
    x0: FloatArray
    lower: FloatArray
    upper: FloatArray
    scale: FloatArray  # natural scale of each parameter (radians for theta, frames for t_b/t_f)
    owner: tuple[str, ...]  # joint or IK handle name of each parameter
    rows: NDArray[np.intp]  # key row of each parameter in ``keys``
    cols: NDArray[np.intp]  # key column (THETA, T_B or T_F) of each parameter

    @property
    def n(self) -> int:
        return len(self.x0)

    def tangent_table(self, x: FloatArray) -> FloatArray:
        """The key table with x written into its tangent columns."""
        table = self.keys.copy()
        table[self.rows, self.cols] = x
        return table

    def apply(self, x: FloatArray, scene: Scene | None = None) -> Scene:
        """``scene`` (default: the problem's) with the tangents of x; key times and values bit-identical."""
        out = self.scene if scene is None else scene
        table = self.tangent_table(np.asarray(x, dtype=np.float64))
        for c, ref in enumerate(self.refs):
            lo, hi = self.key_offset[c], self.key_offset[c + 1]
            out = out.with_channel(ref, out.channel(ref).with_tangents(table[lo:hi, THETA:]))
        return out

    def to_unit(self, x: FloatArray) -> FloatArray:
        """Scaled coordinates the solver works in: (x - x0) / scale."""
        return (x - self.x0) / self.scale

    def from_unit(self, u: FloatArray) -> FloatArray:
        return self.x0 + u * self.scale


def selected_refs(scene: Scene) -> list[ChannelRef]:
    chosen = set(scene.settings.selected)
    return [
        r
        for r in scene.channel_refs()
        if scene.channel(r).animated and (not chosen or r.owner_name(scene.rig) in chosen)
    ]


def build_problem(scene: Scene) -> Problem:
    refs = selected_refs(scene)
    size = scene.rig.size()
    tables, x0, lo, hi, scale, owner, rows, cols = [], [], [], [], [], [], [], []
    offset = [0]
    for ref in refs:
        keys = scene.channel(ref).keys
        base = offset[-1]
        tables.append(keys)
        offset.append(base + len(keys))
        t = keys[:, 0]
        gaps = np.diff(t) if len(t) > 1 else np.array([1.0])
        gap_prev = np.concatenate([[gaps[0]], gaps])
        gap_next = np.concatenate([gaps, [gaps[-1]]])
        floor = ROTATION_VALUE_FLOOR if ref.kind == "joint" else POSITION_VALUE_FLOOR * size
        value_range = max(float(np.ptp(keys[:, 1])), floor)
        theta_scale = min(float(np.arctan(value_range / float(np.mean(gaps)))), THETA_SCALE_MAX)
        name = ref.owner_name(scene.rig)
        for k in range(len(keys)):
            theta_lim = np.pi / 2 - THETA_MARGIN
            bounds = {
                THETA: (-theta_lim, theta_lim, theta_scale),
                T_B: (-HANDLE_MAX_FRACTION * gap_prev[k], -HANDLE_MIN_FRACTION * gap_prev[k], gap_prev[k]),
                T_F: (HANDLE_MIN_FRACTION * gap_next[k], HANDLE_MAX_FRACTION * gap_next[k], gap_next[k]),
            }
            for col in (THETA, T_B, T_F):
                a, b, s = bounds[col]
                v = float(keys[k, col])
                x0.append(v)
                lo.append(min(a, v))
                hi.append(max(b, v))
                scale.append(s)
                owner.append(name)
                rows.append(base + k)
                cols.append(col)
    table = np.concatenate(tables) if tables else np.zeros((0, 5))
    return Problem(
        scene=scene,
        refs=tuple(refs),
        key_offset=np.array(offset, dtype=np.intp),
        keys=table,
        x0=np.array(x0, dtype=np.float64),
        lower=np.array(lo, dtype=np.float64),
        upper=np.array(hi, dtype=np.float64),
        scale=np.array(scale, dtype=np.float64),
        owner=tuple(owner),
        rows=np.array(rows, dtype=np.intp),
        cols=np.array(cols, dtype=np.intp),
    )
