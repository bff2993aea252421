"""Ground contact (issue 19, item 3): contact points on a character, a ground plane, a friction
coefficient, and a contact schedule per point.

A :class:`ContactPoint` is a point fixed in a joint's frame (scene units): by default the ground-side
corners of the foot bones' boxes (:func:`default_contact_points`). A bone is the box of
:mod:`optimo_rt.model.rig` (``BONE_WIDTH_M`` square, along the child's offset, centred on it); its
square cross-section is turned about the bone so that one face looks at the ground in the rest pose
(the inertia of a square section is the same however it turns), and that face's four corners, at the
heel and toe ends of the bone, left and right, are the contact points.

The schedule says when each point may push on the ground: intervals of frames, detected once from the
motion as keyed (:func:`detect_schedule`: near the ground and nearly still, with hysteresis and a
minimum duration), then the animator's to edit; a run holds them fixed. The ground is the plane
``height = ground_height`` (scene units along the up vector, against gravity).

Pure data and numpy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.rig import BONE_WIDTH_M

if TYPE_CHECKING:
    from optimo_rt.model.scene import Scene

DEFAULT_FRICTION = 0.8
MAX_FRICTION = 10.0  # a friction coefficient above this is no surface a character stands on

# detect_schedule's thresholds, as fractions of the character's size (Rig.size, scene units): a point
# comes into contact when it is within NEAR of the ground and moves slower than STILL per second, and
# leaves it when it is more than LEAVE times either away (the hysteresis); contacts shorter than
# MIN_DURATION frames are dropped. Sampled SAMPLES_PER_FRAME times a frame.
NEAR = 0.01
STILL = 0.1
LEAVE = 1.5
MIN_DURATION = 2.0
SAMPLES_PER_FRAME = 4
GROUND_PERCENTILE = 5.0  # ground_under: the height this share of the contact points' samples lie below

FOOT_WORDS = ("toe", "foot", "ankle")  # a joint whose name holds one of these is (part of) a foot
PAW = 0.1  # of the character's size: a limb's end this near the feet's height is a foot too


@dataclass(frozen=True)
class ContactPoint:
    """A point fixed in ``joint``'s frame at ``offset`` (scene units) that may push on the ground."""

    name: str
    joint: str
    offset: tuple[float, float, float]


@dataclass(frozen=True)
class ContactInterval:
    """Frames ``start`` to ``end`` (inclusive, ``start < end``) in which a point touches the ground."""

    start: float
    end: float

    def holds(self, t: FloatArray) -> FloatArray:
        """1.0 at the frames ``t`` inside the interval, else 0.0."""
        return np.asarray(((t >= self.start) & (t <= self.end)).astype(np.float64))


@dataclass(frozen=True)
class Contacts:
    """A scene's contacts: ``points``, and per point (``schedule[k]`` for ``points[k]``) the intervals,
    in time order and apart, in which it touches the ground; the ground's height (scene units along
    the up vector) and the friction coefficient (Coulomb's: tangential force <= friction x normal)."""

    points: tuple[ContactPoint, ...] = ()
    schedule: tuple[tuple[ContactInterval, ...], ...] = ()
    ground_height: float = 0.0
    friction: float = DEFAULT_FRICTION

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", tuple(self.points))
        object.__setattr__(self, "schedule", tuple(tuple(s) for s in self.schedule))
        object.__setattr__(self, "ground_height", float(self.ground_height))
        object.__setattr__(self, "friction", float(self.friction))
        if len(self.schedule) not in (0, len(self.points)):
            raise ValueError(f"{len(self.points)} contact points, {len(self.schedule)} schedules")

    @property
    def intervals(self) -> tuple[tuple[ContactInterval, ...], ...]:
        """Each point's intervals (none for every point where no schedule is given)."""
        return self.schedule if self.schedule else tuple(() for _ in self.points)

    def active(self, t: FloatArray) -> FloatArray:
        """(T, P): 1.0 where point p touches the ground at frame t[i] by the schedule, else 0.0."""
        times = np.atleast_1d(np.asarray(t, dtype=np.float64))
        out = np.zeros((len(times), len(self.points)))
        for p, intervals in enumerate(self.intervals):
            for iv in intervals:
                out[:, p] = np.maximum(out[:, p], iv.holds(times))
        return out

    def break_frames(self) -> FloatArray:
        """Every interval's start and end, sorted, once each: the quadrature's break points."""
        edges = [x for s in self.intervals for iv in s for x in (iv.start, iv.end)]
        return np.unique(np.asarray(edges, dtype=np.float64))

    def with_schedule(self, schedule: tuple[tuple[ContactInterval, ...], ...]) -> Contacts:
        return Contacts(self.points, schedule, self.ground_height, self.friction)


