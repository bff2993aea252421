"""Cost terms animators define, as declarative pieces stored in the scene (a scene never runs code).

- ``range``: a channel (``joint.rot_z``) stays inside [lo, hi] radians: a soft penalty outside,
  measured in tenths of a radian, averaged over the motion (an injured joint, a costume's limit).
- ``jerk``: smoothness, the integral of the squared third time derivative of the optimized channels,
  relative to the original motion's (1 at the start).
- ``pose``: keep near the original motion's pose at a frame, in tenths of a radian, averaged.
- ``plugin``: a Python term registered by a plugin module the user loads explicitly (``--plugin``);
  the scene names it, and optimizing fails with a clear message when it is not loaded.

The built-in torque cost is weighted by ``torque_weight`` (1 by default, 0 removes it).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from optimo_rt.errors import InputError
from optimo_rt.model.limits import MAX_ANGLE, MAX_FRAME
from optimo_rt.model.rules import weight_problem

KINDS = ("range", "jerk", "pose", "plugin")
ROTATIONS = ("rot_x", "rot_y", "rot_z")


@dataclass(frozen=True)
class TermSpec:
    kind: str
    weight: float = 1.0
    channel: str = ""  # range: "joint.rot_z"
    lo: float = 0.0
    hi: float = 0.0
    frame: float = 0.0  # pose: the original motion's frame to keep near
    name: str = ""  # plugin: the registered name
    params: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))

    def __reduce__(self) -> tuple[type, tuple[object, ...]]:
        return (
            TermSpec,
            (
                self.kind,
                self.weight,
                self.channel,
                self.lo,
                self.hi,
                self.frame,
                self.name,
                dict(self.params),
            ),
        )

    @property
    def label(self) -> str:
        if self.kind == "range":
            return f"range({self.channel})"
        if self.kind == "pose":
            return f"pose@{self.frame:g}"
        if self.kind == "plugin":
            return f"plugin({self.name})"
        return self.kind


def _number(text: str, option: str, item: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(option, item, f"{what} must be a number, got {text!r}") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise InputError(option, item, f"{what} must be finite")
    return value


def parse_term(item: str, option: str = "--term") -> TermSpec:
    """``range:JOINT.rot_z:LO:HI[:W]``, ``jerk[:W]``, ``pose:FRAME[:W]`` or ``plugin:NAME[:W]``.

    Angles in radians, frames in the scene's frames, W the weight (1 by default).
    """
    parts = item.split(":")
    kind = parts[0]
    if kind == "range":
        if len(parts) not in (4, 5):
            raise InputError(option, item, "expected range:JOINT.rot_x|y|z:LO:HI[:WEIGHT] (radians)")
        lo, hi = _number(parts[2], option, item, "LO"), _number(parts[3], option, item, "HI")
        if not lo < hi:
            raise InputError(option, item, f"LO must be below HI, got {lo} and {hi}")
        weight = _number(parts[4], option, item, "WEIGHT") if len(parts) == 5 else 1.0
        return _checked(TermSpec("range", weight, channel=parts[1], lo=lo, hi=hi), option, item)
    if kind == "jerk":
        if len(parts) > 2:
            raise InputError(option, item, "expected jerk[:WEIGHT]")
        return _checked(
            TermSpec("jerk", _number(parts[1], option, item, "WEIGHT") if len(parts) == 2 else 1.0),
            option,
            item,
        )
    if kind == "pose":
        if len(parts) not in (2, 3):
            raise InputError(option, item, "expected pose:FRAME[:WEIGHT]")
        weight = _number(parts[2], option, item, "WEIGHT") if len(parts) == 3 else 1.0
        return _checked(
            TermSpec("pose", weight, frame=_number(parts[1], option, item, "FRAME")), option, item
        )
    if kind == "plugin":
        if len(parts) not in (2, 3) or not parts[1]:
            raise InputError(option, item, "expected plugin:NAME[:WEIGHT]")
        weight = _number(parts[2], option, item, "WEIGHT") if len(parts) == 3 else 1.0
        return _checked(TermSpec("plugin", weight, name=parts[1]), option, item)
    raise InputError(option, item, f"unknown term {kind!r}; choose from {', '.join(KINDS)}")


def _checked(spec: TermSpec, option: str, item: str) -> TermSpec:
    problem = weight_problem(spec.weight)
    if problem:
        raise InputError(option, item, problem)
    if max(abs(spec.lo), abs(spec.hi)) > MAX_ANGLE:
        raise InputError(option, item, f"LO and HI must lie within +-{MAX_ANGLE:g} radians")
    if abs(spec.frame) > MAX_FRAME:
        raise InputError(option, item, f"the frame must lie within +-{MAX_FRAME:g}")
    if spec.kind == "range":
        joint, _, axis = spec.channel.partition(".")
        if not joint or axis not in ROTATIONS:
            raise InputError(
                option, item, f"the channel must be JOINT.rot_x, .rot_y or .rot_z, got {spec.channel!r}"
            )
    return spec
