"""Maya .anim (animImportExport ASCII, version 1.1): read, import onto a rig, export.

Tangent convention (the reading of Autodesk's devkit evaluator ``animEngine`` and of ``MFnAnimCurve``):
a fixed tangent is stored as an angle ``a`` (in the file's ``angularUnit``) and a weight ``w``; its handle
offset from the key is ``w * (cos a, sin a)`` with x in **seconds** and y in the curve's **internal
unit**: radians for angular curves, centimetres for linear curves, the value itself for unitless ones,
whatever the file's ``angularUnit`` / ``linearUnit`` say (those convert key values only). The Bezier
control points of a segment sit at key + offset (out tangent) and next key - offset (in tangent): the
devkit's tangent vector is ``3 * w * (cos a, sin a)``, a third of which is the control point. On a
non-weighted curve only the direction counts: the control points lie a third of the segment away in
time along that direction.

- Export writes weighted curves with ``fixed`` tangents, so each key's ``(theta, t_b, t_f)`` becomes
  its in/out angle and weight exactly (to float precision, through unit conversions); a key with
  broken tangents writes its own in and out angles and the tangents unlocked (``tanLock`` 0), an
  aligned key locked (1).
- Import honours time units (game, film, pal, ntsc, show, palf, ntscf, sec, ... and ``Nfps``),
  angular units (deg, rad, min, sec) and linear units; fixed tangents map back exactly, and each side
  of a key is read on its own: ``linear`` takes the slope towards its neighbour, ``flat`` zero, the
  smooth kinds (auto, spline, clamped, plateau, ...) the closest smooth slope (a warning; step ones
  are drawn flat, a warning). A key whose tangents are unlocked (``tanLock`` 0), or whose two sides
  differ (linear tangents between segments of different slope), keeps them broken.
  ``rotate.rotateX|Y|Z`` of a joint map to its rot channels,
  ``translate.translateX|Y|Z`` of an IK handle to its target and of a joint to its translation
  channels (a travelling joint, both ways, in its parent's frame); other attributes are reported
  and skipped.
- Time: a file frame F at the file's rate is ``(F - 1) / rate`` seconds, and second s is scene frame
  ``1 + s * fps`` (frame 1 is time 0 in every format optimo-rt reads or writes); at equal rates frames
  are kept as they are. Keys that land outside the scene's frame range are reported.
- ``anim`` lines carry the node's depth in the exported hierarchy, its child count and the attribute's
  index on the node (as Maya writes them), nodes in depth-first order (what paste by hierarchy walks).

Problems are :class:`InputError` naming the file and the line.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from optimo_rt.errors import InputError
from optimo_rt.io.atomic import write_text_atomic
from optimo_rt.io.names import export_names
from optimo_rt.model.curves import (
    BROKEN,
    KEY_WIDTH,
    T_B,
    T_F,
    THETA,
    THETA_IN,
    Channel,
    FloatArray,
    T,
    V,
    in_angle,
    slope_angle,
    validate_keys,
)
from optimo_rt.model.limits import MAX_FPS, MIN_FPS
from optimo_rt.model.rig import Rig
from optimo_rt.model.scene import ChannelRef, Scene

TIME_UNITS = {
    "game": 15.0, "film": 24.0, "pal": 25.0, "ntsc": 30.0, "show": 48.0, "palf": 50.0, "ntscf": 60.0,
    "hour": 1.0 / 3600.0, "min": 1.0 / 60.0, "sec": 1.0, "millisec": 1000.0,
}  # fmt: skip
ANGULAR_UNITS = {"rad": 1.0, "deg": math.pi / 180.0, "min": math.pi / 10800.0, "sec": math.pi / 648000.0}
LINEAR_UNITS = {"mm": 0.001, "cm": 0.01, "m": 1.0, "km": 1000.0, "in": 0.0254, "ft": 0.3048, "yd": 0.9144,
                "mi": 1609.344}  # fmt: skip
TANGENT_TYPES = {"global", "fixed", "linear", "flat", "step", "stepnext", "slow", "fast", "spline", "clamped",
                 "plateau", "auto"}  # fmt: skip
_SAME_ANGLE = 1e-9  # radians: a locked key's two sides closer than this are one angle
_ROT = {"rotateX": 0, "rotateY": 1, "rotateZ": 2}
_POS = {"translateX": 0, "translateY": 1, "translateZ": 2}


@dataclass
class AnimKey:
    time: float  # in the file's time unit
    value: float  # in the curve's output unit
    tin: str
    tout: str
    in_angle: float | None = None  # the file's angular unit
    in_weight: float | None = None
    out_angle: float | None = None
    out_weight: float | None = None
    locked: bool = True  # tanLock: in and out tangents turn together (0: broken tangents)
    line: int = 0


@dataclass
class AnimCurve:
    node: str
    attribute: str  # e.g. "rotateX"
    path: str  # e.g. "rotate.rotateX"
    output: str = "unitless"  # linear | angular | unitless
    weighted: bool = False
    keys: list[AnimKey] = field(default_factory=list)
    line: int = 0


@dataclass
class AnimFile:
    path: str
    version: str
    time_unit: str
    fps: float
    linear_unit: str
    angular_unit: str
    start: float | None
    end: float | None
    curves: list[AnimCurve]
    nodes: list[str]  # every node named, animated or not


def _fps_of(unit: str) -> float | None:
    if unit in TIME_UNITS:
        return TIME_UNITS[unit]
    if unit.endswith("fps"):
        try:
            v = float(unit[:-3])
        except ValueError:
            return None
        return v if MIN_FPS <= v <= MAX_FPS else None
    return None


def read_anim(path: str | Path) -> AnimFile:
    """Parse a .anim file (no rig needed)."""
    p = Path(path)
    source = str(p)
    try:
        text = p.read_text(encoding="utf-8", errors="strict")
    except FileNotFoundError:
        raise InputError(source, "", "no such file") from None
    except UnicodeDecodeError as e:
        raise InputError(source, f"byte {e.start}", "not a text file") from None
    header: dict[str, str] = {}
    curves: list[AnimCurve] = []
    nodes: list[str] = []
    current: AnimCurve | None = None
    in_data = in_keys = False
    last_line = 0
    for n, raw in enumerate(text.splitlines(), start=1):
        last_line = n
        line = raw.split("//")[0].split("#")[0].strip()
        if not line:
            continue
        where = f"line {n}"
        if line.endswith("{"):
            word = line[:-1].strip()
            if word == "animData":
                if current is None or in_data:
                    raise InputError(source, where, "animData without an anim line before it")
                in_data = True
            elif word == "keys":
                if not in_data or in_keys:
                    raise InputError(source, where, "keys outside an animData block")
                in_keys = True
            else:
                raise InputError(source, where, f"unexpected block {word!r}")
            continue
        if line == "}":
            if in_keys:
                in_keys = False
            elif in_data:
                in_data = False
                current = None
            else:
                raise InputError(source, where, "unmatched '}'")
            continue
        if not line.endswith(";"):
            raise InputError(source, where, "a line must end with ';'")
        words = line[:-1].split()
        if not words:
            raise InputError(source, where, "an empty statement (';' alone)")
        if in_keys:
            assert current is not None
            current.keys.append(_key(words, source, n))
            continue
        if in_data:
            assert current is not None
            if words[0] == "output" and len(words) == 2:
                current.output = words[1]
            elif words[0] == "weighted" and len(words) == 2:
                current.weighted = words[1] == "1"
            continue  # input, pre/postInfinity: constant holds are what optimo-rt draws
        if words[0] == "anim":
            if len(words) == 5:  # anim node leaf child attr: a node with no curve here
                nodes.append(words[1])
                current = None
            elif len(words) == 7:
                nodes.append(words[3])
                current = AnimCurve(node=words[3], attribute=words[2], path=words[1], line=n)
                curves.append(current)
            else:
                raise InputError(source, where, f"an anim line has 4 or 6 fields, got {len(words) - 1}")
            continue
        if len(words) == 2:
            header[words[0]] = words[1]
            continue
        raise InputError(source, where, f"unexpected line {raw.strip()!r}")
    if in_keys or in_data:
        raise InputError(source, f"line {last_line}", "the file ends inside a block (truncated?)")
    if "animVersion" not in header:
        raise InputError(source, "line 1", "not a .anim file: no animVersion line")
    time_unit = header.get("timeUnit", "film")
    fps = _fps_of(time_unit)
    if fps is None:
        raise InputError(source, _header_line(text, "timeUnit"), f"unknown time unit {time_unit!r}")
    angular = header.get("angularUnit", "deg")
    if angular not in ANGULAR_UNITS:
        raise InputError(source, _header_line(text, "angularUnit"), f"unknown angular unit {angular!r}")
    linear = header.get("linearUnit", "cm")
    if linear not in LINEAR_UNITS:
        raise InputError(source, _header_line(text, "linearUnit"), f"unknown linear unit {linear!r}")
    for c in curves:
        if not c.keys:
            raise InputError(source, f"line {c.line}", f"{c.node}.{c.attribute} has no keys")
    version = header["animVersion"]
    if not re.fullmatch(r"\d+(\.\d+)*", version):
        where = _header_line(text, "animVersion")
        raise InputError(source, where, f"animVersion must be a version number, got {version!r}")
    start, end = (_header_time(text, header, word, source) for word in ("startTime", "endTime"))
    if start is not None and end is not None and start > end:
        where = _header_line(text, "endTime")
        raise InputError(source, where, f"endTime {end:g} is before startTime {start:g}")
    return AnimFile(source, version, time_unit, fps, linear, angular, start, end, curves, nodes)


def _header_time(text: str, header: dict[str, str], word: str, source: str) -> float | None:
    if word not in header:
        return None
    try:
        value = float(header[word])
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        where = _header_line(text, word)
        raise InputError(source, where, f"{word} must be a finite number, got {header[word]!r}")
    return value


def _header_line(text: str, word: str) -> str:
    for n, line in enumerate(text.splitlines(), start=1):
        if line.strip().startswith(word):
            return f"line {n}"
    return ""


def _key(words: list[str], source: str, n: int) -> AnimKey:
    where = f"line {n}"
    if len(words) < 7:
        raise InputError(source, where, f"a key needs at least 7 fields, got {len(words)}")
    try:
        time, value = float(words[0]), float(words[1])
    except ValueError:
        raise InputError(
            source, where, f"key time and value must be numbers: {words[0]!r} {words[1]!r}"
        ) from None
    if not (math.isfinite(time) and math.isfinite(value)):
        raise InputError(source, where, "key time and value must be finite")
    tin, tout = words[2], words[3]
    for t in (tin, tout):
        if t not in TANGENT_TYPES:
            raise InputError(source, where, f"unknown tangent type {t!r}")
    rest = words[7:]
    key = AnimKey(time, value, tin, tout, locked=words[4] != "0", line=n)
    try:
        if tin == "fixed":
            key.in_angle, key.in_weight = float(rest[0]), float(rest[1])
            rest = rest[2:]
        if tout == "fixed":
            key.out_angle, key.out_weight = float(rest[0]), float(rest[1])
    except (IndexError, ValueError):
        raise InputError(source, where, "a fixed tangent needs its angle and weight") from None
    for x in (key.in_angle, key.in_weight, key.out_angle, key.out_weight):
        if x is not None and not math.isfinite(x):
            raise InputError(source, where, "a tangent's angle and weight must be finite")
    return key


# -- import -------------------------------------------------------------------------------------------
def _side_slope(k: int, t: FloatArray, v: FloatArray, kind: str, side: str) -> tuple[float, str | None]:
    """Slope (value per frame) of one side (``"in"`` or ``"out"``) of key ``k`` whose tangent there is
    of the non-fixed ``kind``, and the warning when it is approximate."""
    n = len(t)
    prev = float((v[k] - v[k - 1]) / (t[k] - t[k - 1])) if k > 0 else None
    nxt = float((v[k + 1] - v[k]) / (t[k + 1] - t[k])) if k + 1 < n else None
    if kind in ("flat", "step", "stepnext"):
        return 0.0, None if kind == "flat" else "step tangents have no Bezier form: drawn flat"
    if kind == "linear":  # towards the neighbour on this side (the one there is, at an end)
        near, far = (prev, nxt) if side == "in" else (nxt, prev)
        return (near if near is not None else far if far is not None else 0.0), None
    # spline, auto, clamped, plateau, slow, fast, global: a smooth slope through the neighbours;
    # for the clamping kinds flat at a local extremum; at an end, a spline points at its one neighbour
    # (the devkit's rule), the others are flat
    slope = 0.0
    if kind == "spline" and (prev is None) != (nxt is None):
        slope = prev if prev is not None else nxt  # type: ignore[assignment]
    elif prev is not None and nxt is not None:
        slope = float((v[k + 1] - v[k - 1]) / (t[k + 1] - t[k - 1]))
        if kind in ("auto", "clamped", "plateau") and prev * nxt <= 0:
            slope = 0.0
    return slope, None if kind == "spline" else f"{kind} tangents approximated by smooth handles"


def file_frame_to_scene(time: float | FloatArray, file_fps: float, scene_fps: float) -> FloatArray:
    """Scene frames of file frames: frame 1 is time 0 on both sides."""
    return np.asarray(1.0 + (np.asarray(time, dtype=np.float64) - 1.0) / file_fps * scene_fps)


def internal_scale(output: str, meters_per_unit: float) -> float:
    """Scene units per internal unit of a curve (tangent y): radians, centimetres, or the value itself."""
    if output == "linear":
        return LINEAR_UNITS["cm"] / meters_per_unit
    return 1.0


# attributes optimo-rt does not animate, and the value at which skipping their curve loses nothing
_AT_REST = {"scaleX": 1.0, "scaleY": 1.0, "scaleZ": 1.0, "visibility": 1.0}
_PAST_NEIGHBOUR = "weighted tangent handles reaching past the neighbouring key, drawn as written"


def curve_keys(
    curve: AnimCurve, anim: AnimFile, scene_fps: float, value_scale: float, tangent_scale: float = 1.0
) -> tuple[FloatArray, list[tuple[int, str]]]:
    """Scene keys (K, 7) of a curve: frames at ``scene_fps``, values times ``value_scale``, tangent
    offsets' y (internal units) times ``tangent_scale``; broken where the file's tangents are unlocked
    or its two sides differ. With them, each approximation met: (file line, what was approximated)."""
    keys = curve.keys
    t = file_frame_to_scene(np.array([k.time for k in keys]), anim.fps, scene_fps)
    v = np.array([k.value for k in keys]) * value_scale
    out = np.zeros((len(keys), KEY_WIDTH))
    out[:, T], out[:, V] = t, v
    notes: list[tuple[int, str]] = []
    ang = ANGULAR_UNITS[anim.angular_unit]
    for k, key in enumerate(keys):
        gap_prev = t[k] - t[k - 1] if k > 0 else (t[k + 1] - t[k] if k + 1 < len(t) else 1.0)
        gap_next = t[k + 1] - t[k] if k + 1 < len(t) else gap_prev
        lengths = {"in": gap_prev / 3.0, "out": gap_next / 3.0}
        angles: dict[str, float] = {}
        for side, kind, angle, weight in (
            ("in", key.tin, key.in_angle, key.in_weight),
            ("out", key.tout, key.out_angle, key.out_weight),
        ):
            if kind == "fixed" and angle is not None and weight is not None:
                a = angle * ang
                x, y = weight * math.cos(a), weight * math.sin(a)  # seconds, internal units
                angles[side] = math.atan2(y * tangent_scale, x * scene_fps)
                if curve.weighted:
                    lengths[side] = x * scene_fps
                    reach = gap_prev if side == "in" else gap_next
                    if lengths[side] > reach * (1.0 + 1e-9) and (key.line, _PAST_NEIGHBOUR) not in notes:
                        notes.append((key.line, _PAST_NEIGHBOUR))
            else:
                slope, note = _side_slope(k, t, v, kind, side)
                angles[side] = float(slope_angle(slope))
                if note and (key.line, note) not in notes:
                    notes.append((key.line, note))
        out[k, THETA], out[k, THETA_IN] = angles["out"], angles["in"]
        out[k, T_B], out[k, T_F] = -lengths["in"], lengths["out"]
        # locked tangents written through unit conversions differ by rounding only: one angle
        out[k, BROKEN] = float(not key.locked or abs(angles["in"] - angles["out"]) > _SAME_ANGLE)
    return out, notes


def import_anim(anim: AnimFile, scene: Scene, warn: list[str] | None = None) -> Scene:
    """``scene`` with the curves of ``anim`` on its joints (rotations) and IK handles (translations)."""
    rig = scene.rig
    notes = warn if warn is not None else []
    written = export_names(scene.owner_names(), "anim")  # a name with a space was exported escaped
    joints: dict[str, int] = {}
    handles: dict[str, int] = {}
    for i, j in enumerate(rig.joints):
        joints[j.name] = joints[written[j.name]] = i
    for i, h in enumerate(rig.ik_handles):
        handles[h.name] = handles[written[h.name]] = i
    unknown = [c for c in anim.curves if c.node not in joints and c.node not in handles]
    if unknown:
        names = sorted({c.node for c in unknown})
        raise InputError(
            anim.path, f"line {unknown[0].line}",
            f"node(s) {', '.join(names)} not in the rig (it has {', '.join(rig.names[:12])}"
            + (", ..." if len(rig.names) > 12 else "") + ")",
        )  # fmt: skip
    skipped: dict[str, int] = {}
    late: list[tuple[str, int, int]] = []
    approximated: dict[str, tuple[int, set[str], int]] = {}  # what -> (keys, curves, first line)
    out = scene
    ang = ANGULAR_UNITS[anim.angular_unit]
    lin = LINEAR_UNITS[anim.linear_unit] / scene.settings.meters_per_unit
    for c in anim.curves:
        moving_joint = c.node in joints  # a joint's translate: channels that travel (root or not)
        ref: ChannelRef | None = None
        if c.node in joints and c.attribute in _ROT:
            ref = ChannelRef("joint", joints[c.node], _ROT[c.attribute])
            scale = ang if c.output in ("angular", "unitless") else 1.0
            tangent = 1.0  # radians
        elif c.node in handles and c.attribute in _POS:
            ref = ChannelRef("ik", handles[c.node], _POS[c.attribute])
            scale = lin
            tangent = internal_scale("linear", scene.settings.meters_per_unit)
        elif moving_joint and c.attribute in _POS:
            scale = lin
            tangent = internal_scale("linear", scene.settings.meters_per_unit)
        else:
            rest = _AT_REST.get(c.attribute)
            if rest is None or any(abs(k.value - rest) > 1e-9 for k in c.keys):  # else nothing is lost
                skipped[c.attribute] = skipped.get(c.attribute, 0) + 1
            continue
        keys, key_notes = curve_keys(c, anim, scene.fps, scale, tangent)
        outside = (keys[:, 0] < scene.min_frame - 1e-9) | (keys[:, 0] > scene.max_frame + 1e-9)
        if outside.any():
            late.append((f"{c.node}.{c.attribute}", int(outside.sum()), len(keys)))
        for line, what in key_notes:
            n, curves, first_line = approximated.get(what, (0, set(), line))
            approximated[what] = (n + 1, curves | {f"{c.node}.{c.attribute}"}, min(first_line, line))
        if len(keys) > 1:
            validate_keys(keys, anim.path, f"line {c.line}")
        channel = Channel(float(keys[0, 1])) if len(keys) == 1 else Channel(0.0, keys)
        if ref is None:
            out = _with_translation(out, joints[c.node], _POS[c.attribute], channel)
        else:
            out = out.with_channel(ref, channel)
    for what, (n, curves, first_line) in approximated.items():  # once per kind, with a count
        notes.append(
            f"{anim.path}: line {first_line}: {what} ({n} key(s) on {len(curves)} curve(s), the first here)"
        )
    if late:
        first = ", ".join(f"{name} ({n} of {k})" for name, n, k in late[:4])
        notes.append(
            f"{anim.path}: keys outside the scene's frames {scene.min_frame:g}..{scene.max_frame:g} "
            f"(the file is at {anim.fps:g} fps, the scene at {scene.fps:g}): {first}"
            + (f" and {len(late) - 4} more curves" if len(late) > 4 else "")
        )
    if skipped:
        kinds = ", ".join(f"{attr} {count}" for attr, count in sorted(skipped.items()))
        notes.append(
            f"{anim.path}: {sum(skipped.values())} curve(s) that move skipped ({kinds}): optimo-rt rigs "
            "animate rotations, translations and IK targets"
        )
    return out


def _with_translation(scene: Scene, joint: int, axis: int, channel: Channel) -> Scene:
    j = scene.rig.joints[joint]
    moved = list(j.translation or (Channel(j.offset[0]), Channel(j.offset[1]), Channel(j.offset[2])))
    moved[axis] = channel
    joints = list(scene.rig.joints)
    joints[joint] = replace(j, translation=(moved[0], moved[1], moved[2]))
    return replace(scene, rig=Rig(tuple(joints), scene.rig.ik_handles))


# -- export -------------------------------------------------------------------------------------------
def time_unit_for(fps: float) -> str:
    for name, rate in TIME_UNITS.items():
        if abs(rate - fps) < 1e-9 and rate >= 1.0:
            return name
    return f"{fps:g}fps"


def _fmt(x: float) -> str:
    return repr(float(x))


def _depth(rig: Rig, i: int) -> int:
    d = 0
    while rig.joints[i].parent >= 0:
        i = rig.joints[i].parent
        d += 1
    return d


def _depth_first(rig: Rig) -> list[int]:
    order: list[int] = []
    stack = [i for i, j in enumerate(rig.joints) if j.parent < 0][::-1]
    while stack:
        i = stack.pop()
        order.append(i)
        stack.extend(rig.children(i)[::-1])
    return order


def dumps_anim(scene: Scene, angular_unit: str = "deg", linear_unit: str = "cm") -> str:
    """Weighted curves with fixed tangents for every animated rotation and IK target of ``scene``."""
    fps = scene.fps
    ang = ANGULAR_UNITS[angular_unit]
    lin = scene.settings.meters_per_unit / LINEAR_UNITS[linear_unit]
    lines = [
        "animVersion 1.1;",
        "mayaVersion optimo-rt;",
        f"timeUnit {time_unit_for(fps)};",
        f"linearUnit {linear_unit};",
        f"angularUnit {angular_unit};",
        f"startTime {_fmt(scene.min_frame)};",
        f"endTime {_fmt(scene.max_frame)};",
    ]
    rig = scene.rig
    ik = rig.ik_joints()
    name = export_names(scene.owner_names(), "anim")  # Maya names hold no space (see io/names.py)
    # (node, depth, children, [(path, attr, output, channel, value scale, tangent y scale)])
    Curve = tuple[str, str, str, Channel, float, float]
    nodes: list[tuple[str, int, int, list[Curve]]] = []
    to_cm = scene.settings.meters_per_unit / LINEAR_UNITS["cm"]
    for i in _depth_first(rig):
        j = rig.joints[i]
        curves: list[Curve] = [
            (f"rotate.{attr}", attr, "angular", j.channels[axis], 1.0 / ang, 1.0)
            for axis, attr in enumerate(("rotateX", "rotateY", "rotateZ"))
            if j.channels[axis].animated and i not in ik
        ]
        if j.translation is not None:  # a travelling root (mocap)
            curves += [
                (f"translate.{attr}", attr, "linear", j.translation[axis], lin, to_cm)
                for axis, attr in enumerate(("translateX", "translateY", "translateZ"))
                if j.translation[axis].animated
            ]
        nodes.append((name[j.name], _depth(rig, i), len(rig.children(i)), curves))
    for h in rig.ik_handles:
        curves = [
            (f"translate.{attr}", attr, "linear", h.channels[axis], lin, to_cm)
            for axis, attr in enumerate(("translateX", "translateY", "translateZ"))
            if h.channels[axis].animated
        ]
        nodes.append((name[h.name], 0, 0, curves))
    for node, depth, children, curves in nodes:
        if not curves:
            lines.append(f"anim {node} {depth} {children} 0;")
        for index, (path, attr, output, channel, scale, tangent) in enumerate(curves):
            lines += [f"anim {path} {attr} {node} {depth} {children} {index};", "animData {"]
            lines += ["  input time;", f"  output {output};", "  weighted 1;"]
            lines += ["  preInfinity constant;", "  postInfinity constant;", "  keys {"]
            for row in channel.keys:
                t, v, tb, tf = row[T], row[V], row[T_B], row[T_F]
                # slopes in internal units per frame; offsets in seconds, internal units (pointing forward)
                in_slope, out_slope = math.tan(float(in_angle(row))) * tangent, math.tan(row[THETA]) * tangent
                in_x, in_y = -tb / fps, -tb * in_slope
                out_x, out_y = tf / fps, tf * out_slope
                in_a, in_w = math.atan2(in_y, in_x) / ang, math.hypot(in_x, in_y)
                out_a, out_w = math.atan2(out_y, out_x) / ang, math.hypot(out_x, out_y)
                lock = 0 if row[BROKEN] else 1
                lines.append(
                    f"    {_fmt(t)} {_fmt(v * scale)} fixed fixed {lock} 0 0 "
                    f"{_fmt(in_a)} {_fmt(in_w)} {_fmt(out_a)} {_fmt(out_w)};"
                )
            lines += ["  }", "}"]
    return "\n".join(lines) + "\n"


def save_anim(scene: Scene, path: str | Path) -> None:
    write_text_atomic(path, dumps_anim(scene))


def describe(anim: AnimFile) -> str:
    """What ``optimo-rt info FILE.anim`` prints."""
    out = [
        f"{anim.path}: animVersion {anim.version}, time {anim.time_unit} ({anim.fps:g} fps), "
        f"angles {anim.angular_unit}, lengths {anim.linear_unit}"
        + (
            f", frames {anim.start:g}..{anim.end:g}"
            if anim.start is not None and anim.end is not None
            else ""
        ),
        f"{len(set(anim.nodes))} nodes, {len(anim.curves)} curves, "
        f"{sum(len(c.keys) for c in anim.curves)} keys",
    ]
    for node in dict.fromkeys(anim.nodes):
        curves = [c for c in anim.curves if c.node == node]
        if not curves:
            out.append(f"  {node}: no curves")
            continue
        out.append(f"  {node}:")
        for c in curves:
            kinds = sorted({k.tin for k in c.keys} | {k.tout for k in c.keys})
            times = f"{c.keys[0].time:g}..{c.keys[-1].time:g}"
            weighted = "weighted" if c.weighted else "non-weighted"
            kind_list = ", ".join(kinds)
            row = f"    {c.attribute:12s} {len(c.keys):3d} keys  {times:12s} {c.output:9s}"
            out.append(f"{row} {weighted}, {kind_list}")
    return "\n".join(out)
