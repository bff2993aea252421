"""The optimization problem: x <-> the free tangent parameters of the selected keys, bounds, scales.

x holds ``(theta, t_b, t_f)`` for every key of every animated channel whose joint (or IK handle) is
selected, channel by channel, key by key. Keys ``(t, v)`` are never part of x, so they never move.

Only parameters that shape the motion inside [min_frame, max_frame] are in x, and the tangent angle
of a first or last key strictly inside the range is held (see :func:`free_columns`). A key with broken
tangents (an imported linear segment, or the animator's "break tangents") is held whole, bit for bit:
its angles and its handle lengths are never in x (on a linear segment the lengths would change
nothing; elsewhere the broken key's shape is the animator's). A segment between an aligned and a broken
key is shaped by the aligned key's parameters only.

Box bounds keep every segment a function of time that the cost's quadrature resolves: handle lengths
between 1/6 and 2/3 of their gap (``gap/6 <= t_f(i), -t_b(i+1) <= 2 gap/3``), which keeps the time
curve's slope dx/ds at least gap/2 everywhere on the segment (so accelerations stay within 8x of a
uniform segment's), and ``|theta| <= 0.4 pi`` as in OptiMo. An original handle already outside
those bounds widens its own bound to include it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.curves import BROKEN, KEY_WIDTH, T_B, T_F, THETA, FloatArray, T, V, in_angle
from optimo_rt.model.joint_limits import ResolvedLimits, resolve_limits
from optimo_rt.model.sampling import SHORTEST_HANDLE_FRACTION
from optimo_rt.model.scene import ChannelRef, Scene, translating_joints

HANDLE_MIN_FRACTION = SHORTEST_HANDLE_FRACTION  # 1/6 of the gap: dx/ds >= gap/2 at the ends ...
HANDLE_MAX_FRACTION = 2.0 / 3.0  # ... and in its middle, for every pair of handles in these bounds
THETA_LIMIT = 0.4 * np.pi  # radians, as OptiMo
IMPULSE_THETA = 1e-9  # radians: an outer tangent steeper than this makes a velocity jump
THETA_SCALE_MAX = 0.5
ROTATION_VALUE_FLOOR = 0.1  # radians: the least value range a rotation channel is measured by
POSITION_VALUE_FLOOR = 0.02  # of the rig's size


@dataclass(frozen=True)
class Problem:
    """Immutable description of x for one scene and selection; safe to share between threads."""

    scene: Scene
    refs: tuple[ChannelRef, ...]  # parametrized channels, in x order
    key_offset: NDArray[np.intp]  # (C+1,): first key row of each channel in the concatenated key table
    keys: FloatArray  # (Ktot, 7) concatenated keys of the parametrized channels (original values)
    x0: FloatArray
    lower: FloatArray
    upper: FloatArray
    scale: FloatArray  # natural scale of each parameter (radians for theta, frames for t_b/t_f)
    owner: tuple[str, ...]  # joint or IK handle name of each parameter
    rows: NDArray[np.intp]  # key row of each parameter in ``keys``
    cols: NDArray[np.intp]  # key column (THETA, T_B or T_F) of each parameter
    warnings: tuple[str, ...] = ()  # about the original motion (see :func:`impulse_warnings`)
    limits: ResolvedLimits | None = None  # the joint limits the cost keeps to (None: switched off)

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
            out = out.with_channel(ref, out.channel(ref).with_tangents(table[lo:hi, THETA : T_F + 1]))
        return out

    def to_unit(self, x: FloatArray) -> FloatArray:
        """Scaled coordinates the solver works in: (x - x0) / scale."""
        return (x - self.x0) / self.scale

    def from_unit(self, u: FloatArray) -> FloatArray:
        return self.x0 + u * self.scale


def selected_refs(scene: Scene) -> list[ChannelRef]:
    """The animated channels of the selected joints and handles; with a free root also the translation
    channels that move its physics (:func:`optimo_rt.model.scene.translating_joints`): their tangents
    shape the centre of mass's path as the rotations' shape the pose."""
    chosen = set(scene.settings.selected)
    refs = list(scene.channel_refs())
    if scene.settings.root == "free":
        moving = translating_joints(scene)
        refs += [r for r in scene.translation_refs() if r.owner in moving]
    return [
        r for r in refs if scene.channel(r).animated and (not chosen or r.owner_name(scene.rig) in chosen)
    ]


def _live_segments(t: FloatArray, lo: float, hi: float) -> NDArray[np.bool_]:
    """(K-1,): which segments overlap the range (only those reach the cost)."""
    return np.asarray((t[:-1] < hi) & (t[1:] > lo))


def free_columns(keys: FloatArray, lo: float, hi: float) -> list[tuple[int, int]]:
    """The (key, column) pairs the optimizer may change.

    Only parameters of segments inside the range count (the first key's backward handle and the
    last key's forward handle shape nothing). The tangent angle of a first or last key strictly inside
    the range stays as it is: the curve holds its value beyond that key, so any other angle is a
    velocity jump there, an impulse (see :func:`impulse_warnings` for originals that have one).
    A key with broken tangents is held whole (none of its columns).
    """
    k = len(keys)
    if k < 2:
        return []
    t = keys[:, T]
    broken = keys[:, BROKEN] != 0.0 if keys.shape[1] > BROKEN else np.zeros(k, dtype=bool)
    live = _live_segments(t, lo, hi)
    out: list[tuple[int, int]] = []
    for i in range(k):
        if broken[i]:
            continue
        before = i > 0 and bool(live[i - 1])
        after = i < k - 1 and bool(live[i])
        held = (i == 0 and t[0] > lo) or (i == k - 1 and t[-1] < hi)
        if (before or after) and not held:
            out.append((i, THETA))
        if before:
            out.append((i, T_B))
        if after:
            out.append((i, T_F))
    return out


def impulse_warnings(scene: Scene) -> list[str]:
    """One line per first or last key strictly inside the range whose tangent is not flat: the curve
    holds its value beyond that key, so its velocity jumps there (an impulse the torque integral does
    not count)."""
    out: list[str] = []
    for ref in scene.channel_refs():
        keys = scene.channel(ref).keys
        if len(keys) < 2:
            continue
        for index, inside, theta in (
            (0, keys[0, T] > scene.min_frame, float(keys[0, THETA])),
            (len(keys) - 1, keys[-1, T] < scene.max_frame, float(in_angle(keys[-1]))),
        ):
            if inside and abs(theta) > IMPULSE_THETA:
                side = "first" if index == 0 else "last"
                out.append(
                    f"{ref.label(scene.rig)}: the {side} key (key {index}, frame {keys[index, T]:g}) has a "
                    f"non-flat tangent ({theta:.3g} rad) while the curve holds its value beyond it: the "
                    "velocity jumps there (an impulse the torque cost cannot count); the optimizer keeps it"
                )
    return out


def held_keys(scene: Scene) -> int:
    """How many keys of the selected channels have broken tangents (held by the optimizer)."""
    return sum(int(scene.channel(r).broken.sum()) for r in selected_refs(scene))


def nothing_free(problem: Problem) -> str | None:
    """Why x is empty, in the animator's words; None when it is not."""
    if problem.n:
        return None
    held = held_keys(problem.scene)
    if held:
        return (
            f"nothing to optimize: the selected keys' tangents are held ({held} keys have broken tangents, "
            "as imported linear keys do): unify tangents on the keys to optimize, or reduce the keys"
        )
    return "nothing to optimize: no selected channel has keys"


def build_problem(scene: Scene) -> Problem:
    refs = selected_refs(scene)
    size = scene.rig.size()
    tables, x0, lo, hi, scale, owner, rows, cols = [], [], [], [], [], [], [], []
    used: list[ChannelRef] = []
    offset = [0]
    for ref in refs:
        keys = scene.channel(ref).keys
        free = free_columns(keys, scene.min_frame, scene.max_frame)
        if not free:
            continue
        used.append(ref)
        base = offset[-1]
        tables.append(keys)
        offset.append(base + len(keys))
        t = keys[:, T]
        gaps = np.diff(t)
        gap_prev = np.concatenate([[gaps[0]], gaps])
        gap_next = np.concatenate([gaps, [gaps[-1]]])
        floor = ROTATION_VALUE_FLOOR if ref.kind == "joint" else POSITION_VALUE_FLOOR * size
        value_range = max(float(np.ptp(keys[:, V])), floor)
        theta_scale = min(float(np.arctan(value_range / float(np.mean(gaps)))), THETA_SCALE_MAX)
        name = ref.owner_name(scene.rig)
        for k, col in free:
            bounds = {
                THETA: (-THETA_LIMIT, THETA_LIMIT, theta_scale),
                T_B: (-HANDLE_MAX_FRACTION * gap_prev[k], -HANDLE_MIN_FRACTION * gap_prev[k], gap_prev[k]),
                T_F: (HANDLE_MIN_FRACTION * gap_next[k], HANDLE_MAX_FRACTION * gap_next[k], gap_next[k]),
            }
            a, b, s = bounds[col]
            v = float(keys[k, col])
            x0.append(v)
            lo.append(min(a, v))
            hi.append(max(b, v))
            scale.append(s)
            owner.append(name)
            rows.append(base + k)
            cols.append(col)
    table = np.concatenate(tables) if tables else np.zeros((0, KEY_WIDTH))
    on = scene.settings.joint_limits or scene.settings.keep_keyed_extent
    limits = scene_limits(scene) if on else None
    warnings = impulse_warnings(scene) + (list(limits.warnings) if limits is not None else [])
    return Problem(
        scene=scene,
        refs=tuple(used),
        key_offset=np.array(offset, dtype=np.intp),
        keys=table,
        x0=np.array(x0, dtype=np.float64),
        lower=np.array(lo, dtype=np.float64),
        upper=np.array(hi, dtype=np.float64),
        scale=np.array(scale, dtype=np.float64),
        owner=tuple(owner),
        rows=np.array(rows, dtype=np.intp),
        cols=np.array(cols, dtype=np.intp),
        warnings=tuple(warnings),
        limits=limits,
    )


def scene_limits(scene: Scene) -> ResolvedLimits:
    """The joint limits and keyed extents of ``scene``'s motion as it is, enforced as its settings say."""
    s = scene.settings
    return resolve_limits(scene.rig, scene.min_frame, scene.max_frame, s.joint_limits, s.keep_keyed_extent)
