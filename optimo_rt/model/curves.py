"""Animation curves: keys with tangent handles, cubic Bezier segments in time and value.

A key is one row ``(t, v, theta, t_b, t_f, theta_in, broken)``: time (frames), value, tangent angle
(radians in the frame/value plane), backward handle length (< 0, frames), forward handle length (> 0,
frames), and for a key with broken tangents (Maya's "break tangents", ``broken`` 1) the in side's own
angle ``theta_in``; ``theta`` is then the out side's. An aligned key (``broken`` 0, the default, the
optimizer's parametrization) has one angle for both sides and ``theta_in == theta``. Handle points are
``(t + t_b, v + t_b*tan(theta_in))`` and ``(t + t_f, v + t_f*tan(theta))``. Rows of 5 numbers (an
aligned key) are accepted wherever keys are made and widened.
Segment i..i+1 is the cubic Bezier through key i, its forward handle, the backward handle of key
i+1 and key i+1; outside the first and last key the curve holds the end value.

Everything here is pure numpy, no threads, no GL; any thread may call it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from optimo_rt.errors import InputError

FloatArray = NDArray[np.float64]

T, V, THETA, T_B, T_F, THETA_IN, BROKEN = 0, 1, 2, 3, 4, 5, 6
KEY_WIDTH = 7
ALIGNED_WIDTH = 5  # (t, v, theta, t_b, t_f): an aligned key as files and callers write it
TANGENT_COLUMNS = (THETA, T_B, T_F)
KEY_FIELDS = ("t", "v", "theta", "t_b", "t_f", "theta_in", "broken")
_MAX_THETA = float(np.nextafter(np.pi / 2, 0.0))

_NEWTON_ITERATIONS = 60
_PLAIN_NEWTON_STEPS = 5
_NEWTON_TOL = 1e-13
# handle length / gap of "polyline" keys: the shortest handle the cost's quadrature resolves
# (model.sampling.SHORTEST_HANDLE_FRACTION); shorter corners make accelerations it cannot integrate
POLYLINE_HANDLE = 1.0 / 6.0


def _readonly(a: FloatArray) -> FloatArray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Channel:
    """One animated scalar (a joint's ``rot_x``, an IK target's ``pos_y`` ...).

    ``keys`` has shape (K, 7) (given as (K, 5) rows of aligned keys, it is widened); with K == 0 the
    channel holds ``value`` everywhere. The arrays are read-only: edits make new channels.
    """

    value: float = 0.0
    keys: FloatArray = field(default_factory=lambda: _readonly(np.zeros((0, KEY_WIDTH))))

    def __post_init__(self) -> None:
        object.__setattr__(self, "keys", _readonly(full_keys(self.keys)))
        object.__setattr__(self, "value", float(self.value))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Channel):
            return NotImplemented
        return self.value == other.value and np.array_equal(self.keys, other.keys)

    def __hash__(self) -> int:
        return hash((self.value, self.keys.tobytes()))

    @property
    def animated(self) -> bool:
        return len(self.keys) > 0

    @property
    def broken(self) -> NDArray[np.bool_]:
        """(K,): which keys have broken tangents."""
        return np.asarray(self.keys[:, BROKEN] != 0.0)

    def with_tangents(self, tangents: FloatArray) -> Channel:
        """A copy whose ``(theta, t_b, t_f)`` columns are ``tangents`` (K, 3); t and v kept bit for bit
        (on a broken key ``theta`` is the out angle; its in angle is kept)."""
        keys = self.keys.copy()
        keys[:, THETA : T_F + 1] = tangents
        return Channel(self.value, keys)

    def with_keys(self, keys: FloatArray) -> Channel:
        return Channel(self.value, keys)

    def evaluate(self, times: FloatArray | float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Value, first and second derivative per frame at ``times`` (frames)."""
        t = np.atleast_1d(np.asarray(times, dtype=np.float64))
        if not self.animated:
            return np.full_like(t, self.value), np.zeros_like(t), np.zeros_like(t)
        return evaluate_keys(self.keys, t)


def full_keys(keys: ArrayLike) -> FloatArray:
    """``keys`` as (K, 7) rows, a fresh array: rows of 5 numbers become aligned keys; on aligned keys
    ``theta_in`` is set to ``theta`` and ``broken`` to 0, on broken ones ``broken`` to 1."""
    a = np.array(keys, dtype=np.float64, copy=True)
    if a.size == 0:
        return np.zeros((0, KEY_WIDTH))
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] not in (ALIGNED_WIDTH, KEY_WIDTH):
        raise ValueError(f"keys need rows of {ALIGNED_WIDTH} or {KEY_WIDTH} numbers, got shape {a.shape}")
    if a.shape[1] == ALIGNED_WIDTH:
        a = np.concatenate([a, a[:, THETA : THETA + 1], np.zeros((len(a), 1))], axis=1)
    broken = a[:, BROKEN] != 0.0
    a[:, BROKEN] = broken
    a[~broken, THETA_IN] = a[~broken, THETA]
    return a


