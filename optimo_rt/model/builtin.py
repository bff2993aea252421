"""Scenes embedded in the package, named ``builtin:NAME``: the paper's three scenarios, and two that
need the ground (issue 19): a jump and a walk.

- ``waving``: a stick figure waves its left arm (FK spine, shoulders, elbows; 26 keys, 66 parameters).
- ``conductor``: the left arm on an IK handle beats time, keys on the beats and between them.
- ``fox-tail``: a 3-joint FK tail swings right, left and back to rest.
- ``skirt``: many bones to tweak (the animators' wish): a twirl with an 8-panel skirt, 325 parameters.
- ``jump``: the stick figure, free, jumps forward off both feet; as keyed its flight floats (far too
  slow for gravity), which the take-off and landing tangents can mend.
- ``walk``: the stick figure, free, walks one stride (a cycle); as blocked its planted feet slide.
  Both: contacts at the foot boxes' ground-side corners, scheduled at the keys' gait events.

Units: metres, Y up, radians, 24 frames per second. Keys are the animator's blocking pass
(flat or spline tangents), which the optimizer then improves.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from optimo_rt.model.character import capsule_radius
from optimo_rt.model.contacts import ContactInterval, Contacts, default_contact_points
from optimo_rt.model.curves import THETA, Channel, auto_tangents
from optimo_rt.model.rig import IKHandle, Joint, Rig
from optimo_rt.model.scene import Scene, Settings

KeySpec = Mapping[str, tuple[Sequence[float], Sequence[float]]]  # channel -> (times, values)


class _RigBuilder:
    """Joints keyed with one tangent mode (:func:`auto_tangents`); ``cyclic``: a cycle's first and last
    keys (the same pose, a position a stride on) get one slope, the spline's across the seam."""

    def __init__(self, tangents: str, cyclic: bool = False) -> None:
        self.joints: list[Joint] = []
        self.tangents = tangents
        self.cyclic = cyclic

    def channel(self, spec: tuple[Sequence[float], Sequence[float]] | float) -> Channel:
        if isinstance(spec, (int, float)):
            return Channel(float(spec))
        times, values = list(spec[0]), list(spec[1])
        keys = auto_tangents(times, values, self.tangents)
        if self.cyclic and len(times) > 2:
            rise = values[1] - values[-2] + (values[-1] - values[0])
            keys[[0, -1], THETA] = math.atan(rise / (times[1] - times[0] + times[-1] - times[-2]))
        return Channel(0.0, keys)

    def add(
        self,
        name: str,
        parent: str | None,
        offset: tuple[float, float, float],
        rot_x: tuple[Sequence[float], Sequence[float]] | float = 0.0,
        rot_y: tuple[Sequence[float], Sequence[float]] | float = 0.0,
        rot_z: tuple[Sequence[float], Sequence[float]] | float = 0.0,
    ) -> None:
        p = -1 if parent is None else [j.name for j in self.joints].index(parent)
        chans = (self.channel(rot_x), self.channel(rot_y), self.channel(rot_z))
        self.joints.append(Joint(name, p, offset, chans))



def _stick_figure(
    b: _RigBuilder, arms: Mapping[str, dict[str, tuple[Sequence[float], Sequence[float]] | float]]
) -> None:
    """A stick figure with its pelvis (``root``) at its offset; ``arms`` gives channels per joint name."""

    def ch(name: str) -> dict[str, tuple[Sequence[float], Sequence[float]] | float]:
        return dict(arms.get(name, {}))

    b.add("root", None, (0.0, 1.0, 0.0), **ch("root"))
    b.add("spine", "root", (0.0, 0.15, 0.0), **ch("spine"))
    b.add("neck", "spine", (0.0, 0.5, 0.0), **ch("neck"))
    b.add("head", "neck", (0.0, 0.25, 0.0))
    for side, sx in (("left", 1.0), ("right", -1.0)):
        b.add(f"{side}_shoulder", "spine", (0.2 * sx, 0.45, 0.0), **ch(f"{side}_shoulder"))
        b.add(f"{side}_elbow", f"{side}_shoulder", (0.3 * sx, 0.0, 0.0), **ch(f"{side}_elbow"))
        b.add(f"{side}_hand", f"{side}_elbow", (0.3 * sx, 0.0, 0.0))
    for side, sx in (("left", 1.0), ("right", -1.0)):
        b.add(f"{side}_hip", "root", (0.12 * sx, -0.05, 0.0), **ch(f"{side}_hip"))
        b.add(f"{side}_knee", f"{side}_hip", (0.0, -0.45, 0.02), **ch(f"{side}_knee"))
        b.add(f"{side}_ankle", f"{side}_knee", (0.0, -0.45, -0.02), **ch(f"{side}_ankle"))
        b.add(f"{side}_toe", f"{side}_ankle", (0.0, -0.05, 0.12))


