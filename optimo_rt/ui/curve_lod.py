"""Level of detail for the curve editor: which keys and handles to draw so that what is drawn can be
told apart (a baked glTF curve has a key on every frame; the Fox has 72 such curves).

Keys nearer than KEY_MIN_PX on screen are drawn as one marker; handles are drawn only on keys at least
HANDLE_MIN_PX from both neighbours, and a handle point only where it lies clear of its key. Pure numpy.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.curves import FloatArray

KEY_MIN_PX = 10.0  # a key marker is 7 px across: nearer keys cannot be told apart
HANDLE_MIN_PX = 28.0
HANDLE_CLEAR_PX = 9.0  # a handle point nearer its key than this is not drawn (nor picked): the key wins
MARGIN_PX = 12.0
LEVEL_OF_DETAIL = True  # False draws every key and handle in view (the benchmark's reference)

Indices = NDArray[np.intp]


def in_view(px: FloatArray, x0: float, x1: float) -> Indices:
    return np.nonzero((px >= x0 - MARGIN_PX) & (px <= x1 + MARGIN_PX))[0]


def drawn_keys(px: FloatArray, x0: float, x1: float) -> Indices:
    """Indices of the keys to draw: those in view, one per KEY_MIN_PX column of the screen."""
    inside = in_view(px, x0, x1)
    if not LEVEL_OF_DETAIL or len(inside) < 2:
        return inside
    _, first = np.unique(np.floor(px[inside] / KEY_MIN_PX), return_index=True)
    return inside[np.sort(first)]


def keys_with_handles(px: FloatArray, x0: float, x1: float) -> Indices:
    """Indices of the keys in view whose handles can be told apart from their neighbours'."""
    inside = in_view(px, x0, x1)
    if not LEVEL_OF_DETAIL or len(px) < 2:
        return inside
    gaps = np.diff(px)
    room = np.minimum(np.concatenate([[np.inf], gaps]), np.concatenate([gaps, [np.inf]]))
    return inside[room[inside] >= HANDLE_MIN_PX]


def clear_of_key(hx: FloatArray, hy: FloatArray, kx: FloatArray, ky: FloatArray) -> NDArray[np.bool_]:
    """Which handle points lie far enough from their key to be seen and grabbed."""
    if not LEVEL_OF_DETAIL:
        return np.ones(len(hx), dtype=bool)
    return np.hypot(hx - kx, hy - ky) >= HANDLE_CLEAR_PX