def in_angle(rows: FloatArray) -> FloatArray:
    """The in side's tangent angle of key rows (..., 5 or 7): ``theta_in`` on broken keys, else ``theta``.

    Read through the ``broken`` flag, so a key table whose aligned keys had only ``theta`` written (the
    optimizer's) is read right."""
    if rows.shape[-1] < KEY_WIDTH:
        return np.asarray(rows[..., THETA])
    return np.asarray(np.where(rows[..., BROKEN] != 0.0, rows[..., THETA_IN], rows[..., THETA]))


def validate_keys(keys: FloatArray, source: str, place: str) -> None:
    """Raise :class:`InputError` unless ``keys`` (K, 5 or 7) make a valid curve.

    Valid: finite numbers, strictly increasing key times, ``t_b < 0 < t_f``, ``|theta| < pi/2`` (and
    ``|theta_in|`` on broken keys).
    """
    if keys.ndim != 2 or keys.shape[1] not in (ALIGNED_WIDTH, KEY_WIDTH):
        raise InputError(
            source, place, f"a key needs 5 numbers (t, v, theta, t_b, t_f), got shape {keys.shape}"
        )
    for i, row in enumerate(keys):
        where = f"{place}[{i}]"
        for name, x in zip(KEY_FIELDS, row, strict=False):
            if not np.isfinite(x):
                raise InputError(source, where, f"{name} is not a finite number ({x})")
        if not row[T_B] < 0.0:
            raise InputError(source, where, f"backward handle t_b must be negative, got {row[T_B]}")
        if not row[T_F] > 0.0:
            raise InputError(source, where, f"forward handle t_f must be positive, got {row[T_F]}")
        angles = [("theta", row[THETA])]
        if len(row) > BROKEN and row[BROKEN]:
            angles.append(("theta_in", row[THETA_IN]))
        for name, angle in angles:
            if not abs(angle) < np.pi / 2:
                raise InputError(
                    source, where, f"tangent angle {name} must lie inside (-pi/2, pi/2), got {angle}"
                )
        if i > 0 and not row[T] > keys[i - 1, T]:
            raise InputError(
                source, where, f"key times must increase strictly: {row[T]} follows {keys[i - 1, T]}"
            )


def sample_jerk(keys: FloatArray, start: NDArray[np.intp], t: FloatArray) -> FloatArray:
    return sample_jerk_rows(keys[start], keys[start + 1], t)


@dataclass(frozen=True)
class _SegmentAt:
    """A segment's Bezier in the power basis at curve parameter s, with its s-derivatives.

    x(s) - x0 = a s^3 + b s^2 + c s and v(s) - v0 = av s^3 + bv s^2 + cv s; dx, ddx, dv, ddv are the
    first and second derivatives by s at the solved s.
    """

    a: FloatArray
    av: FloatArray
    s: FloatArray
    value: FloatArray
    dx: FloatArray
    ddx: FloatArray
    dv: FloatArray
    ddv: FloatArray


def _segment_at(k0: FloatArray, k1: FloatArray, t: FloatArray) -> _SegmentAt:
    width = k1[:, T] - k0[:, T]
    rise = k1[:, V] - k0[:, V]
    out_x, in_x = k0[:, T_F], k1[:, T_B]
    out_v, in_v = out_x * np.tan(k0[:, THETA]), in_x * np.tan(in_angle(k1))
    c = 3.0 * out_x
    b = 3.0 * (width + in_x) - 2.0 * c
    a = width - c - b
    cv = 3.0 * out_v
    bv = 3.0 * (rise + in_v) - 2.0 * cv
    av = rise - cv - bv
    s = solve_cubic_time(a, b, c, t - k0[:, T], width)
    return _SegmentAt(
        a=a,
        av=av,
        s=s,
        value=((av * s + bv) * s + cv) * s + k0[:, V],
        dx=(3.0 * a * s + 2.0 * b) * s + c,
        ddx=6.0 * a * s + 2.0 * b,
        dv=(3.0 * av * s + 2.0 * bv) * s + cv,
        ddv=6.0 * av * s + 2.0 * bv,
    )