def waving() -> Scene:
    b = _RigBuilder("flat")
    _stick_figure(
        b,
        {
            "spine": {"rot_z": ([1, 12, 36, 48], [0.0, -0.12, -0.12, 0.0])},
            "left_shoulder": {
                "rot_y": ([1, 12, 48], [0.0, 0.3, 0.0]),
                "rot_z": ([1, 12, 36, 48], [-1.3, 1.1, 1.1, -1.3]),
            },
            "left_elbow": {"rot_z": ([1, 12, 18, 24, 30, 36, 48], [0.1, 0.4, 1.1, 0.4, 1.1, 0.4, 0.1])},
            "right_shoulder": {"rot_z": ([1, 12, 36, 48], [1.3, 1.1, 1.1, 1.3])},
            "right_elbow": {"rot_z": ([1, 12, 36, 48], [0.0, -0.3, -0.3, 0.0])},
        },
    )
    return Scene(Rig(tuple(b.joints)), 1.0, 48.0, 24.0, name="waving")


def conductor() -> Scene:
    b = _RigBuilder("spline")
    _stick_figure(
        b,
        {
            "spine": {"rot_x": 0.05},
            "right_shoulder": {"rot_z": 1.3},
            "left_shoulder": {"rot_z": -0.3},
            "left_elbow": {"rot_y": -0.6},
        },
    )
    beats = [1, 7, 13, 19, 25, 31]  # on the beat at 7, 19, 31; between the beats at 1, 13, 25
    target = IKHandle(
        "left_arm_ik",
        "left_shoulder",
        "left_hand",
        (
            b.channel((beats, [0.42, 0.36, 0.52, 0.34, 0.5, 0.4])),
            b.channel((beats, [1.6, 1.3, 1.62, 1.28, 1.58, 1.3])),
            b.channel((beats, [0.32, 0.36, 0.3, 0.38, 0.3, 0.36])),
        ),
    )
    return Scene(Rig(tuple(b.joints), (target,)), 1.0, 36.0, 24.0, name="conductor")


def fox_tail() -> Scene:
    b = _RigBuilder("spline")

    # rest, right, left, rest; each joint keyed a frame after its parent, as in OptiMo's fox scene
    def times(k: int) -> list[float]:
        return [1, 12 + k, 24 + k, 36]

    b.add("tail_01", None, (0.0, 0.5, -0.25), rot_x=0.3, rot_y=(times(0), [0.0, 0.6, -0.6, 0.0]))
    b.add("tail_02", "tail_01", (0.0, 0.0, -0.25), rot_x=-0.1, rot_y=(times(1), [0.0, 0.35, -0.35, 0.0]))
    b.add("tail_03", "tail_02", (0.0, 0.0, -0.22), rot_x=-0.1, rot_y=(times(2), [0.0, 0.25, -0.25, 0.0]))
    b.add("tail_tip", "tail_03", (0.0, 0.0, -0.2))
    return Scene(Rig(tuple(b.joints)), 1.0, 36.0, 24.0, name="fox-tail")


def skirt(panels: int = 8, segments: int = 3) -> Scene:
    """A twirl: the hips turn one way and back while a skirt of ``panels`` chains of ``segments`` bones
    flares out and settles, keyed by hand on every bone (325 tangent parameters with the defaults)."""
    import math

    b = _RigBuilder("linear")
    times = [1, 12, 24, 36, 48]
    b.add("hips", None, (0.0, 1.0, 0.0), rot_y=(times, [0.0, 1.2, 2.2, 1.2, 0.0]))
    for k in range(panels):
        phi = 2.0 * math.pi * (k + 0.5) / panels  # never a quarter turn: no gimbal lock at the waist
        # a fixed joint at the waist turns the panel's frame outwards: its z axis runs along the waist,
        # so rot_z of the bones below swings the panel out (flare) and back
        b.add(f"skirt{k}_0", "hips", (0.15 * math.cos(phi), -0.05, -0.15 * math.sin(phi)), rot_y=phi)
        parent = f"skirt{k}_0"
        for s in range(1, segments + 1):
            lag = 0.15 * (s - 1)  # lower bones flare a little more and a little later
            flare = [0.0, 0.35 + lag, 0.6 + lag, 0.3 + lag / 2, 0.0]
            keyed = [1, 12 + s, 24 + s, 36 + s, 48]
            b.add(f"skirt{k}_{s}", parent, (0.0, -0.12, 0.0), rot_z=(keyed, flare))
            parent = f"skirt{k}_{s}"
        b.add(f"skirt{k}_tip", parent, (0.0, -0.12, 0.0))
    return Scene(Rig(tuple(b.joints)), 1.0, 48.0, 24.0, name="skirt")


