"""Scenes embedded in the package, named ``builtin:NAME``: the paper's three scenarios.

- ``waving``: a stick figure waves its left arm (FK spine, shoulders, elbows; 26 keys, 66 parameters).
- ``conductor``: the left arm on an IK handle beats time, keys on the beats and between them.
- ``fox-tail``: a 3-joint FK tail swings right, left and back to rest.
- ``skirt``: many bones to tweak (the animators' wish): a twirl with an 8-panel skirt, 325 parameters.

Units: metres, Y up, radians, 24 frames per second. Keys are the animator's blocking pass
(flat or spline tangents), which the optimizer then improves.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

from optimo_rt.model.curves import Channel, auto_tangents
from optimo_rt.model.rig import IKHandle, Joint, Rig
from optimo_rt.model.scene import Scene

KeySpec = Mapping[str, tuple[Sequence[float], Sequence[float]]]  # channel -> (times, values)


class _RigBuilder:
    def __init__(self, tangents: str) -> None:
        self.joints: list[Joint] = []
        self.tangents = tangents

    def channel(self, spec: tuple[Sequence[float], Sequence[float]] | float) -> Channel:
        if isinstance(spec, (int, float)):
            return Channel(float(spec))
        times, values = spec
        return Channel(0.0, auto_tangents(list(times), list(values), self.tangents))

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
    """A stick figure with a fixed pelvis; ``arms`` gives channels per joint name."""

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
        b.add(f"{side}_hip", "root", (0.12 * sx, -0.05, 0.0))
        b.add(f"{side}_knee", f"{side}_hip", (0.0, -0.45, 0.02))
        b.add(f"{side}_ankle", f"{side}_knee", (0.0, -0.45, -0.02))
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


BUILTIN: dict[str, Callable[[], Scene]] = {
    "waving": waving,
    "conductor": conductor,
    "fox-tail": fox_tail,
    "skirt": skirt,
}
DEFAULT = "waving"
