"""Joint limits: the range each rotation channel of a joint may take, and where that range comes from.

A joint's own limits (``Joint.limits``: from a scene file, or set by the animator) come first. A joint
without them takes one from a table of anatomical ranges by its name (elbow, knee, shoulder, hip, spine,
neck, wrist, ankle ...), and every channel still without one takes its keyed extent widened by a margin:
the key values' span plus ``max(20 deg, half that span)`` on each side. A limit the original motion
already breaks widens to include it (with a warning naming the channel and the frame): the optimizer
never has to pull the animator's own motion back inside.

The optimizer keeps every channel inside its joint limit and, as the animator's intent, inside its keyed
extent and margin too (``Settings.keep_keyed_extent``): a curve may bow away from its keys by the margin
to carry the motion, never turn into another motion. Both are on by default; either can be switched off.

The anatomical table (:data:`ANATOMY`) is read from the joint ranges of DeepMind's dm_control humanoid on
the CMU motion-capture skeleton (``humanoid_CMU.xml``, Apache-2.0, whose ranges are the CMU ASF
skeleton's limits), in degrees, per body part:

=========  ============================================  ===========================================
part       that model's ranges (deg)                     used here
=========  ============================================  ===========================================
elbow      radius rx -10..170                            one-sided hinge: 170 flexion, 10 extension
knee       tibia rx 1..170                               one-sided hinge: 170 flexion, 1 extension
hip        femur rz -60..70, ry -70..70, rx -160..20     +-160 per axis
shoulder   humerus rz -90..90, ry -90..90, rx -60..90    +-90 per axis
clavicle   clavicle rz 0..20, ry -20..10                 +-20 per axis
spine      lowerback/upperback/thorax +-30, rx -20..45   +-45 per axis
neck/head  lowerneck/upperneck/head +-30, rx -20..45     +-45 per axis
wrist      hand rz -45..45, rx -90..90                   +-90 per axis
ankle      foot rz -70..20, rx -45..90                   +-90 per axis
toes       toes rx -90..20                               +-90 per axis
fingers    fingers rx 0..90, thumb rz -45..45, rx 0..90  +-90 per axis
=========  ============================================  ===========================================

A rig's Euler axes are its own (which axis is flexion differs from rig to rig), so the table is applied
in the two ways that need no axis convention: a one-sided hinge (elbow, knee) bends on the channel its
keys move most, towards the side they move to, from ``-extension`` to ``flexion`` about zero; its other
two channels keep their keyed extent. A ball joint's channels each stay within the largest range of its
part. Either way no channel can turn a whole half turn through the body.

Pure numpy; any thread may call it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace

import numpy as np

from optimo_rt.model.curves import FloatArray, V
from optimo_rt.model.rig import NO_LIMITS, ROTATION_CHANNELS, Joint, JointLimit, Limits3, Rig

KEYED_MARGIN = np.radians(20.0)  # the least margin around a channel's keyed extent
WIDEN_SLACK = np.radians(0.5)  # a limit widened to the original motion keeps this much room beyond it
SAMPLES_PER_FRAME = 8  # the original motion's extent is read at this density (and at every key)

# sources, in the order they are taken
SOURCE_SCENE = "scene"  # the joint's own limits: from the file, or set by the animator
SOURCE_ANATOMY = "anatomy"  # the anatomical table, by the joint's name
SOURCE_KEYED = "keyed"  # the channel's keyed extent and a margin


@dataclass(frozen=True)
class Hinge:
    """A one-sided hinge: ``flexion`` degrees to the side the keys go, ``extension`` degrees back."""

    flexion: float
    extension: float


@dataclass(frozen=True)
class Ball:
    """Every channel within +-``reach`` degrees."""

    reach: float


@dataclass(frozen=True)
class Part:
    name: str
    pattern: str  # a regular expression on the joint's name, lower case, letters only
    limit: Hinge | Ball


# Checked in order: the first part whose pattern matches a joint's name gives its limits ("forearm"
# before "arm", "upleg" before "leg").
ANATOMY: tuple[Part, ...] = (
    Part("elbow", r"elbow|forearm|lowerarm|radius|ulna", Hinge(170.0, 10.0)),
    Part("fingers", r"finger|thumb|index|middle|ring|pinky|digit", Ball(90.0)),
    Part("wrist", r"wrist|hand", Ball(90.0)),
    Part("clavicle", r"clavicle|collar", Ball(20.0)),
    Part("shoulder", r"shoulder|humerus|upperarm|arm", Ball(90.0)),
    Part("hip", r"upleg|upperleg|thigh|femur|hip(?!s)", Ball(160.0)),
    Part("knee", r"knee|shin|tibia|calf|lowerleg|leg", Hinge(170.0, 1.0)),
    Part("toes", r"toe", Ball(90.0)),
    Part("ankle", r"ankle|foot", Ball(90.0)),
    Part("neck", r"neck|head", Ball(45.0)),
    Part("spine", r"spine|back|chest|thorax|torso|abdomen|waist", Ball(45.0)),
)


def anatomical_part(name: str) -> Part | None:
    """The anatomical table's part for a joint name (None: no part matches)."""
    letters = re.sub(r"[^a-z]", "", name.lower())
    for part in ANATOMY:
        if re.search(part.pattern, letters):
            return part
    return None


