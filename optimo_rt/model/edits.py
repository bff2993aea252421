"""Hand edits of curves, as the curve editor makes them: move a key, drag a tangent handle (both sides
of an aligned key turn, one side of a broken key); move, scale, give a tangent preset to (break and
unify tangents among them), insert and delete keys of a selection.

Each returns a new Scene. Keys stay strictly ordered and handles stay valid (inside their segment),
so an edited curve is always a function of time.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.curves import (
    BROKEN,
    T_B,
    T_F,
    THETA,
    THETA_IN,
    FloatArray,
    T,
    V,
    auto_tangents,
    full_keys,
    in_angle,
    solve_cubic_time,
)
from optimo_rt.model.scene import ChannelRef, Scene

KEY_SPACING = 0.05  # frames kept between a moved key and its neighbours
HANDLE_LIMIT = 0.999  # a handle reaches at most this fraction of its segment
THETA_LIMIT = np.pi / 2 - 1e-3


def _fit_handles(keys: np.ndarray) -> None:
    """Shorten handles that a key move left longer than their segment."""
    if len(keys) < 2:
        return
    gaps = np.diff(keys[:, T])
    keys[:-1, T_F] = np.minimum(keys[:-1, T_F], HANDLE_LIMIT * gaps)
    keys[1:, T_B] = np.maximum(keys[1:, T_B], -HANDLE_LIMIT * gaps)


def drag_handle(scene: Scene, ref: ChannelRef, k: int, side: str, x: float, y: float) -> Scene:
    """Drag key ``k``'s ``side`` ("in" or "out") handle to (x frames, y value).

    On an aligned key both handles turn with the dragged one (the other keeps its length); on a key
    with broken tangents only the dragged side moves.
    """
    keys = scene.channel(ref).keys.copy()
    broken = bool(keys[k, BROKEN])
    t, v = keys[k, T], keys[k, V]
    if side == "out":
        gap = keys[k + 1, T] - t if k + 1 < len(keys) else max(keys[k, T_F] * 4.0, 1.0)
        extent = float(np.clip(x - t, 1e-3 * gap, HANDLE_LIMIT * gap))
        keys[k, T_F] = extent
        keys[k, THETA] = float(np.clip(np.arctan2(y - v, extent), -THETA_LIMIT, THETA_LIMIT))
    elif side == "in":
        gap = t - keys[k - 1, T] if k > 0 else max(-keys[k, T_B] * 4.0, 1.0)
        extent = float(np.clip(t - x, 1e-3 * gap, HANDLE_LIMIT * gap))
        keys[k, T_B] = -extent
        angle = float(np.clip(np.arctan2(v - y, extent), -THETA_LIMIT, THETA_LIMIT))
        keys[k, THETA_IN if broken else THETA] = angle
    else:
        raise ValueError(f"side must be 'in' or 'out', got {side!r}")
    return scene.with_channel(ref, scene.channel(ref).with_keys(keys))


def handle_points(
    keys: FloatArray, k: NDArray[np.intp]
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The in and out handle points ``(t_in, v_in, t_out, v_out)`` of keys ``k`` (frames, values)."""
    rows = keys[k]
    t, v, tb, tf = rows[:, T], rows[:, V], rows[:, T_B], rows[:, T_F]
    return t + tb, v + tb * np.tan(in_angle(rows)), t + tf, v + tf * np.tan(rows[:, THETA])


# -- edits of a key selection (the curve editor's move, scale, presets, insert, delete) ----------------
KeyIndices = Mapping[ChannelRef, Sequence[int]]
TANGENT_PRESETS = ("flat", "auto", "linear", "optimizer", "break", "unify")


def _mask(n: int, indices: Sequence[int]) -> NDArray[np.bool_]:
    sel = np.zeros(n, dtype=bool)
    idx = [int(i) for i in indices if 0 <= int(i) < n]
    sel[idx] = True
    return sel