# The stick figure's legs in its side view, the (y, z) plane, as complex numbers y + i z: a rotation
# about x by a multiplies by exp(i a). Offsets as _stick_figure gives them.
_HIP = complex(-0.05, 0.0)  # the hip below the pelvis
_THIGH = complex(-0.45, 0.02)
_SHIN = complex(-0.45, -0.02)
_FOOT = complex(-0.05, 0.12)  # ankle to toe
_FLAT = math.pi / 2 - cmath.phase(_FOOT)  # the foot's angle flat on the ground, toe forward


@dataclass(frozen=True)
class _Foot:
    """Where a foot is in a key pose: ``z`` (forward, m) of its toe-end sole corners; ``pitch`` (rad)
    turns it toes down about those corners (> 0, heel off) or toes up about its heel corners (< 0, on
    the heel), the corner it turns about ``lift`` (m) above the ground."""

    z: float
    pitch: float = 0.0
    lift: float = 0.0


def _sole() -> float:
    """How far below the foot bone the sole is: where the drawn foot (the generated character's
    capsule) touches the ground, so that the keyed feet stand on it as drawn; the contact points lie
    there too (the bone's box, of which they are the corners by default, is wider: 10 cm)."""
    b = _RigBuilder("flat")
    _stick_figure(b, {})
    return capsule_radius(abs(_FOOT), Rig(tuple(b.joints)).size())


_SOLE = _sole()


def _leg_angles(pelvis: complex, foot: _Foot) -> tuple[float, float, float]:
    """rot_x of the hip, knee and ankle (rad) that put ``foot`` where it says under a pelvis at
    ``pelvis`` (height + i forward, not turned): the two-bone chain solved in the side view."""
    unit = _FOOT / abs(_FOOT)
    angle = _FLAT + foot.pitch
    corner = _FOOT + _SOLE * unit * 1j if foot.pitch >= 0 else _SOLE * unit * 1j  # in the ankle's frame
    pivot = complex(foot.lift, foot.z if foot.pitch >= 0 else foot.z - abs(_FOOT))
    ankle = pivot - cmath.exp(1j * angle) * corner
    reach = ankle - (pelvis + _HIP)
    c = _THIGH.conjugate() * _SHIN
    cos_bend = (abs(reach) ** 2 - abs(_THIGH) ** 2 - abs(_SHIN) ** 2) / (2.0 * abs(c))
    knee = math.acos(min(max(cos_bend, -1.0), 1.0)) - cmath.phase(c)  # > 0: the shin folds back
    hip = cmath.phase(reach / (_THIGH + cmath.exp(1j * knee) * _SHIN))  # near 0 standing: no wrap
    return hip, knee, angle - hip - knee


@dataclass(frozen=True)
class _Body:
    """A key pose of a figure's body: the pelvis (height + i forward, m), the spine's lean forward and
    the arms' swing forward (rad); ``climb``: the pelvis's upward speed there (m/s), where the animator
    set the tangent by hand (None: the spline's)."""

    pelvis: complex
    lean: float = 0.0
    swing: tuple[float, float] = (0.0, 0.0)  # left, right
    climb: float | None = None


FootKeys = Sequence[tuple[float, _Foot]]  # (frame, where the foot is)
# When a foot's corners are on the ground: "heel" and "toe" -> intervals (first frame, last frame)
FootContacts = Mapping[str, Sequence[tuple[float, float]]]