@dataclass(frozen=True)
class ChannelLimit:
    """The limit in force on one rotation channel, and why."""

    joint: str
    axis: int
    lo: float  # radians
    hi: float
    source: str  # SOURCE_SCENE, SOURCE_ANATOMY or SOURCE_KEYED
    detail: str  # the part of the anatomical table, or "" (see ``describe``)
    widened: bool = False  # the original motion broke the limit: widened to include it
    keyed_lo: float = -np.inf  # the keyed extent and its margin (widened likewise)
    keyed_hi: float = np.inf

    @property
    def label(self) -> str:
        return f"{self.joint}.{ROTATION_CHANNELS[self.axis]}"

    @property
    def origin(self) -> str:
        """Where the limit comes from, in the animator's words."""
        return {
            SOURCE_SCENE: "limit set in the scene",
            SOURCE_ANATOMY: f"anatomical limit of the {self.detail}",
            SOURCE_KEYED: "keyed extent + margin",
        }[self.source]

    def describe(self) -> str:
        widened = ", widened to the original motion" if self.widened else ""
        return f"{np.degrees(self.lo):.1f} .. {np.degrees(self.hi):.1f} deg ({self.origin}{widened})"


@dataclass(frozen=True)
class ResolvedLimits:
    """Every joint's limits, (J, 3) radians (``-inf``/``inf`` where a joint has none: the root), with
    their sources, and the warnings of limits the original motion breaks."""

    lo: FloatArray
    hi: FloatArray
    channels: tuple[ChannelLimit, ...]
    warnings: tuple[str, ...]

    def of(self, joint: str, axis: int) -> ChannelLimit | None:
        for c in self.channels:
            if c.joint == joint and c.axis == axis:
                return c
        return None


def keyed_extent(values: FloatArray) -> tuple[float, float]:
    """A channel's keyed extent widened by its margin: ``max(20 deg, half the span)`` on each side."""
    lo, hi = float(values.min()), float(values.max())
    margin = max(float(KEYED_MARGIN), 0.5 * (hi - lo))
    return lo - margin, hi + margin


def _key_values(rig: Rig, j: int, axis: int) -> FloatArray:
    c = rig.joints[j].channels[axis]
    return np.asarray(c.keys[:, V]) if c.animated else np.array([c.value])


def _anatomical(part: Part, rig: Rig, j: int) -> Limits3 | None:
    """A joint's limits by the table (None on every channel the part leaves to the keyed extent)."""
    limit = part.limit
    if isinstance(limit, Ball):
        r = float(np.radians(limit.reach))
        return (JointLimit(-r, r), JointLimit(-r, r), JointLimit(-r, r))
    spans = [float(np.ptp(_key_values(rig, j, a))) for a in range(3)]
    axis = int(np.argmax(spans))
    if spans[axis] <= 0.0:
        return None  # a hinge that never moves in the keys: which channel bends is unknown
    values = _key_values(rig, j, axis)
    side = 1.0 if float(np.mean(values)) >= 0.0 else -1.0
    flex, ext = float(np.radians(limit.flexion)), float(np.radians(limit.extension))
    lo, hi = sorted((-side * ext, side * flex))
    out: list[JointLimit | None] = [None, None, None]
    out[axis] = JointLimit(lo, hi)
    return (out[0], out[1], out[2])


def sample_times(lo: float, hi: float, keys_t: FloatArray) -> FloatArray:
    """Where a channel's extent is read: ``SAMPLES_PER_FRAME`` per frame over [lo, hi] and every key
    inside it, sorted (the limits here and the plausibility report read the same times)."""
    grid = np.linspace(lo, hi, max(int(np.ceil((hi - lo) * SAMPLES_PER_FRAME)) + 1, 2))
    return np.unique(np.concatenate([grid, keys_t[(keys_t >= lo) & (keys_t <= hi)]]))