def _shift_bounds(times: FloatArray, sel: NDArray[np.bool_], min_gap: float) -> tuple[float, float]:
    """The range of time shifts of the selected keys that keeps them in order with the others
    (at least ``min_gap`` frames apart, or as close as they already are)."""
    lo, hi = -np.inf, np.inf
    n = len(times)
    for i in np.nonzero(sel)[0]:
        if i > 0 and not sel[i - 1]:
            gap = min(min_gap, times[i] - times[i - 1])
            lo = max(lo, times[i - 1] + gap - times[i])
        if i + 1 < n and not sel[i + 1]:
            gap = min(min_gap, times[i + 1] - times[i])
            hi = min(hi, times[i + 1] - gap - times[i])
    return min(lo, 0.0), max(hi, 0.0)


def move_keys(
    scene: Scene,
    selection: KeyIndices,
    dt: float,
    dv: Mapping[ChannelRef, float],
    min_gap: float = KEY_SPACING,
) -> tuple[Scene, bool]:
    """Shift the selected keys by ``dt`` frames and, per channel, ``dv`` (the channel's own unit).

    Keys keep their order: a channel's shift stops ``min_gap`` frames before an unselected neighbour.
    Returns the scene and whether any channel's shift was held back so.
    """
    held = False
    for ref, indices in selection.items():
        keys = scene.channel(ref).keys.copy()
        sel = _mask(len(keys), indices)
        if not sel.any():
            continue
        lo, hi = _shift_bounds(keys[:, T], sel, min_gap)
        shift = float(np.clip(dt, lo, hi))
        held = held or abs(shift - dt) > 1e-9
        keys[sel, T] += shift
        keys[sel, V] += dv.get(ref, 0.0)
        _fit_handles(keys)
        scene = scene.with_channel(ref, scene.channel(ref).with_keys(keys))
    return scene, held


def _scaled(
    keys: FloatArray, sel: NDArray[np.bool_], pivot_t: float, st: float, pivot_v: float, sv: float, snap: bool
) -> FloatArray:
    out = keys.copy()
    out[sel, T] = pivot_t + (keys[sel, T] - pivot_t) * st
    if snap:
        out[sel, T] = np.round(out[sel, T])
    out[sel, V] = pivot_v + (keys[sel, V] - pivot_v) * sv
    out[sel, T_B] = keys[sel, T_B] * st
    out[sel, T_F] = keys[sel, T_F] * st
    for col in (THETA, THETA_IN):
        out[sel, col] = np.clip(np.arctan(np.tan(keys[sel, col]) * sv / st), -THETA_LIMIT, THETA_LIMIT)
    return out


def _ordered(before: FloatArray, after: FloatArray, min_gap: float) -> bool:
    gaps = np.diff(after[:, T])
    return bool(np.all(gaps >= np.minimum(min_gap, np.diff(before[:, T])) - 1e-9) and np.all(gaps > 0))


def scale_keys(
    scene: Scene,
    selection: KeyIndices,
    pivot_t: float,
    factor_t: float,
    pivot_v: Mapping[ChannelRef, float],
    factor_v: float,
    min_gap: float = KEY_SPACING,
    snap: bool = False,
) -> tuple[Scene, bool]:
    """Scale the selected keys' times about ``pivot_t`` and values about ``pivot_v`` (per channel).

    Handle lengths scale with time and tangent slopes with value over time, so the selected stretch of
    curve keeps its shape. A time factor that would put keys out of order (or nearer than ``min_gap``)
    is brought back towards 1 until they fit; returns the scene and whether that happened.
    """
    factor_t = max(float(factor_t), 1e-3)
    held = False
    for ref, indices in selection.items():
        keys = scene.channel(ref).keys
        sel = _mask(len(keys), indices)
        if not sel.any():
            continue
        pv = pivot_v.get(ref, 0.0)
        out = _scaled(keys, sel, pivot_t, factor_t, pv, factor_v, snap)
        if not _ordered(keys, out, min_gap):
            held = True
            good, bad = 0.0, 1.0  # in log-factor space: 0 is the identity, 1 the asked-for factor
            for _ in range(30):
                mid = 0.5 * (good + bad)
                trial = _scaled(keys, sel, pivot_t, factor_t**mid, pv, factor_v, snap)
                good, bad = (mid, bad) if _ordered(keys, trial, min_gap) else (good, mid)
            out = _scaled(keys, sel, pivot_t, factor_t**good, pv, factor_v, snap)
            if not _ordered(keys, out, min_gap):
                out = _scaled(keys, sel, pivot_t, 1.0, pv, factor_v, False)
        _fit_handles(out)
        scene = scene.with_channel(ref, scene.channel(ref).with_keys(out))
    return scene, held


