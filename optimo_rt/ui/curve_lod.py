"""Level of detail for the curve editor: which keys and handles to draw so that what is drawn can be
told apart (a baked glTF curve has a key on every frame; the Fox has 72 such curves).

Keys nearer than KEY_MIN_PX on screen are drawn as one marker; handles are drawn only on keys at least
HANDLE_MIN_PX from both neighbours, and a handle point only where it lies clear of its key. A curve's
line or key marker that a curve drawn after it covers exactly (the same pixels, to half a pixel) is not
drawn at all: what is on screen is the same, and llvmpipe, which rasterizes on the CPU, is spared
most of the Fox's 45 curves (15 distinct lines, 248 distinct key markers out of 2790). Translucent
bands across the whole plot (the joint limits) are filled as one layer of their composite, row span by
row span: the same pixels, where 69 layers of a mocap clip's bands blended the plot 69 times over (on
llvmpipe, 2/3 of the frame). Pure numpy.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.curves import FloatArray

KEY_MIN_PX = 10.0  # a key marker is 7 px across: nearer keys cannot be told apart
MARKER_APART_PX = 2.5  # a marker this near a later curve's (centre to centre) is mostly under it
HANDLE_MIN_PX = 28.0
HANDLE_CLEAR_PX = 9.0  # a handle point nearer its key than this is not drawn (nor picked): the key wins
MARGIN_PX = 12.0
STRAIGHT_PX = 0.25  # a line's sample this near the chord of its neighbours is left out
LEVEL_OF_DETAIL = True  # False draws every key and handle in view (the benchmark's reference)
SKIP_COVERED = True  # False draws lines and markers that later curves cover exactly (the benchmark's)
COMPOSITE_BANDS = True  # False fills each limit band on its own, layer over layer (the benchmark's)

Indices = NDArray[np.intp]


def in_view(px: FloatArray, x0: float, x1: float) -> NDArray[np.bool_]:
    """Which keys (screen x) lie in the plot's columns, or within MARGIN_PX of them."""
    return (px >= x0 - MARGIN_PX) & (px <= x1 + MARGIN_PX)


def drawn_keys(x: FloatArray) -> Indices:
    """Indices of the keys to draw, one per KEY_MIN_PX column (``x``: pixels from frame 0, so that the
    columns, hence the keys drawn, stay put while the view pans)."""
    if not LEVEL_OF_DETAIL or len(x) < 2:
        return np.arange(len(x))
    _, first = np.unique(np.floor(x / KEY_MIN_PX), return_index=True)
    return np.sort(first)


def keys_with_handles(px: FloatArray) -> Indices:
    """Indices of the keys whose handles can be told apart from their neighbours' (at least
    HANDLE_MIN_PX from both)."""
    if not LEVEL_OF_DETAIL or len(px) < 2:
        return np.arange(len(px))
    gaps = np.diff(px)
    room = np.minimum(np.concatenate([[np.inf], gaps]), np.concatenate([gaps, [np.inf]]))
    return np.nonzero(room >= HANDLE_MIN_PX)[0]


def clear_of_key(hx: FloatArray, hy: FloatArray, kx: FloatArray, ky: FloatArray) -> NDArray[np.bool_]:
    """Which handle points lie far enough from their key to be seen and grabbed."""
    if not LEVEL_OF_DETAIL:
        return np.ones(len(hx), dtype=bool)
    return np.hypot(hx - kx, hy - ky) >= HANDLE_CLEAR_PX


def line_samples(py: FloatArray, k0: int) -> Indices:
    """Indices of a line's samples to draw (screen y of samples evenly spaced across, the first at grid
    index ``k0``, see curve_view.SampleGrid): a sample at an odd grid index that lies within
    STRAIGHT_PX of the chord of its two neighbours is left out. Its neighbours, at even indices, never
    are, so the line moves by at most STRAIGHT_PX, and a straight stretch (linear keys, a flat
    channel) costs half the vertices; the choice is anchored to the grid, so it holds while panning."""
    n = len(py)
    if not LEVEL_OF_DETAIL or n < 3:
        return np.arange(n)
    off_chord = 0.5 * np.abs(py[:-2] - 2.0 * py[1:-1] + py[2:])  # evenly spaced: the vertical distance
    odd = (k0 + np.arange(1, n - 1)) % 2 == 1
    drop = np.zeros(n, dtype=bool)
    drop[1:-1] = odd & (off_chord <= STRAIGHT_PX)
    return np.nonzero(~drop)[0]


def covered_lines(paths: list[FloatArray], weights: list[float]) -> list[bool]:
    """Which lines (screen y at the same x samples, in draw order) lie under a line drawn after them
    along their whole length (to half a pixel), at least as wide: drawing them changes no pixel."""
    seen: dict[bytes, float] = {}
    out = [False] * len(paths)
    for i in reversed(range(len(paths))):
        if not (LEVEL_OF_DETAIL and SKIP_COVERED):
            break
        key = np.round(np.asarray(paths[i]) * 2.0).astype(np.int64).tobytes()
        wider = seen.get(key)
        out[i] = wider is not None and wider >= weights[i]
        seen[key] = max(wider or 0.0, weights[i])
    return out


