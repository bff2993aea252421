"""BVH: export of the sampled motion, and import of a BVH file as a scene.

Export: every joint is written with ``Zrotation Yrotation Xrotation`` channels (BVH applies them in
the order listed, which is ``R = Rz Ry Rx``, the rig's Euler XYZ) in degrees; the root, and every
joint with translation channels, also carries its position (in its parent's frame, in place of its
offset). A joint with no children ends in an
``End Site`` of zero length. Samples are ``1 / rate`` s apart (Frame Time), from the first frame on
(:mod:`optimo_rt.io.timing`); a scene with several roots is refused (BVH holds one skeleton).

Import: see :func:`scene_from_bvh`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

import numpy as np

from optimo_rt.errors import InputError
from optimo_rt.io.atomic import write_text_atomic
from optimo_rt.io.names import export_names
from optimo_rt.io.timing import export_rate, uniform_frames
from optimo_rt.model.curves import Channel, FloatArray, auto_tangents
from optimo_rt.model.ik import euler_xyz_track
from optimo_rt.model.limits import check_size
from optimo_rt.model.pose import joint_offsets, pose_angles
from optimo_rt.model.rig import Joint, Rig, euler_xyz
from optimo_rt.model.scene import Scene, Settings, default_root


def sample_frames(scene: Scene, rate: float | None = None) -> FloatArray:
    """The frames a BVH export samples: uniform, ``1 / rate`` s apart (see :mod:`optimo_rt.io.timing`)."""
    return uniform_frames(scene, rate)


def dumps_bvh(scene: Scene, rate: float | None = None, source: str = "BVH") -> str:
    rig = scene.rig
    roots = [i for i, j in enumerate(rig.joints) if j.parent < 0]
    if len(roots) != 1:
        names = ", ".join(rig.joints[i].name for i in roots[:4])
        raise InputError(source, "", f"BVH holds one root joint; the scene has {len(roots)} ({names})")
    frames = sample_frames(scene, rate)
    angles = pose_angles(scene, frames)
    lines: list[str] = ["HIERARCHY"]
    order: list[int] = []
    name = export_names(rig.names, "bvh")  # a BVH name is one word (see io/names.py)
    kids: list[list[int]] = [[] for _ in rig.joints]
    end_site: dict[int, int] = {}  # joint -> its End Site joint (as the import names them: PARENT_end)
    for i, j in enumerate(rig.joints):
        if j.parent >= 0:
            if _is_end_site(rig, i):
                end_site[j.parent] = i
            else:
                kids[j.parent].append(i)
    # depth first without recursion (a rope or a tail can be a chain of thousands of joints):
    # (joint, depth) opens a joint, (~joint, depth) closes it
    todo: list[tuple[int, int]] = [(roots[0], 0)]
    while todo:
        i, depth = todo.pop()
        pad = "  " * depth
        if i < 0:
            if not kids[~i]:
                end = rig.joints[end_site[~i]].offset if ~i in end_site else (0.0, 0.0, 0.0)
                offset = " ".join(repr(float(x)) for x in end)
                lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {offset}", f"{pad}  }}"])
            elif ~i in end_site:  # a joint with children keeps its end site as a still joint
                kids[~i].append(end_site.pop(~i))
            lines.append(f"{pad}}}")
            continue
        j = rig.joints[i]
        kind = "ROOT" if j.parent < 0 else "JOINT"
        lines.append(f"{pad}{kind} {name[j.name]}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {' '.join(repr(float(x)) for x in j.offset)}")
        if j.parent < 0 or j.translation is not None:
            lines.append(f"{pad}  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation")
        else:
            lines.append(f"{pad}  CHANNELS 3 Zrotation Yrotation Xrotation")
        order.append(i)
        todo.append((~i, depth))
        todo.extend((k, depth + 1) for k in reversed(kids[i]))

    frame_time = 1.0 / export_rate(scene, rate)
    lines += ["MOTION", f"Frames: {len(frames)}", f"Frame Time: {frame_time!r}"]
    deg = np.degrees(angles)
    positions = joint_offsets(scene, frames)
    moving = {i for i in order if rig.joints[i].parent < 0 or rig.joints[i].translation is not None}
    for f in range(len(frames)):
        values: list[float] = []
        for i in order:
            if i in moving:
                values += list(positions[f, i])
            values += [deg[f, i, 2], deg[f, i, 1], deg[f, i, 0]]
        lines.append(" ".join(repr(float(v)) for v in values))
    return "\n".join(lines) + "\n"


def _is_end_site(rig: Rig, i: int) -> bool:
    """A still leaf named ``PARENT_end``: an End Site read from a BVH file, written back as one."""
    j = rig.joints[i]
    return (
        j.parent >= 0
        and j.name == f"{rig.joints[j.parent].name}_end"
        and not rig.children(i)
        and j.translation is None
        and all(not c.animated and c.value == 0.0 for c in j.channels)
    )


def save_bvh(scene: Scene, path: str | Path, rate: float | None = None) -> None:
    write_text_atomic(path, dumps_bvh(scene, rate, str(path)))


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


_CHANNEL_NAMES = {f"{axis}{kind}" for axis in "xyz" for kind in ("position", "rotation")}


_MOTION = re.compile(r"(?:^|\s)MOTION\s+Frames:\s+\S+\s+Frame\s+Time:\s+\S+")


def read_bvh(path: str | Path) -> BvhMotion:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(str(p), "", getattr(e, "strerror", None) or "not a text file") from None
    # the hierarchy and the motion's header first: the sizes are checked before the frames are split
    motion = _MOTION.search(text)
    cut = motion.end() if motion else len(text)
    tokens = text[:cut].split()
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[list[str]] = []
    stack: list[int] = []
    ends: list[int] = []  # End Sites, kept as still joints PARENT_end where they have a length
    i = 0
    try:
        while tokens[i] != "MOTION":
            tok = tokens[i]
            if tok in ("ROOT", "JOINT"):
                if stack and stack[-1] in ends:
                    where = names[stack[-1]].removesuffix("_end")
                    message = f"a {tok} inside the End Site of {where} (an End Site has no children)"
                    raise InputError(str(p), "HIERARCHY", message)
                names.append(tokens[i + 1])
                parents.append(stack[-1] if stack else -1)
                offsets.append([0.0, 0.0, 0.0])
                channels.append([])
                i += 2
            elif tok == "End":
                if not stack or stack[-1] in ends:
                    where = "outside a joint" if not stack else "inside another End Site"
                    raise InputError(str(p), "HIERARCHY", f"an End Site {where}")
                ends.append(len(names))
                names.append(f"{names[stack[-1]]}_end")
                parents.append(stack[-1])
                offsets.append([0.0, 0.0, 0.0])
                channels.append([])
                i += 2
            elif tok == "{":
                stack.append(len(names) - 1)
                i += 1
            elif tok == "}":
                stack.pop()
                i += 1
            elif tok == "OFFSET":
                offsets[stack[-1]] = [float(x) for x in tokens[i + 1 : i + 4]]
                i += 4
            elif tok == "CHANNELS":
                n = int(tokens[i + 1])
                if not 0 <= n <= 6 or not stack or stack[-1] in ends:
                    what = f"{n} channels (0 to 6)" if not 0 <= n <= 6 else "channels outside a joint"
                    raise InputError(str(p), "CHANNELS", what)
                channels[stack[-1]] = tokens[i + 2 : i + 2 + n]
                for name in channels[stack[-1]]:
                    if name.lower() not in _CHANNEL_NAMES:
                        message = f"unknown channel {name!r} (Xposition .. Zrotation)"
                        raise InputError(str(p), "CHANNELS", message)
                i += 2 + n
            else:
                i += 1
        if tokens[i + 1] != "Frames:" or tokens[i + 3] != "Frame" or tokens[i + 4] != "Time:":
            raise ValueError("expected 'Frames: N' and 'Frame Time: T' after MOTION")
        count = int(tokens[i + 2])
        frame_time = float(tokens[i + 5])
        if not names or count < 1 or not (np.isfinite(frame_time) and frame_time > 0):
            raise ValueError("no joints, no frames or a frame time that is not positive")
        # sizes known before the frames are read: one key per frame on every channel (the samples x
        # joints come with the scene's quadrature)
        width = sum(len(c) for c in channels)
        joints = len(names) - sum(1 for e in ends if not any(offsets[e]))
        check_size(str(p), "MOTION", count - 1, joints, count * width)
        rest = tokens[i + 6 :] + text[cut:].split()
        data = np.array([float(x) for x in rest])
    except OSError as e:
        raise InputError(str(p), "", e.strerror or str(e)) from None
    except UnicodeDecodeError:
        raise InputError(str(p), "", "not a text file") from None
    except (IndexError, ValueError) as e:
        raise InputError(str(p), "", f"not a readable BVH file ({e})") from None
    if data.size != count * width:
        raise InputError(str(p), "MOTION", f"{data.size} values for {count} frames of {width} channels")
    if not np.all(np.isfinite(data)):
        raise InputError(str(p), "MOTION", "a channel value is not a finite number")
    drop = {e for e in ends if not any(offsets[e])}  # a zero End Site carries no bone
    keep = [k for k in range(len(names)) if k not in drop]
    new_index = {old: new for new, old in enumerate(keep)}
    return BvhMotion(
        [names[k] for k in keep],
        [new_index[parents[k]] if parents[k] >= 0 else -1 for k in keep],
        np.array([offsets[k] for k in keep]).reshape(-1, 3),
        [channels[k] for k in keep],
        data.reshape(count, width),
        frame_time,
    )


# -- import as a scene ---------------------------------------------------------------------------------
# BVH has no length unit: the rest pose's height picks the likeliest (a warning says which)
_UNIT_GUESSES = ((100.0, 0.01, "centimetres"), (40.0, 0.0254, "inches"),
                 (10.0, 0.0254 / 0.45, "CMU units (1/0.45 inch)"))  # fmt: skip


# Z-up to Y-up, (x, y, z) -> (x, z, -y): each channel becomes another, its values negated or not
_Z_UP_CHANNELS = {
    "xposition": ("Xposition", 1.0), "yposition": ("Zposition", -1.0), "zposition": ("Yposition", 1.0),
    "xrotation": ("Xrotation", 1.0), "yrotation": ("Zrotation", -1.0), "zrotation": ("Yrotation", 1.0),
}  # fmt: skip
_Z_UP_RATIO = 2.0  # a rest skeleton this many times taller along z than along y stands along z


def _rest_positions(motion: BvhMotion) -> FloatArray:
    out = np.zeros((len(motion.names), 3))
    for j, p in enumerate(motion.parents):
        out[j] = motion.offsets[j] + (out[p] if p >= 0 else 0.0)
    return out


def stands_along_z(motion: BvhMotion) -> bool:
    """Whether the rest skeleton stands along z (Blender's BVH exporter writes its Z-up world): at least
    ``_Z_UP_RATIO`` times its extent along y, which is not nothing (a flat chain or a tail along z is
    no figure standing up)."""
    extent = np.ptp(_rest_positions(motion), axis=0)
    return bool(extent[1] > 0.0 and extent[2] > _Z_UP_RATIO * extent[1])


def y_up(motion: BvhMotion) -> BvhMotion:
    """A Z-up motion turned to Y-up: offsets and position channels as vectors (x, z, -y), rotations
    about the turned axes (a z rotation becomes a y rotation, a y one a z one of the opposite sign)."""
    names, signs = [], []
    for chans in motion.channels:
        turned = [_Z_UP_CHANNELS[c.lower()] for c in chans]
        names.append([n for n, _ in turned])
        signs += [s for _, s in turned]
    offsets = np.stack([motion.offsets[:, 0], motion.offsets[:, 2], -motion.offsets[:, 1]], axis=1)
    frames = motion.frames * np.array(signs)[None, :] if signs else motion.frames
    return replace(motion, offsets=offsets, channels=names, frames=frames)


UpAxis = Literal["auto", "y", "z"]
UP_AXES: tuple[UpAxis, ...] = ("auto", "y", "z")  # --up: auto = turned when it stands along Z


def scene_from_bvh(path: str | Path, up: UpAxis = "auto") -> tuple[Scene, list[str]]:
    """A scene of a BVH file: its joints (End Sites with a length become still joints ``PARENT_end``,
    written back as End Sites), offsets (a skeleton standing along Z, as Blender writes, turned to
    Y up: a warning), position channels that move (or hold a joint off its offset),
    one key per frame on every rotation channel (converted exactly to the rig's Euler XYZ,
    ``R = Rz Ry Rx``, whatever the joint's channel order), frame 1 = the file's first frame at
    1 / Frame Time fps, and position channels (the root's, or any joint's: in its parent's frame) as
    translation channels. A clip whose free body translates gets ``root: free``
    (:func:`optimo_rt.model.scene.default_root`). ``up`` (``--up``): "y" reads the file as it is,
    "z" turns it to Y up (no warning: it was asked), "auto" turns it when it stands along Z."""
    motion = read_bvh(path)
    source = str(path)
    warnings: list[str] = []
    if up == "z":
        motion = y_up(motion)
    elif up == "auto" and stands_along_z(motion):
        motion = y_up(motion)
        warnings.append(
            f"{source}: the skeleton stands along Z (as Blender's BVH exporter writes it): turned to "
            "Y up, optimo-rt's up axis (x, y, z read as x, z, -y; --up y reads it as it is)"
        )
    count = len(motion.frames)
    frames = 1.0 + np.arange(count, dtype=np.float64)
    col = 0
    joints: list[Joint] = []
    for j, name in enumerate(motion.names):
        rot = np.broadcast_to(np.eye(3), (count, 3, 3)).copy()
        pos: list[Channel | None] = [None, None, None]
        has_rotation = False
        for channel_name in motion.channels[j]:
            v = motion.frames[:, col]
            col += 1
            axis = "XYZ".index(channel_name[0].upper())
            if channel_name.lower().endswith("position"):
                pos[axis] = _keys(frames, v)
            else:
                has_rotation = True
                e = np.zeros((count, 3))
                e[:, axis] = np.radians(v)
                rot = rot @ euler_xyz(e)
        angles = np.zeros((count, 3))
        order = [c[0].upper() for c in motion.channels[j] if c.lower().endswith("rotation")]
        if order == ["Z", "Y", "X"]:  # the rig's own order: the file's angles as they are
            first = col - len(motion.channels[j])
            rotation_columns = [(c, first + n) for n, c in enumerate(motion.channels[j])]
            column = {c[0].upper(): n for c, n in rotation_columns if c.lower().endswith("rotation")}
            for axis, letter in enumerate("XYZ"):
                angles[:, axis] = np.radians(motion.frames[:, column[letter]])
        elif has_rotation:
            angles = euler_xyz_track(rot, np.zeros(3))
        rotations = (_keys(frames, angles[:, 0]), _keys(frames, angles[:, 1]), _keys(frames, angles[:, 2]))
        translation = None
        base = motion.offsets[j]
        off = [c is not None and (c.animated or abs(c.value - base[a]) > 1e-6 * max(1.0, abs(base[a])))
               for a, c in enumerate(pos)]  # fmt: skip
        if any(off):  # position channels that only repeat the offset (Blender writes them) are no motion
            # a position channel replaces the offset on its axis (BVH); the others keep it
            translation = tuple(c if c is not None else Channel(float(base[a])) for a, c in enumerate(pos))
        offset = motion.offsets[j]
        moved = None if translation is None else (translation[0], translation[1], translation[2])
        xyz = (float(offset[0]), float(offset[1]), float(offset[2]))
        joints.append(Joint(name, motion.parents[j], xyz, rotations, translation=moved))
    rig = Rig(tuple(joints))
    seen: set[str] = set()
    for jt in rig.joints:
        if jt.name in seen:
            raise InputError(source, "HIERARCHY", f"joint name {jt.name!r} appears twice")
        seen.add(jt.name)
    height = rig.size()
    meters = 1.0
    for limit, unit, label in _UNIT_GUESSES:
        if height > limit:
            meters = unit
            warnings.append(f"{source}: the skeleton is {height:.3g} units tall: taking its units as {label}")
            break
    fps = 1.0 / motion.frame_time
    if abs(fps - round(fps)) < 1e-4 * fps:  # Frame Time is written to a few digits (.0083333)
        fps = float(round(fps))
    scene = Scene(
        rig=rig, min_frame=1.0, max_frame=float(max(count, 2)), fps=fps,
        settings=Settings(meters_per_unit=meters, root=default_root(rig)), name=Path(path).stem,
    )  # fmt: skip
    return scene, warnings


def _keys(frames: FloatArray, values: FloatArray) -> Channel:
    if len(values) < 2 or np.ptp(values) <= 1e-12:
        return Channel(float(values[0]))
    return Channel(0.0, auto_tangents(frames, values, "spline"))