def _on_legs(
    name: str,
    frames: Sequence[float],
    body: Sequence[_Body],
    feet: tuple[FootKeys, FootKeys],
    on_ground: tuple[FootContacts, FootContacts],
    cyclic: bool = False,
) -> Scene:
    """A stick figure with a free root, its body keyed at ``body`` (frames ``frames``, the clip's
    range), each leg (left, right) at its own key frames with the foot where ``feet`` says (its hip,
    knee and ankle solved under the pelvis as its curves put it then); spline tangents, the blocking
    pass (``cyclic``: a cycle's, :class:`_RigBuilder`). Its contacts: the foot boxes' ground-side
    corners, on the ground when ``on_ground`` says (the animator's schedule: the keys' own events,
    where detection from a blocked motion that slides and rolls would be off by a frame or two)."""
    fps = 24.0
    b = _RigBuilder("spline", cyclic)
    height = b.channel((frames, [p.pelvis.real for p in body]))
    keys = height.keys.copy()
    for k, p in enumerate(body):
        if p.climb is not None:
            keys[k, THETA] = math.atan(p.climb / fps)  # m per frame
    height = Channel(0.0, keys)
    forward = b.channel((frames, [p.pelvis.imag for p in body]))
    channels: dict[str, dict[str, tuple[Sequence[float], Sequence[float]] | float]] = {
        "spine": {"rot_x": (frames, [p.lean for p in body])},
        "neck": {"rot_x": (frames, [-0.5 * p.lean for p in body])},
    }
    for k, side in enumerate(("left", "right")):
        sign = 1.0 if side == "left" else -1.0  # the arms hang down, mirrored; rot_y swings them
        swing = [-sign * p.swing[k] for p in body]
        channels[f"{side}_shoulder"] = {"rot_z": -1.3 * sign, "rot_y": (frames, swing)}
        channels[f"{side}_elbow"] = {"rot_z": -0.2 * sign}
        at = [t for t, _ in feet[k]]
        pelvis = [complex(height.evaluate(t)[0][0], forward.evaluate(t)[0][0]) for t in at]
        angles = [_leg_angles(p, foot) for p, (_, foot) in zip(pelvis, feet[k], strict=True)]
        for joint, n in (("hip", 0), ("knee", 1), ("ankle", 2)):
            channels[f"{side}_{joint}"] = {"rot_x": (at, [a[n] for a in angles])}
    _stick_figure(b, channels)
    b.joints[0] = replace(b.joints[0], translation=(Channel(0.0), height, forward))
    span = float(frames[0]), float(frames[-1])
    scene = Scene(Rig(tuple(b.joints)), span[0], span[1], fps, Settings(root="free"), name=name)
    points = default_contact_points(scene, depth=_SOLE)
    schedule = []
    for point in points:  # named "left_ankle:heel-right" ...
        joint, corner = point.name.split(":")
        leg = ("left", "right").index(joint.split("_")[0])
        intervals = on_ground[leg][corner.split("-")[0]]
        schedule.append(tuple(ContactInterval(float(a), float(b)) for a, b in intervals))
    contacts = Contacts(points, tuple(schedule))
    return replace(scene, settings=replace(scene.settings, contacts=contacts))


def jump() -> Scene:
    """A standing jump forward: crouch (frame 10), take-off (16), half a second in the air, landing on
    the toes (28), the heels down (31), the knees taking the landing (37), standing (48). As blocked,
    the take-off and landing tangents send the body only 12 cm up in the half second: it floats, its
    arc far too slow for gravity. The keys allow a ballistic one (no key between take-off and
    landing): the take-off and landing tangents make it."""
    body = [
        _Body(complex(0.96, 0.0), 0.05, (0.1, 0.1)),
        _Body(complex(0.68, -0.08), 0.55, (-0.8, -0.8)),
        _Body(complex(1.05, 0.08), 0.1, (1.3, 1.3), climb=0.96),
        _Body(complex(1.05, 0.38), 0.1, (1.3, 1.3), climb=-0.96),
        _Body(complex(0.84, 0.30), 0.3, (0.6, 0.6)),
        _Body(complex(0.72, 0.26), 0.5, (0.2, 0.2)),
        _Body(complex(0.96, 0.30), 0.05, (0.1, 0.1)),
    ]
    back, ahead = _Foot(0.13), _Foot(0.43)
    foot = [(1.0, back), (5.0, back), (7.5, back), (10.0, back), (12.0, _Foot(0.13, 0.3)),
            (14.0, _Foot(0.13, 0.6)), (15.0, _Foot(0.13, 0.75)), (16.0, _Foot(0.13, 0.9)),
            (28.0, _Foot(0.43, 0.6)), (28.75, _Foot(0.43, 0.45)), (29.5, _Foot(0.43, 0.3)),
            (30.25, _Foot(0.43, 0.15)), (31.0, ahead), (34.0, ahead),
            (37.0, ahead), (40.0, ahead), (43.0, ahead), (48.0, ahead)]  # fmt: skip
    both = {"heel": [(1, 10), (31, 48)], "toe": [(1, 16), (28, 48)]}
    return _on_legs("jump", [1, 10, 16, 28, 31, 37, 48], body, (foot, foot), (both, both))


