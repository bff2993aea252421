"""Key reduction: sparse keys with aligned Bezier handles that stay within a tolerance of dense motion.

Baked and captured motion (a glTF character's animation, mocap) has a key on every frame: the optimizer
can only change what happens between frames, and the curve editor shows walls of keys. This fits each
channel again with few keys, in the optimizer's own parametrization (key value on the original curve,
one tangent angle and two handle lengths per key), so that at every frame of the keyed range (and at
every original key time) the new curve is within the tolerance of the original.

The fit, per channel: keep the first and last key; give every kept key the original's value and slope
there, with handles a third of the neighbouring gaps; evaluate the new curve at every checked time;
split every segment whose worst error exceeds the tolerance at the original key nearest its worst
time; repeat until every segment holds. Two neighbouring original keys are never split further, so the
loop ends (at worst with the original keys' times).

Rotations are held to ``tolerance_deg``; positions (IK targets, a root's translation) to the length that
tolerance sweeps at the rig's size (``radians(tolerance_deg) * rig.size()``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from optimo_rt.model.curves import T_B, T_F, THETA, Channel, FloatArray, T, V
from optimo_rt.model.rig import Joint, Rig
from optimo_rt.model.scene import Scene

_MAX_ROUNDS = 200
Channels = tuple[Channel, Channel, Channel]


@dataclass(frozen=True)
class ReductionReport:
    keys_before: int
    keys_after: int
    worst_rotation_deg: float  # over every checked time of every rotation channel
    worst_position: float  # scene units, over the position channels (0 when there are none)
    position_tolerance: float
    seconds: float

    @property
    def ratio(self) -> float:
        return self.keys_after / self.keys_before if self.keys_before else 1.0


def check_times(keys: FloatArray) -> FloatArray:
    """The times a reduced channel is held at: every whole frame of the keyed range and every key time."""
    lo, hi = float(keys[0, T]), float(keys[-1, T])
    frames = np.arange(np.ceil(lo), np.floor(hi) + 1.0)
    return np.unique(np.concatenate([frames, keys[:, T]]))


def _build(times: FloatArray, values: FloatArray, slopes: FloatArray) -> FloatArray:
    keys = np.zeros((len(times), 5))
    keys[:, T], keys[:, V] = times, values
    gaps = np.diff(times)
    keys[:, T_B] = -np.concatenate([[gaps[0]], gaps]) / 3.0
    keys[:, T_F] = np.concatenate([gaps, [gaps[-1]]]) / 3.0
    keys[:, THETA] = np.arctan(slopes)
    return keys


def _segment_errors(keys: FloatArray, t: FloatArray, target: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Absolute error at ``t``, and each segment's worst error."""
    err = np.abs(Channel(0.0, keys).evaluate(t)[0] - target)
    seg = np.clip(np.searchsorted(keys[:, T], t, side="right") - 1, 0, len(keys) - 2)
    worst = np.zeros(len(keys) - 1)
    np.maximum.at(worst, seg, err)
    return err, worst


def reduce_channel(channel: Channel, tolerance: float) -> tuple[Channel, float]:
    """``channel`` with few keys within ``tolerance`` (its value unit) at every checked time, and the
    worst error it has there."""
    keys = channel.keys
    if len(keys) <= 2:
        return channel, 0.0
    t = check_times(keys)
    target = channel.evaluate(t)[0]
    slope_at = channel.evaluate(keys[:, T])[1]
    # the kept keys are original keys: their values lie on the original curve
    kept = np.array([0, len(keys) - 1])
    for _ in range(_MAX_ROUNDS):
        fit = _build(keys[kept, T], keys[kept, V], slope_at[kept])
        err, worst = _segment_errors(fit, t, target)
        bad = np.nonzero(worst > tolerance)[0]
        if not len(bad):
            break
        new: list[int] = []
        for s in bad:
            lo, hi = kept[s], kept[s + 1]
            if hi - lo < 2:
                continue  # adjacent original keys: nothing to add (the error lies between them)
            inside = (t > keys[lo, T]) & (t < keys[hi, T])
            worst_t = t[inside][np.argmax(err[inside])]
            k = int(np.clip(np.searchsorted(keys[:, T], worst_t), lo + 1, hi - 1))
            new.append(k)
        if not new:
            break
        kept = np.unique(np.concatenate([kept, new]))
    return Channel(channel.value, fit), float(err.max())


def reduce_keys_report(scene: Scene, tolerance_deg: float) -> tuple[Scene, ReductionReport]:
    """:func:`reduce_keys` and what it did."""
    if not (np.isfinite(tolerance_deg) and tolerance_deg > 0):
        raise ValueError(f"the key reduction tolerance must be positive degrees, got {tolerance_deg}")
    start = time.perf_counter()
    rot_tol = float(np.radians(tolerance_deg))
    pos_tol = rot_tol * scene.rig.size()
    worst_rot = worst_pos = 0.0
    before = after = 0

    def reduce(c: Channel, tol: float) -> tuple[Channel, float]:
        nonlocal before, after
        before += len(c.keys)
        out, err = reduce_channel(c, tol) if c.animated else (c, 0.0)
        after += len(out.keys)
        return out, err

    def reduce_xyz(channels: tuple[Channel, Channel, Channel], tol: float) -> tuple[Channels, float]:
        """The three channels of a joint's rotation or a position, refit; their worst error."""
        (x, ex), (y, ey), (z, ez) = (reduce(c, tol) for c in channels)
        return (x, y, z), max(ex, ey, ez)

    joints: list[Joint] = []
    for j in scene.rig.joints:
        rot, err = reduce_xyz(j.channels, rot_tol)
        worst_rot = max(worst_rot, err)
        translation = None
        if j.translation is not None:
            translation, err = reduce_xyz(j.translation, pos_tol)
            worst_pos = max(worst_pos, err)
        joints.append(replace(j, channels=rot, translation=translation))
    handles = []
    for h in scene.rig.ik_handles:
        moved, err = reduce_xyz(h.channels, pos_tol)
        worst_pos = max(worst_pos, err)
        handles.append(replace(h, channels=moved))
    rig = Rig(tuple(joints), tuple(handles))
    report = ReductionReport(
        keys_before=before,
        keys_after=after,
        worst_rotation_deg=float(np.degrees(worst_rot)),
        worst_position=worst_pos,
        position_tolerance=pos_tol,
        seconds=time.perf_counter() - start,
    )
    return replace(scene, rig=rig), report


def reduce_keys(scene: Scene, tolerance_deg: float) -> Scene:
    """``scene`` with every animated channel refit to few keys, each frame within ``tolerance_deg``
    degrees of the original (positions: see the module's note)."""
    return reduce_keys_report(scene, tolerance_deg)[0]


DENSE_FRACTION = 0.8  # keys on at least this share of the frames: baked or captured motion
DENSE_MIN_KEYS = 12


def dense_curves(scene: Scene) -> int:
    """How many joint curves carry a key on (nearly) every frame of the scene's range."""
    frames = max(scene.max_frame - scene.min_frame, 0.0) + 1.0
    return sum(
        1
        for j in scene.rig.joints
        for c in j.channels
        if len(c.keys) >= max(DENSE_MIN_KEYS, DENSE_FRACTION * frames)
    )


def reduction_hint(scene: Scene) -> str | None:
    """What the editor tells the animator when an import is baked or captured motion (None otherwise)."""
    dense = dense_curves(scene)
    if not dense:
        return None
    return (
        f"{dense} curves have a key on nearly every frame (baked or captured motion): the optimizer can only "
        "change what happens between keys. Edit > Reduce keys fits few keys within a tolerance."
    )
