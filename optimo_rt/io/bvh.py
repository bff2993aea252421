"""BVH export of the sampled motion (skeleton plus per-frame Euler channels), and a reader for checks.

Every joint is written with ``Zrotation Yrotation Xrotation`` channels (BVH applies them in the order
listed, which is ``R = Rz Ry Rx``, the rig's Euler XYZ) in degrees; the root also carries its (fixed)
position. A joint with no children ends in an ``End Site`` of zero length.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from optimo_rt.errors import InputError
from optimo_rt.io.atomic import write_text_atomic
from optimo_rt.io.names import export_names
from optimo_rt.model.curves import FloatArray
from optimo_rt.model.pose import pose_angles
from optimo_rt.model.scene import Scene


def sample_frames(scene: Scene, per_frame: int = 1) -> FloatArray:
    count = round((scene.max_frame - scene.min_frame) * per_frame) + 1
    return np.linspace(scene.min_frame, scene.max_frame, max(count, 1))


def dumps_bvh(scene: Scene, per_frame: int = 1) -> str:
    rig = scene.rig
    frames = sample_frames(scene, per_frame)
    angles = pose_angles(scene, frames)
    roots = [i for i, j in enumerate(rig.joints) if j.parent < 0]
    if len(roots) != 1:
        raise ValueError("BVH holds one root joint")
    lines: list[str] = ["HIERARCHY"]
    order: list[int] = []
    name = export_names(rig.names, "bvh")  # a BVH name is one word (see io/names.py)

    def joint(i: int, depth: int) -> None:
        j = rig.joints[i]
        pad = "  " * depth
        kind = "ROOT" if j.parent < 0 else "JOINT"
        lines.append(f"{pad}{kind} {name[j.name]}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {' '.join(repr(float(x)) for x in j.offset)}")
        if j.parent < 0:
            lines.append(f"{pad}  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation")
        else:
            lines.append(f"{pad}  CHANNELS 3 Zrotation Yrotation Xrotation")
        order.append(i)
        kids = rig.children(i)
        for k in kids:
            joint(k, depth + 1)
        if not kids:
            lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET 0.0 0.0 0.0", f"{pad}  }}"])
        lines.append(f"{pad}}}")

    joint(roots[0], 0)
    lines += ["MOTION", f"Frames: {len(frames)}", f"Frame Time: {1.0 / (scene.fps * per_frame)!r}"]
    deg = np.degrees(angles)
    root_pos = rig.joints[roots[0]].offset
    for f in range(len(frames)):
        values: list[float] = list(root_pos)
        for i in order:
            values += [deg[f, i, 2], deg[f, i, 1], deg[f, i, 0]]
        lines.append(" ".join(repr(float(v)) for v in values))
    return "\n".join(lines) + "\n"


def save_bvh(scene: Scene, path: str | Path, per_frame: int = 1) -> None:
    write_text_atomic(path, dumps_bvh(scene, per_frame))


@dataclass(frozen=True)
class BvhMotion:
    names: list[str]
    parents: list[int]
    offsets: FloatArray  # (J, 3)
    channels: list[list[str]]
    frames: FloatArray  # (F, C) channel values as written
    frame_time: float

    def world_positions(self) -> FloatArray:
        """Joint world positions (F, J, 3) computed from the channels, BVH's own way."""
        from optimo_rt.model.rig import euler_xyz

        count = len(self.names)
        out = np.zeros((len(self.frames), count, 3))
        rot = np.zeros((len(self.frames), count, 3, 3))
        col = 0
        for j in range(count):
            pos = np.broadcast_to(self.offsets[j], (len(self.frames), 3)).copy()
            local = np.broadcast_to(np.eye(3), (len(self.frames), 3, 3)).copy()
            for name in self.channels[j]:
                v = self.frames[:, col]
                col += 1
                axis = "XYZ".index(name[0])
                if name.endswith("position"):
                    pos[:, axis] = v
                else:
                    e = np.zeros((len(v), 3))
                    e[:, axis] = np.radians(v)
                    local = local @ euler_xyz(e)
            p = self.parents[j]
            if p < 0:
                rot[:, j], out[:, j] = local, pos
            else:
                rot[:, j] = rot[:, p] @ local
                out[:, j] = out[:, p] + np.einsum("fij,fj->fi", rot[:, p], pos)
        return out


def read_bvh(path: str | Path) -> BvhMotion:
    p = Path(path)
    tokens = p.read_text(encoding="utf-8").split()
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[list[str]] = []
    stack: list[int] = []
    i = 0
    pending_end = False
    try:
        while tokens[i] != "MOTION":
            tok = tokens[i]
            if tok in ("ROOT", "JOINT"):
                names.append(tokens[i + 1])
                parents.append(stack[-1] if stack else -1)
                offsets.append([0.0, 0.0, 0.0])
                channels.append([])
                i += 2
            elif tok == "End":
                pending_end = True
                i += 2
            elif tok == "{":
                stack.append(-2 if pending_end else len(names) - 1)
                pending_end = False
                i += 1
            elif tok == "}":
                stack.pop()
                i += 1
            elif tok == "OFFSET":
                if stack and stack[-1] >= 0:
                    offsets[stack[-1]] = [float(x) for x in tokens[i + 1 : i + 4]]
                i += 4
            elif tok == "CHANNELS":
                n = int(tokens[i + 1])
                channels[stack[-1]] = tokens[i + 2 : i + 2 + n]
                i += 2 + n
            else:
                i += 1
        count = int(tokens[i + 2])
        frame_time = float(tokens[i + 5])
        data = np.array([float(x) for x in tokens[i + 6 :]])
    except (IndexError, ValueError) as e:
        raise InputError(str(p), "", f"not a readable BVH file ({e})") from None
    width = sum(len(c) for c in channels)
    if data.size != count * width:
        raise InputError(str(p), "MOTION", f"{data.size} values for {count} frames of {width} channels")
    return BvhMotion(names, parents, np.array(offsets), channels, data.reshape(count, width), frame_time)