def up_vector(gravity: tuple[float, float, float]) -> FloatArray:
    """The unit vector against gravity (+y without gravity)."""
    g = np.asarray(gravity, dtype=np.float64)
    norm = float(np.linalg.norm(g))
    return -g / norm if norm > 0.0 else np.array([0.0, 1.0, 0.0])


def schedule_problem(intervals: tuple[ContactInterval, ...]) -> str | None:
    """None for intervals with ``start < end``, in time order and apart; else what is wrong (the end of
    a one-line message: the caller names the file and the place)."""
    for k, iv in enumerate(intervals):
        if not (np.isfinite(iv.start) and np.isfinite(iv.end)):
            return f"interval {k}: frames must be finite numbers, got {iv.start:g} to {iv.end:g}"
        if not iv.start < iv.end:
            return f"interval {k}: its start ({iv.start:g}) must come before its end ({iv.end:g})"
        if k and not iv.start > intervals[k - 1].end:
            before = intervals[k - 1].end
            return f"interval {k} starts at frame {iv.start:g}, before interval {k - 1} ends ({before:g})"
    return None


def _first_pose(scene: Scene) -> FloatArray:
    """World transforms (J, 4, 4) of the pose at the clip's first frame: a character as it stands (a
    glTF rest pose may lie along any axis: the Fox's)."""
    from optimo_rt.model.pose import pose_angles, world_matrices  # pose reads the scene, which holds these

    t = np.array([scene.min_frame])
    return np.asarray(world_matrices(scene, pose_angles(scene, t), t)[0])


def foot_bones(scene: Scene) -> list[tuple[int, int]]:
    """(joint, child) of the bones that are feet: those of joints named for a toe, a foot or an ankle
    (the bones to its children; a leaf's, the bone from its parent to it), and the end bone of every
    other limb whose end is as low as they are at the clip's first frame, within ``PAW`` of the
    character's size (a quadruped's front paws: the Fox's "hands"); with no joint so named, the end
    bones of the lowest leaves then (within ``NEAR`` of the size)."""
    rig = scene.rig
    named = [i for i, j in enumerate(rig.joints) if any(w in j.name.lower() for w in FOOT_WORDS)]
    offsets = rig.offsets()
    out: list[tuple[int, int]] = []
    for i in named:
        kids = rig.children(i)
        pairs = [(i, k) for k in kids] if kids else [(rig.joints[i].parent, i)]
        out.extend(p for p in pairs if p[0] >= 0 and p not in out and np.linalg.norm(offsets[p[1]]) > 0)
    leaves = [i for i, j in enumerate(rig.joints) if j.parent >= 0 and not rig.children(i)]
    leaves = [i for i in leaves if np.linalg.norm(offsets[i]) > 0]
    if not leaves:
        return out
    height = _first_pose(scene)[:, :3, 3] @ up_vector(scene.settings.gravity)
    size = rig.size()
    if out:
        low, reach = min(float(height[k]) for _, k in out), PAW * size
    else:
        low, reach = min(float(height[i]) for i in leaves), NEAR * size
    feet = {k for _, k in out} | {j for j, _ in out}
    paws = [i for i in leaves if height[i] <= low + reach and i not in feet | {rig.joints[i].parent}]
    return out + [(rig.joints[i].parent, i) for i in paws]


def default_contact_points(scene: Scene, depth: float | None = None) -> tuple[ContactPoint, ...]:
    """The ground-side corners of the foot bones (:func:`foot_bones`): four per bone, at its heel and
    toe ends, left and right, in the bone's joint frame (scene units); named
    ``joint:heel-left`` ... ``joint:toe-right`` (with the child's name where a joint has several feet).
    A foot bone that continues another (a mocap ankle's bone, then its toe's) adds only its toe end's:
    its heel end is the other's toe end. ``depth``: how far below the bone its sole is (scene units;
    None: the box's half width, as wide as the corners lie either side)."""
    rig = scene.rig
    up = up_vector(scene.settings.gravity)
    half = 0.5 * BONE_WIDTH_M / scene.settings.meters_per_unit
    rot = _first_pose(scene)[:, :3, :3]
    bones = foot_bones(scene)
    owners = [j for j, _ in bones]
    out: list[ContactPoint] = []
    for joint, child in bones:
        along = np.asarray(rig.joints[child].offset, dtype=np.float64)
        axis = along / np.linalg.norm(along)
        down = rot[joint].T @ -up  # the ground's direction in the joint's frame as the clip begins
        across = down - (down @ axis) * axis
        if np.linalg.norm(across) < 1e-9:  # a bone standing upright: any direction across it
            across = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 0.0, 1.0])
        across = across / np.linalg.norm(across)
        left = np.cross(axis, across)  # forward x down: the foot's left
        base = rig.joints[joint].name + (f"/{rig.joints[child].name}" if owners.count(joint) > 1 else "")
        ends: tuple[tuple[FloatArray, str], ...] = ((np.zeros(3), "heel"), (along, "toe"))
        if (rig.joints[joint].parent, joint) in bones:
            ends = ends[1:]
        for end, where in ends:
            for side, sign in (("left", 1.0), ("right", -1.0)):
                p = end + (half if depth is None else depth) * across + sign * half * left
                out.append(ContactPoint(f"{base}:{where}-{side}", rig.joints[joint].name, _triple(p)))
    return tuple(out)