def set_key_values(scene: Scene, selection: KeyIndices, value: Mapping[ChannelRef, float]) -> Scene:
    """Give the selected keys of each channel the value ``value[ref]`` (numeric entry)."""
    for ref, indices in selection.items():
        keys = scene.channel(ref).keys.copy()
        sel = _mask(len(keys), indices)
        if sel.any() and ref in value:
            keys[sel, V] = float(value[ref])
            scene = scene.with_channel(ref, scene.channel(ref).with_keys(keys))
    return scene


_PRESET_MODES = {"flat": "flat", "auto": "spline", "linear": "polyline"}  # presets -> auto_tangents modes


def _preset_tangents(keys: FloatArray, preset: str) -> FloatArray:
    """(theta, t_b, t_f) of every key under a preset; "auto" flattens peaks and dips (no overshoot)."""
    out = full_keys(auto_tangents(keys[:, T], keys[:, V], _PRESET_MODES[preset]))
    if preset == "auto" and len(keys) > 2:
        rise = np.diff(keys[:, V])
        extreme = np.concatenate([[False], rise[:-1] * rise[1:] <= 0.0, [False]])
        out[extreme, THETA] = out[extreme, THETA_IN] = 0.0
    return out[:, THETA:]


def tangent_preset(scene: Scene, selection: KeyIndices, preset: str, source: Scene | None = None) -> Scene:
    """Give the selected keys a preset tangent.

    ``flat``: zero slope; ``auto``: the slope through the two neighbours, flat at the first and last key
    and where the key is a peak or a dip (no overshoot); these two take handles a third of their
    segments. ``linear``: the mean slope of the two segments on handles of POLYLINE_HANDLE of them (the
    shortest the cost resolves), so that segments between linear-like keys run nearly straight.
    ``optimizer``: the tangents ``source`` (an optimization's result) has for the same keys, where its
    keys have the same times and values. These presets unify broken tangents (the optimizer may then
    move the key). ``break``: the keys' in and out tangents come apart (the curve is unchanged; each
    side then moves alone and the optimizer holds the key); ``unify``: one angle for both sides, the
    mean of the two sides' slopes (the curve changes only where they differed).
    """
    if preset not in TANGENT_PRESETS:
        raise ValueError(f"unknown tangent preset {preset!r}")
    for ref, indices in selection.items():
        keys = scene.channel(ref).keys.copy()
        sel = _mask(len(keys), indices)
        if not sel.any():
            continue
        if preset == "optimizer":
            if source is None:
                continue
            theirs = source.channel(ref).keys
            if theirs.shape != keys.shape:
                continue
            same = sel & (theirs[:, T] == keys[:, T]) & (theirs[:, V] == keys[:, V])
            keys[same, THETA:] = theirs[same, THETA:]
        elif preset == "break":
            keys[sel, BROKEN] = 1.0
        elif preset == "unify":
            slope = 0.5 * (np.tan(keys[sel, THETA]) + np.tan(keys[sel, THETA_IN]))
            keys[sel, THETA] = np.clip(np.arctan(slope), -THETA_LIMIT, THETA_LIMIT)
            keys[sel, BROKEN] = 0.0
        else:
            keys[sel, THETA:] = _preset_tangents(keys, preset)[sel]
        _fit_handles(keys)
        scene = scene.with_channel(ref, scene.channel(ref).with_keys(keys))
    return scene


