"""The scene document: rig, animation curves and optimization settings. Pure data, immutable.

Edits produce new scenes (``dataclasses.replace``); the editor keeps them on one undo stack.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType

import numpy as np

from optimo_rt.model.curves import Channel, FloatArray
from optimo_rt.model.rig import POSITION_CHANNELS, ROTATION_CHANNELS, Rig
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


@dataclass(frozen=True)
class Weights:
    """What the animator steers while the optimizer runs.

    ``regularization``: the global slider (0 = naive optimization); it weights both the parameter and
    the trajectory difference. ``joint_regularization``: per joint or IK handle name, added to the
    parameter-difference weight of that joint's tangent parameters. ``kernels``: the time-varying
    cost weight ``w(t) = max(1 - sum_k k(t), 0)``.
    """

    regularization: float = 0.0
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
class Settings:
    """Optimization and physics settings stored with the scene.

    ``selected``: joint / IK handle names whose tangents the optimizer may change (empty = all).
    ``gravity``: m/s^2 in world axes. ``seconds_per_frame``: the time unit (None = 1 / fps).
    ``samples_per_frame``: density of the cost integral's samples. ``meters_per_unit``: scene length unit.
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


@dataclass(frozen=True)
class ChannelRef:
    """Where a channel lives: ``owner`` is a joint (kind "joint") or an IK handle (kind "ik")."""

    kind: str
    owner: int
    axis: int  # 0, 1, 2 for x, y, z

    def label(self, rig: Rig) -> str:
        if self.kind == "joint":
            return f"{rig.joints[self.owner].name}.{ROTATION_CHANNELS[self.axis]}"
        return f"{rig.ik_handles[self.owner].name}.{POSITION_CHANNELS[self.axis]}"

    def owner_name(self, rig: Rig) -> str:
        if self.kind == "joint":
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

    def channel(self, ref: ChannelRef) -> Channel:
        if ref.kind == "joint":
            return self.rig.joints[ref.owner].channels[ref.axis]
        return self.rig.ik_handles[ref.owner].channels[ref.axis]

    def with_channel(self, ref: ChannelRef, channel: Channel) -> Scene:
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
        per = max(int(self.settings.samples_per_frame), 1)
        count = round((self.max_frame - self.min_frame) * per) + 1
        return np.linspace(self.min_frame, self.max_frame, max(count, 2))