STRIDE = 1.2  # m: the walk's two steps
STRIDE_FRAMES = 30  # a stride in 1.25 s: 0.96 m/s


# A walking foot through a stride from its heel strike: (phase, forward of where it is planted (m),
# pitch (rad, toes down), lift (m)); on the heel, flat (0.1), heel off (0.4), toe off (0.6), swinging a
# stride forward to the next heel strike. Between these, linear.
_GAIT = (
    (0.0, 0.0, -0.25, 0.0),
    (0.1, 0.0, 0.0, 0.0),
    (0.4, 0.0, 0.0, 0.0),
    (0.6, 0.0, 0.7, 0.0),
    (0.7, 0.3, 0.5, 0.06),
    (0.8, 0.62, 0.0, 0.07),
    (0.9, 1.0, -0.2, 0.03),
    (1.0, STRIDE, -0.25, 0.0),
)


def _step(phase: float, planted: float) -> _Foot:
    """Where a walking foot is ``phase`` (0 to 1) of a stride after its heel strikes, its toe corners
    planted at ``planted`` (m forward) until it leaves (:data:`_GAIT`)."""
    at, ahead, pitch, lift = (list(column) for column in zip(*_GAIT, strict=True))
    return _Foot(
        planted + float(np.interp(phase, at, ahead)), float(np.interp(phase, at, pitch)),
        float(np.interp(phase, at, lift)),
    )  # fmt: skip


def walk() -> Scene:
    """One stride of a walk at 0.96 m/s, a cycle (the last pose is the first a stride on): the right
    heel strikes at frame 1, the left at 16, the right again at 31; the pelvis bobs 3 cm, lowest with
    both feet down, the arms swing against the legs. The legs are keyed at the gait's events (heel
    strike, foot flat, mid-stance, heel off, toe off, swing); between them, as blocked, the planted
    feet slide and roll a little."""
    phases = [0.0, 0.05, 0.1, 0.25, 0.4, 0.5, 0.55, 0.6, 0.7, 0.8, 0.9, 1.0]
    frames = [1.0 + STRIDE_FRAMES * p for p in phases]
    right_planted = 0.38  # its heel a quarter metre ahead of the pelvis as it strikes
    right = [(f, _step(p, right_planted)) for f, p in zip(frames, phases, strict=True)]
    # the left is half a stride behind: finishing the step planted a stride back, then striking a step
    # ahead of the right at 0.5
    left_planted = right_planted + STRIDE / 2
    left = [(f, _step(p + 0.5, left_planted - STRIDE) if p < 0.5 else _step(p - 0.5, left_planted))
            for f, p in zip(frames, phases, strict=True)]  # fmt: skip
    quarter = [0.0, 0.25, 0.5, 0.75, 1.0]
    swing = {0.0: (0.3, -0.3), 0.5: (-0.3, 0.3), 1.0: (0.3, -0.3)}  # the left arm forward with the right leg
    body = [_Body(complex(0.94 if p in (0.25, 0.75) else 0.91, STRIDE * p), 0.06, swing.get(p, (0.0, 0.0)))
            for p in quarter]  # fmt: skip
    # heels from their strike to heel off, toes from foot flat to toe off (frames of _GAIT's phases)
    on_ground = ({"heel": [(16, 28)], "toe": [(1, 4), (19, 31)]}, {"heel": [(1, 13)], "toe": [(4, 19)]})
    key_frames = [1.0 + STRIDE_FRAMES * p for p in quarter]
    return _on_legs("walk", key_frames, body, (left, right), on_ground, cyclic=True)


BUILTIN: dict[str, Callable[[], Scene]] = {
    "waving": waving,
    "conductor": conductor,
    "fox-tail": fox_tail,
    "skirt": skirt,
    "jump": jump,
    "walk": walk,
}
DEFAULT = "waving"