def _triple(p: FloatArray) -> tuple[float, float, float]:
    return (float(p[0]), float(p[1]), float(p[2]))


def point_positions(scene: Scene, points: tuple[ContactPoint, ...], times: FloatArray) -> FloatArray:
    """World positions (T, P, 3), scene units, of ``points`` at frames ``times`` (IK solved,
    translations played)."""
    from optimo_rt.model.pose import pose_angles, world_matrices  # pose reads the scene, which holds these

    t = np.atleast_1d(np.asarray(times, dtype=np.float64))
    world = world_matrices(scene, pose_angles(scene, t), t)
    index = [scene.rig.index(p.joint) for p in points]
    offsets = np.array([p.offset for p in points], dtype=np.float64).reshape(-1, 3)
    frames = world[:, index]  # (T, P, 4, 4)
    return np.asarray(np.einsum("tpij,pj->tpi", frames[..., :3, :3], offsets) + frames[..., :3, 3])


def ground_under(scene: Scene, points: tuple[ContactPoint, ...]) -> float:
    """Where the ground is for a motion whose file does not say (an imported clip): the height (scene
    units along the up vector) that ``GROUND_PERCENTILE`` % of the points' samples over the clip lie
    below: a foot that stands on the ground a good part of the time, not its deepest dip (motion
    capture's feet wobble through the floor)."""
    heights = point_positions(scene, points, _clip_samples(scene)) @ up_vector(scene.settings.gravity)
    return float(np.percentile(heights, GROUND_PERCENTILE))


def _clip_samples(scene: Scene) -> FloatArray:
    """``SAMPLES_PER_FRAME`` frames a frame over the clip."""
    count = max(round((scene.max_frame - scene.min_frame) * SAMPLES_PER_FRAME) + 1, 2)
    return np.linspace(scene.min_frame, scene.max_frame, count)


Schedule = tuple[tuple[ContactInterval, ...], ...]


def detect_schedule(scene: Scene, points: tuple[ContactPoint, ...]) -> Schedule:
    """Each point's contact intervals in the motion as keyed: it comes into contact where it is within
    ``NEAR`` of the character's size above the ground (``scene.settings.contacts.ground_height``) and
    moves slower than ``STILL`` sizes a second, leaves it where it is ``LEAVE`` times as high or as
    fast; contacts shorter than ``MIN_DURATION`` frames are dropped. Interval ends are the first and
    last samples in contact (``SAMPLES_PER_FRAME`` a frame over the clip)."""
    if not points:
        return ()
    t = _clip_samples(scene)
    pos = point_positions(scene, points, t)
    up = up_vector(scene.settings.gravity)
    height = pos @ up - scene.settings.contacts.ground_height  # (T, P)
    speed = np.linalg.norm(np.gradient(pos, t * scene.seconds_per_frame, axis=0), axis=2)
    size = scene.rig.size()
    near, still = NEAR * size, STILL * size
    out = []
    for p in range(len(points)):
        enter = (height[:, p] <= near) & (speed[:, p] <= still)
        stay = (height[:, p] <= LEAVE * near) & (speed[:, p] <= LEAVE * still)
        out.append(_intervals(t, enter, stay))
    return tuple(out)


def _intervals(
    t: FloatArray, enter: NDArray[np.bool_], stay: NDArray[np.bool_]
) -> tuple[ContactInterval, ...]:
    """The runs of samples in contact: one begins where ``enter`` holds and lasts while ``stay`` does."""
    runs: list[ContactInterval] = []
    on = False
    first = 0
    for i in range(len(t)):
        if not on and enter[i]:
            on, first = True, i
        elif on and not stay[i]:
            on = False
            runs.append(ContactInterval(float(t[first]), float(t[i - 1])))
    if on:
        runs.append(ContactInterval(float(t[first]), float(t[-1])))
    return tuple(iv for iv in runs if iv.end - iv.start >= MIN_DURATION)