def sample_jerk_rows(k0: FloatArray, k1: FloatArray, t: FloatArray) -> FloatArray:
    """d3v/dt3 (per frame^3) at times ``t`` inside the segments given by their keys' rows (M, 7).

    With A = v2 x1 - v1 x2 (derivatives by s): d2v/dt2 = A / x1^3 and
    d3v/dt3 = (A1 x1 - 3 A x2) / x1^5, where A1 = v3 x1 - v1 x3 (v3 = 6 av, x3 = 6 a).
    """
    g = _segment_at(k0, k1, t)
    big_a = g.ddv * g.dx - g.dv * g.ddx
    big_a1 = 6.0 * g.av * g.dx - g.dv * 6.0 * g.a
    return (big_a1 * g.dx - 3.0 * big_a * g.ddx) / g.dx**5


def sample_segments(
    keys: FloatArray, start: NDArray[np.intp], t: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Value, dv/dt and d2v/dt2 (per frame) at times ``t`` (M,) inside the segments that begin at rows
    ``start`` (M,) of ``keys``: one vectorized pass over every segment/time pair.

    Both coordinates of the Bezier go to the power basis relative to the segment's first key,
    x(s) = a s^3 + b s^2 + c s and v(s) = v0 + av s^3 + bv s^2 + cv s; then x(s) = t is solved for s
    and dv/dt = v'/x', d2v/dt2 = (v'' x' - v' x'') / x'^3.
    """
    return sample_rows(keys[start], keys[start + 1], t)


def sample_rows(k0: FloatArray, k1: FloatArray, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`sample_segments` for segments given by their two keys' rows (M, 7 or 5) each."""
    return segment_rates(_segment_at(k0, k1, t))


def segment_rates(g: _SegmentAt) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Value, dv/dt = v'/x' and d2v/dt2 = (v'' x' - v' x'') / x'^3 of segments solved at their times."""
    return g.value, g.dv / g.dx, (g.ddv * g.dx - g.dv * g.ddx) / (g.dx * g.dx * g.dx)


def solve_cubic_time(
    a: FloatArray, b: FloatArray, c: FloatArray, target: FloatArray, width: FloatArray
) -> FloatArray:
    """s in [0, 1] with a s^3 + b s^2 + c s = target, for monotone cubics (x(s) of a valid segment).

    A few plain Newton steps from the linear guess settle almost every pair; the rest (if any) go
    through Newton with a bisection safeguard.
    """
    s = np.minimum(np.maximum(target / width, 0.0), 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(_PLAIN_NEWTON_STEPS):
            f = ((a * s + b) * s + c) * s - target
            df = (3.0 * a * s + 2.0 * b) * s + c
            s = np.minimum(np.maximum(s - f / df, 0.0), 1.0)
    f = ((a * s + b) * s + c) * s - target
    tol = _NEWTON_TOL * np.maximum(width, 1.0)
    bad = ~(np.abs(f) <= tol)
    if bad.any():
        idx = np.nonzero(bad)[0]
        s[idx] = _safeguarded_newton(a[idx], b[idx], c[idx], target[idx], tol[idx])
    return s


def _safeguarded_newton(
    a: FloatArray, b: FloatArray, c: FloatArray, target: FloatArray, tol: FloatArray
) -> FloatArray:
    lo = np.zeros_like(target)
    hi = np.ones_like(target)
    s = np.full_like(target, 0.5)
    for _ in range(_NEWTON_ITERATIONS):
        f = ((a * s + b) * s + c) * s - target
        df = (3.0 * a * s + 2.0 * b) * s + c
        below = f < 0.0
        lo = np.where(below, s, lo)
        hi = np.where(below, hi, s)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = s - f / df
        bad = ~((step > lo) & (step < hi))
        done = np.abs(f) <= tol
        s = np.where(done, s, np.where(bad, 0.5 * (lo + hi), step))
        if done.all():
            break
    return s


def segment_index(key_times: FloatArray, t: FloatArray) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
    """Index of the segment holding each time, and a mask of times strictly inside the keyed range."""
    inside = (t > key_times[0]) & (t < key_times[-1])
    seg = np.searchsorted(key_times, t, side="right") - 1
    seg = np.clip(seg, 0, max(len(key_times) - 2, 0))
    return seg.astype(np.intp), inside


def evaluate_keys(keys: FloatArray, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Evaluate a keyed curve (K, 7 or 5) at frames ``t`` (M,): value, dv/dt, d2v/dt2 per frame."""
    value = np.empty_like(t)
    d1 = np.zeros_like(t)
    d2 = np.zeros_like(t)
    times = keys[:, T]
    value[t <= times[0]] = keys[0, V]
    value[t >= times[-1]] = keys[-1, V]
    if len(keys) < 2:
        value[:] = keys[0, V]
        return value, d1, d2
    seg, inside = segment_index(times, t)
    # Exactly on an inner key: value is the key's; derivatives come from the segment it starts.
    if inside.any():
        value[inside], d1[inside], d2[inside] = sample_segments(keys, seg[inside], t[inside])
    return value, d1, d2


def auto_tangents(times: ArrayLike, values: ArrayLike, mode: str = "spline") -> FloatArray:
    """Keys (K, 5), aligned, with tangents an animator's tool would give by default.

    ``mode``: ``"flat"`` (zero slope), ``"spline"`` (Catmull-Rom slope, flat at the ends) or
    ``"linear"`` (slope of the secant). Handles span a third of the neighbouring gap, except for
    ``"polyline"``: linear slopes on handles of :data:`POLYLINE_HANDLE` of the gap, the nearest aligned
    handles come to linear interpolation while the cost can still integrate the corners (exactly
    linear segments need broken keys: :func:`linear_keys`).
    """
    t = np.asarray(times, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    k = len(t)
    keys = np.zeros((k, ALIGNED_WIDTH))
    keys[:, T] = t
    keys[:, V] = v
    gaps = np.diff(t)
    if k == 1:
        keys[0, T_B], keys[0, T_F] = -1.0, 1.0
        return keys
    back = np.concatenate([[gaps[0]], gaps])
    fwd = np.concatenate([gaps, [gaps[-1]]])
    reach = POLYLINE_HANDLE if mode == "polyline" else 1.0 / 3.0
    keys[:, T_B] = -back * reach
    keys[:, T_F] = fwd * reach
    if mode == "flat":
        slope = np.zeros(k)
    elif mode in ("linear", "polyline"):
        secant = np.diff(v) / gaps
        slope = np.concatenate([[secant[0]], 0.5 * (secant[:-1] + secant[1:]), [secant[-1]]])
    elif mode == "spline":
        slope = np.zeros(k)
        if k > 2:
            slope[1:-1] = (v[2:] - v[:-2]) / (t[2:] - t[:-2])
    else:
        raise ValueError(f"unknown tangent mode {mode!r}")
    keys[:, THETA] = slope_angle(slope)
    return keys


def slope_angle(slope: ArrayLike) -> FloatArray:
    """Tangent angles of slopes (value per frame); a near-vertical slope, which would round to pi/2
    (no curve may hold it), is kept just inside."""
    return np.asarray(np.clip(np.arctan(np.asarray(slope, dtype=np.float64)), -_MAX_THETA, _MAX_THETA))


def hermite_keys(
    times: ArrayLike,
    values: ArrayLike,
    in_slopes: ArrayLike,
    out_slopes: ArrayLike,
    same_angle: float = 0.0,
) -> FloatArray:
    """Keys (K, 7) of the cubic Hermite spline through ``values`` with these one-sided slopes (value
    per frame) at each key: handles a third of each gap, which makes each Bezier segment that Hermite
    exactly (time runs uniformly along it). A key whose two angles differ by more than ``same_angle``
    (radians) has broken tangents; the in side of the first key and the out side of the last shape
    nothing and are taken from the other side.
    """
    keys = full_keys(auto_tangents(times, values, "linear"))
    if len(keys) < 2:
        return keys
    theta_in, theta = slope_angle(in_slopes), slope_angle(out_slopes)
    theta_in[0], theta[-1] = theta[0], theta_in[-1]
    keys[:, THETA], keys[:, THETA_IN] = theta, theta_in
    keys[:, BROKEN] = np.abs(theta - theta_in) > same_angle
    return full_keys(keys)


def linear_keys(times: ArrayLike, values: ArrayLike) -> FloatArray:
    """Keys (K, 7) whose segments are exactly linear between the values (glTF's LINEAR, Maya's linear
    tangents): handles a third of each gap along the segment, so each key's in side takes the slope of
    the segment before it and its out side the slope of the one after. Every key has broken tangents,
    also where the two slopes agree (a still stretch, the end keys): the optimizer holds broken keys,
    so no segment the source says is linear bends until the animator unifies its keys.
    """
    t = np.asarray(times, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if len(t) < 2:
        return full_keys(auto_tangents(t, v, "linear"))
    secant = np.diff(v) / np.diff(t)
    keys = hermite_keys(t, v, np.concatenate([secant[:1], secant]), np.concatenate([secant, secant[-1:]]))
    keys[:, BROKEN] = 1.0
    return keys