def covered_markers(
    points: list[tuple[FloatArray, FloatArray]], apart_px: float | None = None
) -> list[NDArray[np.bool_]]:
    """For each curve's key markers (screen x, y; in draw order, all the same size), which lie on the
    very pixel of a marker of a curve drawn after it (so they are hidden under it), or, with
    ``apart_px`` > 0, within ``apart_px`` of a marker drawn after it and shown (most of it under that
    one: the two cannot be told apart; a mocap clip's 69 curves bunch 3,200 markers in a 195 px plot;
    None: MARKER_APART_PX)."""
    out = [np.zeros(len(px), dtype=bool) for px, _ in points]
    if not (LEVEL_OF_DETAIL and SKIP_COVERED) or not points:
        return out
    px = np.concatenate([np.asarray(p[0]) for p in points])
    py = np.concatenate([np.asarray(p[1]) for p in points])
    owner = np.repeat(np.arange(len(points)), [len(p[0]) for p in points])
    if not len(px):
        return out
    apart = MARKER_APART_PX if apart_px is None else apart_px
    if apart > 0.0:
        return _split(_crowded(px, py, owner, apart), points)
    cells = np.round(px).astype(np.int64) * (1 << 32) + np.round(py).astype(np.int64)
    _, group = np.unique(cells, return_inverse=True)
    last = np.full(int(group.max()) + 1, -1, dtype=np.int64)
    np.maximum.at(last, group, owner)  # the curve drawn last on each pixel
    return _split(owner < last[group], points)


def _split(hidden: NDArray[np.bool_], points: list[tuple[FloatArray, FloatArray]]) -> list[NDArray[np.bool_]]:
    bounds = np.cumsum([0, *(len(p[0]) for p in points)])
    return [hidden[a:b] for a, b in itertools.pairwise(bounds)]


def _crowded(px: FloatArray, py: FloatArray, owner: Indices, apart_px: float) -> NDArray[np.bool_]:
    """Which markers lie within ``apart_px`` of a shown marker of a later curve: curve by curve from the
    last drawn (all its markers shown: one curve's own are spaced by ``drawn_keys``) to the first."""
    from scipy.spatial import cKDTree

    pairs = cKDTree(np.column_stack([px, py])).query_pairs(apart_px, output_type="ndarray")
    hidden = np.zeros(len(px), dtype=bool)
    if not len(pairs):
        return hidden
    lower, upper = pairs[:, 0], pairs[:, 1]  # each pair as (earlier curve's marker, later curve's)
    swap = owner[lower] > owner[upper]
    lower, upper = np.where(swap, upper, lower), np.where(swap, lower, upper)
    keep = owner[lower] < owner[upper]  # markers of one curve never hide each other
    lower, upper = lower[keep], upper[keep]
    order = np.argsort(-owner[lower], kind="stable")
    lower, upper = lower[order], upper[order]
    starts = np.flatnonzero(np.diff(owner[lower], prepend=-1))  # one run per curve, the last first
    for a, b in itertools.pairwise([*starts, len(lower)]):
        np.logical_or.at(hidden, lower[a:b], ~hidden[upper[a:b]])  # later curves are settled already
    return hidden


Rgba = tuple[float, float, float, float]


def composite_bands(bands: list[tuple[float, float, Rgba]]) -> list[tuple[float, float, Rgba]]:
    """Translucent bands spanning the same columns, ``(y0, y1, rgba)`` in draw order (y0 < y1, colour
    not premultiplied), as non-overlapping spans with the colour and alpha of the bands over them
    blended in order ("over"): drawn over any background, one span gives the pixels of its layers.
    Spans no band covers are left out. Without COMPOSITE_BANDS, the bands as they are."""
    if not COMPOSITE_BANDS or len(bands) < 2:
        return list(bands)
    lo = np.array([b[0] for b in bands])
    hi = np.array([b[1] for b in bands])
    rgba = np.array([b[2] for b in bands], dtype=np.float64)
    edges = np.unique(np.concatenate([lo, hi]))
    mid = 0.5 * (edges[:-1] + edges[1:])
    over = (lo[:, None] <= mid[None, :]) & (mid[None, :] < hi[:, None])  # (bands, spans)
    alpha = np.zeros(len(mid))
    colour = np.zeros((len(mid), 3))  # premultiplied
    for k in range(len(bands)):
        a = rgba[k, 3] * over[k]
        colour = rgba[k, :3] * a[:, None] + colour * (1.0 - a)[:, None]
        alpha = a + alpha * (1.0 - a)
    shown = np.nonzero(alpha > 0.0)[0]
    rgb = colour[shown] / alpha[shown, None]
    return [
        (float(edges[j]), float(edges[j + 1]), (float(r), float(g), float(b), float(alpha[j])))
        for j, (r, g, b) in zip(shown, rgb, strict=True)
    ]