def _split_segment(k0: FloatArray, k1: FloatArray, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Split the Bezier segment k0..k1 at time ``t`` (de Casteljau): the two keys with shortened
    handles and the new key between them. The curve keeps its exact shape, and the new key's handles
    are aligned (the split point's two control points are collinear with it); between two broken keys
    (a held segment) the new key is broken too, so the optimizer keeps holding both halves."""
    width = k1[T] - k0[T]
    out_x, in_x = k0[T_F], k1[T_B]
    c = 3.0 * out_x
    b = 3.0 * (width + in_x) - 2.0 * c
    a = width - c - b
    s = float(solve_cubic_time(np.array([a]), np.array([b]), np.array([c]), np.array([t - k0[T]]),
                               np.array([width]))[0])  # fmt: skip
    p0 = np.array([k0[T], k0[V]])
    p1 = p0 + k0[T_F] * np.array([1.0, np.tan(k0[THETA])])
    p3 = np.array([k1[T], k1[V]])
    p2 = p3 + k1[T_B] * np.array([1.0, np.tan(float(in_angle(k1)))])
    q0, q1, q2 = p0 + s * (p1 - p0), p1 + s * (p2 - p1), p2 + s * (p3 - p2)
    r0, r1 = q0 + s * (q1 - q0), q1 + s * (q2 - q1)
    mid = r0 + s * (r1 - r0)
    left, right = k0.copy(), k1.copy()
    left[T_F] = q0[0] - p0[0]
    right[T_B] = q2[0] - p3[0]
    theta = float(np.clip(np.arctan2(r1[1] - r0[1], r1[0] - r0[0]), -THETA_LIMIT, THETA_LIMIT))
    held = float(k0[BROKEN] != 0.0 and k1[BROKEN] != 0.0)
    new = full_keys([t, mid[1], theta, r0[0] - t, r1[0] - t, theta, held])[0]
    return left, new, right


def insert_key(scene: Scene, refs: Sequence[ChannelRef], t: float) -> tuple[Scene, int]:
    """A key at frame ``t`` on each channel of ``refs`` that has none there, on the curve: inside the
    keyed range the segment is split so the curve keeps its shape; outside it the key holds the end
    value with a flat tangent. Returns the scene and the number of keys inserted."""
    inserted = 0
    for ref in refs:
        channel = scene.channel(ref)
        keys = channel.keys
        if len(keys) and np.min(np.abs(keys[:, T] - t)) < KEY_SPACING:
            continue
        if len(keys) == 0:
            out = full_keys([t, channel.value, 0.0, -1.0, 1.0])
        elif t < keys[0, T] or t > keys[-1, T]:
            end = 0 if t < keys[0, T] else len(keys) - 1
            gap = abs(keys[end, T] - t)
            row = full_keys([t, keys[end, V], 0.0, -gap / 3.0, gap / 3.0])
            out = np.vstack([row, keys]) if end == 0 else np.vstack([keys, row])
        else:
            i = int(np.searchsorted(keys[:, T], t)) - 1
            left, new, right = _split_segment(keys[i], keys[i + 1], t)
            out = np.vstack([keys[:i], left[None], new[None], right[None], keys[i + 2 :]])
        _fit_handles(out)
        scene = scene.with_channel(ref, channel.with_keys(out))
        inserted += 1
    return scene, inserted


def delete_keys(scene: Scene, selection: KeyIndices) -> tuple[Scene, int]:
    """Remove the selected keys; a channel keeps at least one key (its first selected one stays).

    Returns the scene and the number of keys removed."""
    removed = 0
    for ref, indices in selection.items():
        keys = scene.channel(ref).keys
        sel = _mask(len(keys), indices)
        if not sel.any():
            continue
        if sel.all():
            sel[int(np.nonzero(sel)[0][0])] = False
        removed += int(sel.sum())
        scene = scene.with_channel(ref, scene.channel(ref).with_keys(keys[~sel]))
    return scene, removed
