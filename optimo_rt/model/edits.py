"""Hand edits of curves, as the curve editor makes them: move a key, drag an aligned tangent handle.

Each returns a new Scene. Keys stay strictly ordered and handles stay valid (inside their segment),
so an edited curve is always a function of time.
"""

from __future__ import annotations

import numpy as np

from optimo_rt.model.curves import T_B, T_F, THETA, T, V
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


def move_key(scene: Scene, ref: ChannelRef, k: int, t: float, v: float) -> Scene:
    """Key ``k`` of the channel to time ``t`` (kept between its neighbours) and value ``v``."""
    keys = scene.channel(ref).keys.copy()
    lo = keys[k - 1, T] + KEY_SPACING if k > 0 else -np.inf
    hi = keys[k + 1, T] - KEY_SPACING if k + 1 < len(keys) else np.inf
    keys[k, T] = float(np.clip(t, lo, hi))
    keys[k, V] = float(v)
    _fit_handles(keys)
    return scene.with_channel(ref, scene.channel(ref).with_keys(keys))


def drag_handle(scene: Scene, ref: ChannelRef, k: int, side: str, x: float, y: float) -> Scene:
    """Drag key ``k``'s ``side`` ("in" or "out") handle to (x frames, y value).

    The handles stay aligned: the angle follows the dragged handle, the other handle keeps its length.
    """
    keys = scene.channel(ref).keys.copy()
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
        keys[k, THETA] = float(np.clip(np.arctan2(v - y, extent), -THETA_LIMIT, THETA_LIMIT))
    else:
        raise ValueError(f"side must be 'in' or 'out', got {side!r}")
    return scene.with_channel(ref, scene.channel(ref).with_keys(keys))


def handle_points(keys: np.ndarray, k: int) -> tuple[tuple[float, float], tuple[float, float]]:
    """The in and out handle points of key ``k``."""
    t, v, th, tb, tf = keys[k]
    s = np.tan(th)
    return (float(t + tb), float(v + tb * s)), (float(t + tf), float(v + tf * s))