def _reached(rig: Rig, j: int, axis: int, lo: float, hi: float) -> tuple[float, float, float, float]:
    """The original motion's (min, frame of min, max, frame of max) on a channel over [lo, hi] frames."""
    c = rig.joints[j].channels[axis]
    if not c.animated:
        return c.value, lo, c.value, lo
    t = sample_times(lo, hi, np.asarray(c.keys[:, 0]))
    v = c.evaluate(t)[0]
    a, b = int(np.argmin(v)), int(np.argmax(v))
    return float(v[a]), float(t[a]), float(v[b]), float(t[b])


def _widened(
    label: str,
    what: str,
    low: float,
    high: float,
    reach: tuple[float, float, float, float],
    warnings: list[str],
) -> tuple[float, float, bool]:
    """``[low, high]`` widened to the original motion's reach (min, frame, max, frame), with a warning."""
    reach_lo, at_lo, reach_hi, at_hi = reach
    widened = False
    for side, broken, value, frame in (("below", reach_lo < low, reach_lo, at_lo),
                                       ("above", reach_hi > high, reach_hi, at_hi)):  # fmt: skip
        if broken:
            bound = low if side == "below" else high
            warnings.append(
                f"{label}: the original motion reaches {np.degrees(value):.1f} deg at frame {frame:.4g}, "
                f"{side} {what} {np.degrees(bound):.1f} deg: the limit is widened to include it"
            )
            widened = True
    if reach_lo < low:
        low = reach_lo - WIDEN_SLACK
    if reach_hi > high:
        high = reach_hi + WIDEN_SLACK
    return low, high, widened


def resolve_limits(
    rig: Rig, min_frame: float, max_frame: float, joint_limits: bool = True, keep_keyed: bool = True
) -> ResolvedLimits:
    """The limits in force on every rotation channel of ``rig`` (see the module's docstring), each
    widened to include ``rig``'s own motion over [min_frame, max_frame] (the optimizer's start).

    The arrays ``lo``/``hi`` are what the optimizer keeps to: with ``joint_limits`` the joint limit and,
    with ``keep_keyed``, the keyed extent and its margin (the animator's intent: a curve may move away
    from its keys by the margin, never further). The keyed extents read ``rig``'s key values, which the
    optimizer never changes. The root joint has no limits (it turns the whole character)."""
    n = len(rig.joints)
    lo, hi = np.full((n, 3), -np.inf), np.full((n, 3), np.inf)
    channels: list[ChannelLimit] = []
    warnings: list[str] = []
    for j, joint in enumerate(rig.joints):
        if joint.parent < 0:
            continue
        own: Limits3 = joint.limits if joint.limits is not None else NO_LIMITS
        part = anatomical_part(joint.name)
        table = _anatomical(part, rig, j) if part is not None else None
        for axis in range(3):
            label = f"{joint.name}.{ROTATION_CHANNELS[axis]}"
            reach = _reached(rig, j, axis, min_frame, max_frame)
            keyed = keyed_extent(_key_values(rig, j, axis))
            key_lo, key_hi, key_widened = _widened(
                label, "its keyed extent and margin", *keyed, reach, warnings
            )
            limit, source, detail = own[axis], SOURCE_SCENE, ""
            if limit is None and table is not None and table[axis] is not None:
                limit, source, detail = table[axis], SOURCE_ANATOMY, part.name if part else ""
            if limit is None:
                low, high, widened, source = key_lo, key_hi, key_widened, SOURCE_KEYED
            else:
                what = "its limit" if source == SOURCE_SCENE else f"its anatomical limit ({detail})"
                low, high, widened = _widened(label, what, limit.lo, limit.hi, reach, warnings)
            lo[j, axis] = max(low if joint_limits else -np.inf, key_lo if keep_keyed else -np.inf)
            hi[j, axis] = min(high if joint_limits else np.inf, key_hi if keep_keyed else np.inf)
            channels.append(
                ChannelLimit(joint.name, axis, low, high, source, detail, widened, key_lo, key_hi)
            )
    return ResolvedLimits(lo, hi, tuple(channels), tuple(warnings))


def with_joint_limit(joint: Joint, axis: int, limit: JointLimit | None) -> Joint:
    """``joint`` with its own limit on ``axis`` set (None: back to the table or the keyed extent)."""
    own = list(joint.limits if joint.limits is not None else NO_LIMITS)
    own[axis] = limit
    limits: Limits3 | None = None if all(x is None for x in own) else (own[0], own[1], own[2])
    return replace(joint, limits=limits)
