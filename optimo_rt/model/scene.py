"""The scene document: rig, animation curves and optimization settings. Pure data, immutable.

Edits produce new scenes (``dataclasses.replace``); the editor keeps them on one undo stack.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType

import numpy as np

from optimo_rt.errors import InputError
from optimo_rt.model import limits
from optimo_rt.model.contacts import MAX_FRICTION, Contacts, schedule_problem
from optimo_rt.model.curves import T_B, T_F, Channel, FloatArray, T, V
from optimo_rt.model.rig import POSITION_CHANNELS, ROTATION_CHANNELS, Rig, free_body
from optimo_rt.model.terms import TermSpec


@dataclass(frozen=True)
class Kernel:
    """A Gaussian kernel of the time-varying cost weight: center and sigma in frames."""

    center: float
    sigma: float

    def evaluate(self, t: FloatArray) -> FloatArray:
        return np.exp(-((t - self.center) ** 2) / (2.0 * self.sigma * self.sigma))


def _frozen_map(m: Mapping[str, float] | None = None) -> Mapping[str, float]:
    return MappingProxyType(dict(m or {}))


# The global regularization a scene starts with: the smallest weight at which no result of the built-in
# scenes, the OptiMo stick figure, the Fox's tail and the CMU clip leaves its limits or its keyed extent
# (benchmarks/plausible_defaults.py); 0 is the paper's naive optimization, its demonstration.
DEFAULT_REGULARIZATION = 0.1


@dataclass(frozen=True)
class Weights:
    """What the animator steers while the optimizer runs.

    ``regularization``: the global slider (0 = naive optimization, the paper's demonstration; the
    default is :data:`DEFAULT_REGULARIZATION`); it weights both the parameter and the trajectory
    difference. ``joint_regularization``: per joint or IK handle name, added to the
    parameter-difference weight of that joint's tangent parameters. ``kernels``: the time-varying
    cost weight ``w(t) = max(1 - sum_k k(t), 0)``.
    """

    regularization: float = DEFAULT_REGULARIZATION
    joint_regularization: Mapping[str, float] = field(default_factory=_frozen_map)
    kernels: tuple[Kernel, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "joint_regularization", _frozen_map(self.joint_regularization))
        object.__setattr__(self, "regularization", float(self.regularization))
        object.__setattr__(self, "kernels", tuple(self.kernels))

    def time_weight(self, t: FloatArray) -> FloatArray:
        """w(t) at frames ``t`` (paper eq. 9)."""
        total = np.zeros_like(np.asarray(t, dtype=np.float64))
        for k in self.kernels:
            total = total + k.evaluate(t)
        return np.maximum(1.0 - total, 0.0)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Weights):
            return NotImplemented
        return (
            self.regularization == other.regularization
            and dict(self.joint_regularization) == dict(other.joint_regularization)
            and self.kernels == other.kernels
        )

    def __hash__(self) -> int:
        return hash((self.regularization, tuple(sorted(self.joint_regularization.items())), self.kernels))

    def __reduce__(self) -> tuple[type, tuple[float, dict[str, float], tuple[Kernel, ...]]]:
        # a read-only mapping does not pickle; a plain dict does (the worker process gets a copy)
        return (Weights, (self.regularization, dict(self.joint_regularization), self.kernels))


@dataclass(frozen=True)
class PhysicsWeights:
    """The weights of a free root's physics terms (:mod:`optimo_rt.solver.free_physics`): the residual
    root wrench (with its own time-varying weight: ``residual_kernels`` lower it where an animator
    allows a cheat, as the torque's kernels do), foot sliding during contact, feet below the ground."""

    residual: float = 1.0
    sliding: float = 1.0
    ground: float = 1.0
    residual_kernels: tuple[Kernel, ...] = ()

    def residual_time_weight(self, t: FloatArray) -> FloatArray:
        """The residual's w(t) at frames ``t``: 1 less its kernels, never below 0."""
        return Weights(kernels=self.residual_kernels).time_weight(t)


@dataclass(frozen=True)
class Settings:
    """Optimization and physics settings stored with the scene.

    ``selected``: joint / IK handle names whose tangents the optimizer may change (empty = all).
    ``gravity``: m/s^2 in world axes. ``seconds_per_frame``: the time unit (None = 1 / fps).
    ``samples_per_frame``: density of the cost integral's samples. ``meters_per_unit``: scene length unit.
    ``joint_limits``: keep every joint inside its limits (its own, the anatomical table's or its keyed
    extent and a margin: :mod:`optimo_rt.model.joint_limits`); off, the optimizer knows no limits.
    ``keep_keyed_extent``: keep every channel within its keyed extent and margin (the animator's intent).
    ``root``: ``"fixed"``, the paper's character hanging from a root nailed to the world at its offset
    (a waving arm, a tail), or ``"free"``: the free body (:func:`optimo_rt.model.rig.free_body`) goes
    where its translation and rotation curves take it, nothing holds it, and what the world would have
    to apply to it is the residual root wrench (:mod:`optimo_rt.solver.root_wrench`).
    ``contacts``: the character's contact points, their schedule, the ground and its friction
    (:mod:`optimo_rt.model.contacts`; none by default).
    """

    weights: Weights = field(default_factory=Weights)
    selected: tuple[str, ...] = ()
    gravity: tuple[float, float, float] = (0.0, -9.81, 0.0)
    seconds_per_frame: float | None = None
    samples_per_frame: int = 1
    meters_per_unit: float = 1.0
    max_evaluations: int = 3000
    terms: tuple[TermSpec, ...] = ()  # cost terms beyond the torque (range, jerk, pose, plugin)
    torque_weight: float = 1.0
    joint_limits: bool = True  # the optimizer keeps every joint inside its limits (model.joint_limits)
    keep_keyed_extent: bool = True  # ... and every channel inside its keyed extent and margin
    root: str = "fixed"  # one of ROOT_MODES
    physics: PhysicsWeights = field(default_factory=PhysicsWeights)  # a free root's physics terms
    contacts: Contacts = field(default_factory=Contacts)


ROOT_MODES = ("fixed", "free")


def default_root(rig: Rig) -> str:
    """The root an imported character starts with: free where its free body's position is keyed (a
    walk, mocap: the body travels), fixed otherwise (a character on the spot, as in the paper)."""
    j = rig.joints[free_body(rig)]
    return "free" if j.translation is not None and any(c.animated for c in j.translation) else "fixed"


def translating_joints(scene: Scene) -> frozenset[int]:
    """Joints whose position the physics takes from their translation channels: every translating joint
    with children below the root, the root too where it is free, and a free root's free body even
    without translation channels (it then stays where it is, and nothing holds it there either)."""
    rig = scene.rig
    free = scene.settings.root == "free"
    out = {
        i
        for i, j in enumerate(rig.joints)
        if j.translation is not None and (j.parent >= 0 or free) and rig.children(i)
    }
    if free:
        out.add(free_body(rig))
    return frozenset(out)


@dataclass(frozen=True)
class ChannelRef:
    """Where a channel lives: ``owner`` is a joint (kind "joint": a rotation; kind "translation": its
    position channel, optimized only with a free root) or an IK handle (kind "ik")."""

    kind: str
    owner: int
    axis: int  # 0, 1, 2 for x, y, z

    def label(self, rig: Rig) -> str:
        if self.kind == "joint":
            return f"{rig.joints[self.owner].name}.{ROTATION_CHANNELS[self.axis]}"
        if self.kind == "translation":
            return f"{rig.joints[self.owner].name}.{POSITION_CHANNELS[self.axis]}"
        return f"{rig.ik_handles[self.owner].name}.{POSITION_CHANNELS[self.axis]}"

    def owner_name(self, rig: Rig) -> str:
        if self.kind in ("joint", "translation"):
            return rig.joints[self.owner].name
        return rig.ik_handles[self.owner].name


@dataclass(frozen=True)
class CharacterRef:
    """The skinned character a scene is drawn with: a glTF file and its skin. None: a generated one."""

    path: str
    skin: int = 0


@dataclass(frozen=True)
class Scene:
    rig: Rig
    min_frame: float
    max_frame: float
    fps: float
    settings: Settings = field(default_factory=Settings)
    name: str = "untitled"
    character: CharacterRef | None = None
    original: Rig | None = None  # the motion before optimization, kept for comparison (same rig)

    @property
    def seconds_per_frame(self) -> float:
        spf = self.settings.seconds_per_frame
        return float(spf) if spf is not None else 1.0 / self.fps

    def channel_refs(self) -> Iterator[ChannelRef]:
        """Every channel that drives the motion: FK rotations of joints not solved by IK, IK targets."""
        ik = self.rig.ik_joints()
        for i in range(len(self.rig.joints)):
            if i not in ik:
                for a in range(3):
                    yield ChannelRef("joint", i, a)
        for h in range(len(self.rig.ik_handles)):
            for a in range(3):
                yield ChannelRef("ik", h, a)

    def translation_refs(self) -> Iterator[ChannelRef]:
        """Every joint's translation channels (a free root's optimizer shapes those that move its
        physics: :func:`optimo_rt.solver.problem.selected_refs`)."""
        for i, j in enumerate(self.rig.joints):
            if j.translation is not None:
                for a in range(3):
                    yield ChannelRef("translation", i, a)

    def curve_refs(self) -> Iterator[ChannelRef]:
        """Every channel with curves: :meth:`channel_refs` and :meth:`translation_refs`."""
        yield from self.channel_refs()
        yield from self.translation_refs()

    def channel(self, ref: ChannelRef) -> Channel:
        if ref.kind == "joint":
            return self.rig.joints[ref.owner].channels[ref.axis]
        if ref.kind == "translation":
            translation = self.rig.joints[ref.owner].translation
            if translation is None:
                raise ValueError(f"joint {self.rig.joints[ref.owner].name!r} has no translation channels")
            return translation[ref.axis]
        return self.rig.ik_handles[ref.owner].channels[ref.axis]

    def with_channel(self, ref: ChannelRef, channel: Channel) -> Scene:
        if ref.kind == "translation":
            joints = list(self.rig.joints)
            moved = list(joints[ref.owner].translation or ())
            moved[ref.axis] = channel
            joints[ref.owner] = replace(joints[ref.owner], translation=(moved[0], moved[1], moved[2]))
            return replace(self, rig=Rig(tuple(joints), self.rig.ik_handles))
        if ref.kind == "joint":
            chans = list(self.rig.joints[ref.owner].channels)
            chans[ref.axis] = channel
            rig = self.rig.with_joint_channels(ref.owner, (chans[0], chans[1], chans[2]))
        else:
            chans = list(self.rig.ik_handles[ref.owner].channels)
            chans[ref.axis] = channel
            rig = self.rig.with_handle_channels(ref.owner, (chans[0], chans[1], chans[2]))
        return replace(self, rig=rig)

    def with_weights(self, weights: Weights) -> Scene:
        return replace(self, settings=replace(self.settings, weights=weights))

    def key_count(self) -> int:
        return sum(len(self.channel(r).keys) for r in self.channel_refs())

    def owner_names(self) -> list[str]:
        return self.rig.names + [h.name for h in self.rig.ik_handles]

    def sample_times(self) -> FloatArray:
        """Frames at which the cost integral is sampled: min..max frame, ``samples_per_frame`` per frame."""
        return np.linspace(self.min_frame, self.max_frame, len_samples(self))


def _bounded(source: str, place: str, value: float, lo: float, hi: float, unit: str = "") -> None:
    if not (np.isfinite(value) and lo <= value <= hi):
        raise InputError(
            source, place, f"{value:g}{unit} is outside the range this tool takes ({lo:g} to {hi:g})"
        )


def check_weights(weights: Weights, source: str, place: str = "weights") -> None:
    """Finite weights and kernels within the bounds of :mod:`optimo_rt.model.limits`."""
    _bounded(source, f"{place}: regularization", weights.regularization, 0.0, limits.MAX_WEIGHT)
    for name, w in weights.joint_regularization.items():
        _bounded(source, f"{place}: joint_regularization {name!r}", w, 0.0, limits.MAX_WEIGHT)
    for k, kernel in enumerate(weights.kernels):
        _bounded(source, f"{place}: kernel {k} centre", kernel.center, -limits.MAX_FRAME, limits.MAX_FRAME)
        _bounded(source, f"{place}: kernel {k} sigma", kernel.sigma, limits.MIN_SIGMA, limits.MAX_SIGMA)


def check_scene(scene: Scene, source: str) -> None:
    """Raise :class:`InputError` unless every number of ``scene`` is finite and within the bounds of
    :mod:`optimo_rt.model.limits`, and its samples fit in memory. Called on every scene read."""
    big = limits.MAX_FRAME
    _bounded(source, "frames: min", scene.min_frame, -big, big)
    _bounded(source, "frames: max", scene.max_frame, -big, big)
    if not scene.max_frame > scene.min_frame:
        raise InputError(
            source, "frames", f"max ({scene.max_frame:g}) must be greater than min ({scene.min_frame:g})"
        )
    _bounded(source, "frames: fps", scene.fps, limits.MIN_FPS, limits.MAX_FPS, " fps")
    s = scene.settings
    if s.seconds_per_frame is not None:
        spf = s.seconds_per_frame
        _bounded(source, "settings: seconds_per_frame", spf, 1 / limits.MAX_FPS, 1 / limits.MIN_FPS)
    mpu = s.meters_per_unit
    _bounded(source, "settings: meters_per_unit", mpu, limits.MIN_METERS_PER_UNIT, limits.MAX_METERS_PER_UNIT)
    for axis, g in zip("xyz", s.gravity, strict=True):
        _bounded(source, f"settings: gravity {axis}", g, -limits.MAX_GRAVITY, limits.MAX_GRAVITY, " m/s^2")
    _bounded(source, "settings: samples_per_frame", s.samples_per_frame, 1, limits.MAX_SAMPLES_PER_FRAME)
    _bounded(source, "settings: max_evaluations", s.max_evaluations, 1, limits.MAX_EVALUATIONS)
    _bounded(source, "settings: torque_weight", s.torque_weight, 0.0, limits.MAX_WEIGHT)
    check_root(s.root, source, "settings: root")
    check_weights(s.weights, source, "settings: weights")
    check_contacts(s.contacts, scene.rig, source, "settings: contacts")
    for t in s.terms:
        _bounded(source, f"settings: term {t.label} weight", t.weight, 0.0, limits.MAX_WEIGHT)
        for what, x, bound in (("lo", t.lo, limits.MAX_ANGLE), ("hi", t.hi, limits.MAX_ANGLE)):
            _bounded(source, f"settings: term {t.label} {what}", x, -bound, bound)
        _bounded(source, f"settings: term {t.label} frame", t.frame, -big, big)
    rigs = [("", scene.rig)] + ([("original motion: ", scene.original)] if scene.original is not None else [])
    for prefix, rig in rigs:
        metres = limits.MAX_METERS / mpu
        for j in rig.joints:
            for axis, x in zip("xyz", j.offset, strict=True):
                _bounded(source, f"{prefix}joint {j.name!r}: offset {axis}", x, -metres, metres, " units")
            for name, c in zip(ROTATION_CHANNELS, j.channels, strict=True):
                _check_channel(c, source, f"{prefix}joint {j.name!r}: {name}", limits.MAX_ANGLE)
            for name, c in zip(POSITION_CHANNELS, j.translation or (), strict=False):
                _check_channel(c, source, f"{prefix}joint {j.name!r}: translation {name}", metres)
        for h in rig.ik_handles:
            for name, c in zip(POSITION_CHANNELS, h.channels, strict=True):
                _check_channel(c, source, f"{prefix}IK handle {h.name!r}: {name}", metres)
    check_scene_size(scene, source)


def check_scene_size(scene: Scene, source: str) -> None:
    """The sizes of :func:`optimo_rt.model.limits.check_size`: joints, frames, keys, then samples x
    joints, the display samples' (counted) before the quadrature's nodes (made)."""
    from optimo_rt.model.sampling import scene_quadrature  # it reads scenes

    keys = sum(len(c.keys) for c in _channels(scene.rig))
    frames = scene.max_frame - scene.min_frame
    joints = len(scene.rig.joints)
    limits.check_size(source, "size", frames, joints, keys, len_samples(scene))
    limits.check_size(source, "size", frames, joints, keys, len(scene_quadrature(scene).times))


def _channels(rig: Rig) -> Iterator[Channel]:
    for j in rig.joints:
        yield from j.channels
        yield from j.translation or ()
    for h in rig.ik_handles:
        yield from h.channels


def check_contacts(contacts: Contacts, rig: Rig, source: str, place: str) -> None:
    """Refuse contacts on joints the rig lacks, offsets, a ground or a friction out of bounds, or a
    schedule whose intervals overlap, run backwards or leave the frames this tool takes."""
    metres = limits.MAX_METERS
    _bounded(source, f"{place}: ground_height", contacts.ground_height, -metres, metres, " units")
    _bounded(source, f"{place}: friction", contacts.friction, 0.0, MAX_FRICTION)
    names = set(rig.names)
    seen: set[str] = set()
    for k, p in enumerate(contacts.points):
        where = f"{place}: point {k} ({p.name!r})"
        if p.joint not in names:
            raise InputError(source, where, f"joint {p.joint!r} is no joint of the rig")
        if p.name in seen:
            raise InputError(source, where, "another contact point has this name")
        seen.add(p.name)
        for axis, x in zip("xyz", p.offset, strict=True):
            _bounded(source, f"{where}: offset {axis}", x, -metres, metres, " units")
    for k, intervals in enumerate(contacts.intervals):
        where = f"{place}: point {k} ({contacts.points[k].name!r}) schedule"
        problem = schedule_problem(intervals)
        if problem:
            raise InputError(source, where, problem)
        for iv in intervals:
            _bounded(source, where, iv.start, -limits.MAX_FRAME, limits.MAX_FRAME)
            _bounded(source, where, iv.end, -limits.MAX_FRAME, limits.MAX_FRAME)


def check_root(root: object, source: str, place: str) -> None:
    """Refuse a root mode other than those of :data:`ROOT_MODES`."""
    if root not in ROOT_MODES:
        raise InputError(source, place, f"{root!r} is no root mode (fixed or free)")


def len_samples(scene: Scene) -> int:
    """How many samples :meth:`Scene.sample_times` holds, without making them."""
    per = max(int(scene.settings.samples_per_frame), 1)
    return max(round((scene.max_frame - scene.min_frame) * per) + 1, 2)


def _check_channel(c: Channel, source: str, place: str, bound: float) -> None:
    _bounded(source, f"{place} value", c.value, -bound, bound)
    if len(c.keys) == 0:
        return
    k = np.asarray(c.keys)
    checks = ((T, "key time", limits.MAX_FRAME), (V, "key value", bound), (T_B, "key t_b", limits.MAX_FRAME),
              (T_F, "key t_f", limits.MAX_FRAME))  # fmt: skip
    for col, what, b in checks:
        bad = np.flatnonzero(~(np.abs(k[:, col]) <= b))
        if len(bad):
            i = int(bad[0])
            message = f"{what} {k[i, col]:g} is outside the range this tool takes (+-{b:g})"
            raise InputError(source, f"{place} key {i}", message)
    for col, what in ((T_B, "key t_b"), (T_F, "key t_f")):
        short = np.flatnonzero(np.abs(k[:, col]) < limits.MIN_HANDLE)
        if len(short):
            i = int(short[0])
            message = (
                f"{what} {k[i, col]:g} is a handle shorter than the shortest this tool takes "
                f"({limits.MIN_HANDLE:g} frames)"
            )
            raise InputError(source, f"{place} key {i}", message)
