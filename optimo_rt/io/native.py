"""optimo-rt's own scene format: versioned JSON holding rig, curves and optimization settings.

{"format": "optimo-rt-scene", "version": 1, "name", "frames": {"min", "max", "fps"},
 "joints": [{"name", "parent", "offset", "channels": {"rot_x": {"value", "keys"}, ...},
             "limits": {"rot_z": [lo, hi], ...},   (optional: the joint's own limits, radians)
             "translation": {"pos_x": {"value", "keys"}, ...}}],   (optional: in the parent's frame)
 (a key: [t, v, theta, t_b, t_f], or [t, v, theta_out, t_b, t_f, theta_in] with broken tangents)
 "ik_handles": [{"name", "root", "end_effector", "channels": {"pos_x": ...}}],
 "settings": {..., "root": "fixed" | "free",
              "physics": {"residual", "sliding", "ground", "residual_kernels": [{"center", "sigma"}]},
              "contacts": {"ground_height", "friction",   (optional: none)
                           "points": [{"name", "joint", "offset", "schedule": [[start, end], ...]}]}}}
Joints are listed parent before child; ``parent`` is a name or null.
"""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path
from typing import Any

from optimo_rt.io.channels import check_rig, ik_handle, joint, key_rows, read_keys
from optimo_rt.io.jsondoc import Node
from optimo_rt.model.contacts import (
    DEFAULT_FRICTION,
    MAX_FRICTION,
    ContactInterval,
    ContactPoint,
    Contacts,
    schedule_problem,
)
from optimo_rt.model.curves import Channel
from optimo_rt.model.rig import (
    NO_LIMITS,
    POSITION_CHANNELS,
    ROTATION_CHANNELS,
    Joint,
    JointLimit,
    Limits3,
    Rig,
)
from optimo_rt.model.rules import count_problem, kernel_problem, weight_problem
from optimo_rt.model.scene import (
    DEFAULT_REGULARIZATION,
    ROOT_MODES,
    CharacterRef,
    Kernel,
    PhysicsWeights,
    Scene,
    Settings,
    Weights,
)
from optimo_rt.model.terms import TermSpec

FORMAT = "optimo-rt-scene"
VERSION = 1


def looks_like_native(doc: Any) -> bool:
    return isinstance(doc, dict) and doc.get("format") == FORMAT


def _channel_doc(c: Channel) -> dict[str, Any]:
    return {"value": c.value, "keys": key_rows(c)}


def _channels(node: Node, names: tuple[str, ...]) -> list[Channel]:
    out = []
    for axis in names:
        if node.has(axis):
            c = node.get(axis)
            out.append(Channel(c.get_or("value", 0.0).number(), read_keys(c.get_or("keys", []), broken=True)))
        else:
            out.append(Channel())
    return out


def weights_doc(w: Weights) -> dict[str, Any]:
    return {
        "regularization": w.regularization,
        "joint_regularization": dict(w.joint_regularization),
        "kernels": [{"center": k.center, "sigma": k.sigma} for k in w.kernels],
    }


def settings_doc(s: Settings) -> dict[str, Any]:
    return {
        "weights": weights_doc(s.weights),
        "selected": list(s.selected),
        "gravity": list(s.gravity),
        "seconds_per_frame": s.seconds_per_frame,
        "samples_per_frame": s.samples_per_frame,
        "meters_per_unit": s.meters_per_unit,
        "max_evaluations": s.max_evaluations,
        "torque_weight": s.torque_weight,
        "terms": [term_doc(t) for t in s.terms],
        "joint_limits": s.joint_limits,
        "keep_keyed_extent": s.keep_keyed_extent,
        "root": s.root,
        "physics": physics_doc(s.physics),
        **({"contacts": contacts_doc(s.contacts)} if s.contacts != Contacts() else {}),
    }


def physics_doc(p: PhysicsWeights) -> dict[str, Any]:
    return {
        "residual": p.residual,
        "sliding": p.sliding,
        "ground": p.ground,
        "residual_kernels": [{"center": k.center, "sigma": k.sigma} for k in p.residual_kernels],
    }


def read_physics(node: Node) -> PhysicsWeights:
    """``settings.physics`` (absent: the defaults)."""
    d = PhysicsWeights()
    kernels = tuple(_kernel(k) for k in node.get_or("residual_kernels", []).items())
    return PhysicsWeights(
        residual=_weight(node.get_or("residual", d.residual)),
        sliding=_weight(node.get_or("sliding", d.sliding)),
        ground=_weight(node.get_or("ground", d.ground)),
        residual_kernels=kernels,
    )


def contacts_doc(c: Contacts) -> dict[str, Any]:
    return {
        "ground_height": c.ground_height,
        "friction": c.friction,
        "points": [
            {"name": p.name, "joint": p.joint, "offset": list(p.offset),
             "schedule": [[iv.start, iv.end] for iv in s]}
            for p, s in zip(c.points, c.intervals, strict=True)
        ],
    }  # fmt: skip


def read_contacts(node: Node, joints: set[str]) -> Contacts:
    """``settings.contacts`` (absent: none): points on joints of the rig, their schedules in order."""
    if node.value is None:
        return Contacts()
    friction = node.get_or("friction", DEFAULT_FRICTION)
    if not 0.0 <= friction.number() <= MAX_FRICTION:
        raise friction.fail(f"a friction coefficient is from 0 to {MAX_FRICTION:g}, got {friction.value}")
    points, schedule = [], []
    names: set[str] = set()
    for pn in node.get_or("points", []).items():
        name = pn.get("name").string()
        if name in names:
            raise pn.get("name").fail(f"another contact point is named {name!r}")
        names.add(name)
        joint_node = pn.get("joint")
        if joint_node.string() not in joints:
            raise joint_node.fail(f"{joint_node.string()!r} is no joint of the rig")
        x, y, z = pn.get("offset").vector(3)
        points.append(ContactPoint(name, joint_node.string(), (x, y, z)))
        intervals = []
        for iv in pn.get_or("schedule", []).items():
            start, end = iv.vector(2)
            intervals.append(ContactInterval(start, end))
        problem = schedule_problem(tuple(intervals))
        if problem:
            raise pn.get("schedule").fail(problem)
        schedule.append(tuple(intervals))
    ground = node.get_or("ground_height", 0.0).number()
    return Contacts(tuple(points), tuple(schedule), ground, friction.number())


def limits_doc(limits: Limits3 | None) -> dict[str, Any]:
    """A joint's own limits: ``{"limits": {"rot_z": [lo, hi]}}`` (radians), or nothing."""
    own = limits if limits is not None else NO_LIMITS
    found = {a: [x.lo, x.hi] for a, x in zip(ROTATION_CHANNELS, own, strict=True) if x is not None}
    return {"limits": found} if found else {}


def read_limits(node: Node) -> Limits3 | None:
    """A joint's ``limits`` (absent: none of its own)."""
    if node.value is None:
        return None
    for axis in node.obj():
        if axis not in ROTATION_CHANNELS:
            raise node.fail(f"limits names {axis!r}; a limit is on one of {', '.join(ROTATION_CHANNELS)}")
    own: list[JointLimit | None] = []
    for axis in ROTATION_CHANNELS:
        item = node.get_or(axis, None)
        if item.value is None:
            own.append(None)
            continue
        lo, hi = item.vector(2)
        if not lo < hi:
            raise item.fail(f"a limit is [lo, hi] with lo < hi (radians), got [{lo}, {hi}]")
        own.append(JointLimit(lo, hi))
    return None if all(x is None for x in own) else (own[0], own[1], own[2])


def _flag(node: Node, default: bool) -> bool:
    if node.value is None:
        return default
    if not isinstance(node.value, bool):
        raise node.fail(f"expected true or false, got {node.value!r}")
    return node.value


def term_doc(t: TermSpec) -> dict[str, Any]:
    d: dict[str, Any] = {"kind": t.kind, "weight": t.weight}
    if t.kind == "range":
        d.update(channel=t.channel, lo=t.lo, hi=t.hi)
    elif t.kind == "pose":
        d["frame"] = t.frame
    elif t.kind == "plugin":
        d["name"] = t.name
    return d


def read_term(node: Node) -> TermSpec:
    kind = node.get("kind").string()
    weight = _weight(node.get_or("weight", 1.0))
    if kind == "range":
        lo, hi = node.get("lo").number(), node.get("hi").number()
        if not lo < hi:
            raise node.fail(f"lo must be below hi, got {lo} and {hi}")
        return TermSpec("range", weight, channel=node.get("channel").string(), lo=lo, hi=hi)
    if kind == "pose":
        return TermSpec("pose", weight, frame=node.get("frame").number())
    if kind == "plugin":
        return TermSpec("plugin", weight, name=node.get("name").string())
    if kind == "jerk":
        return TermSpec("jerk", weight)
    raise node.get("kind").fail(f"unknown term kind {kind!r}")


def rig_doc(rig: Rig) -> dict[str, Any]:
    return {
        "joints": [
            {
                "name": j.name,
                "parent": rig.joints[j.parent].name if j.parent >= 0 else None,
                "offset": list(j.offset),
                "channels": {a: _channel_doc(c) for a, c in zip(ROTATION_CHANNELS, j.channels, strict=True)},
                **limits_doc(j.limits),
                **(
                    {}
                    if j.translation is None
                    else {
                        "translation": {
                            a: _channel_doc(c) for a, c in zip(POSITION_CHANNELS, j.translation, strict=True)
                        }
                    }
                ),
            }
            for j in rig.joints
        ],
        "ik_handles": [
            {
                "name": h.name,
                "root": h.root,
                "end_effector": h.end_effector,
                "channels": {a: _channel_doc(c) for a, c in zip(POSITION_CHANNELS, h.channels, strict=True)},
            }
            for h in rig.ik_handles
        ],
    }


def character_path(stored: str, scene_file: str | os.PathLike[str]) -> str:
    """The character file a scene names: an absolute path as it is; a relative one relative to the scene
    file's folder (as optimo-rt writes it), else, for a scene written before that, relative to the
    working folder where that file exists there. Where neither exists, the scene-relative path (the one
    an error then names)."""
    if os.path.isabs(stored):
        return stored
    beside = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(scene_file)), stored))
    if not os.path.exists(beside) and os.path.isfile(stored):
        return stored
    return beside


def stored_character_path(path: str, folder: str | os.PathLike[str] | None) -> str:
    """How a scene saved in ``folder`` names its character file: relative to that folder (the two travel
    together), absolute when no folder is known or no relative path leads there (another drive)."""
    target = os.path.abspath(path)
    if folder is None:
        return target
    try:
        return Path(os.path.relpath(target, os.path.abspath(folder))).as_posix()
    except ValueError:
        return target


def native_from_scene(scene: Scene, folder: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """The scene as a document to be saved in ``folder`` (the character's path is written relative to
    it; absolute where it is None)."""
    return {
        "format": FORMAT,
        "version": VERSION,
        "name": scene.name,
        "frames": {"min": scene.min_frame, "max": scene.max_frame, "fps": scene.fps},
        **rig_doc(scene.rig),
        "settings": settings_doc(scene.settings),
        "character": None
        if scene.character is None
        else {"gltf": stored_character_path(scene.character.path, folder), "skin": scene.character.skin},
        "original": None if scene.original is None else rig_doc(scene.original),
    }


def dumps_native(scene: Scene, folder: str | os.PathLike[str] | None = None) -> str:
    return json.dumps(native_from_scene(scene, folder), indent=1) + "\n"


def _kernel(k: Node) -> Kernel:
    center, sigma = k.get("center").number(), k.get("sigma").number()
    problem = kernel_problem(center, sigma)
    if problem:
        raise k.fail(problem)
    return Kernel(center, sigma)


def read_weights(node: Node, names: set[str]) -> Weights:
    joint_reg = {}
    jr = node.get_or("joint_regularization", {})
    for key in jr.obj():
        if key not in names:
            raise jr.fail(f"joint_regularization names {key!r}, which is no joint or IK handle of the rig")
        joint_reg[key] = _weight(jr.get(key))
    kernels = [_kernel(k) for k in node.get_or("kernels", []).items()]
    reg = node.get_or("regularization", DEFAULT_REGULARIZATION)
    return Weights(_weight(reg), joint_reg, tuple(kernels))


def _weight(node: Node) -> float:
    """A weight, held to the command line's rule for the same setting (:mod:`optimo_rt.model.rules`)."""
    value = node.number()
    problem = weight_problem(value)
    if problem:
        raise node.fail(problem)
    return value


def _count(node: Node) -> int:
    value = node.number()
    problem = count_problem(value)
    if problem:
        raise node.fail(problem)
    return int(value)


def read_settings(node: Node, names: set[str], joints: set[str]) -> Settings:
    """``settings``; ``names``: the rig's joints and IK handles, ``joints``: its joints."""
    selected = tuple(s.string() for s in node.get_or("selected", []).items())
    for s in selected:
        if s not in names:
            raise node.get("selected").fail(
                f"selected names {s!r}, which is no joint or IK handle of the rig"
            )
    spf = node.get_or("seconds_per_frame", None)
    samples = _count(node.get_or("samples_per_frame", 1))
    max_evals = _count(node.get_or("max_evaluations", Settings.max_evaluations))
    g = node.get_or("gravity", list(Settings.gravity)).vector(3)
    return Settings(
        weights=read_weights(node.get_or("weights", {}), names),
        selected=selected,
        gravity=(g[0], g[1], g[2]),
        seconds_per_frame=None if spf.value is None else spf.positive(),
        samples_per_frame=samples,
        meters_per_unit=node.get_or("meters_per_unit", 1.0).positive(),
        max_evaluations=max_evals,
        terms=tuple(read_term(t) for t in node.get_or("terms", []).items()),
        torque_weight=_weight(node.get_or("torque_weight", 1.0)),
        joint_limits=_flag(node.get_or("joint_limits", None), Settings.joint_limits),
        keep_keyed_extent=_flag(node.get_or("keep_keyed_extent", None), Settings.keep_keyed_extent),
        root=_root(node.get_or("root", Settings.root)),
        physics=read_physics(node.get_or("physics", {})),
        contacts=read_contacts(node.get_or("contacts", None), joints),
    )


def _root(node: Node) -> str:
    """``settings.root``: fixed (absent: a scene written before free roots) or free."""
    mode = node.string()
    if mode not in ROOT_MODES:
        raise node.fail(f"{mode!r} is no root mode: fixed or free")
    return mode


def read_rig(root: Node) -> Rig:
    joints: list[Joint] = []
    index: dict[str, int] = {}
    for jn in root.get("joints").items():
        name = jn.get("name").string()
        parent_node = jn.get_or("parent", None)
        if parent_node.value is None:
            parent = -1
        else:
            pname = parent_node.string()
            if pname not in index:
                raise parent_node.fail(f"parent {pname!r} is not listed before joint {name!r}")
            parent = index[pname]
        chans = _channels(jn.get_or("channels", {}), ROTATION_CHANNELS)
        index[name] = len(joints)
        joints.append(joint(name, parent, jn.get("offset").vector(3), chans))
        own = read_limits(jn.get_or("limits", None))
        if own is not None:
            joints[-1] = replace(joints[-1], limits=own)
        moved = jn.get_or("translation", None)
        if moved.value is not None:
            tr = _channels(moved, POSITION_CHANNELS)
            joints[-1] = replace(joints[-1], translation=(tr[0], tr[1], tr[2]))
    if not joints:
        raise root.get("joints").fail("a scene needs at least one joint")
    handles = []
    for hn in root.get_or("ik_handles", []).items():
        chans = _channels(hn.get_or("channels", {}), POSITION_CHANNELS)
        handles.append(
            ik_handle(
                hn.get("name").string(), hn.get("root").string(), hn.get("end_effector").string(), chans
            )
        )
    rig = Rig(tuple(joints), tuple(handles))
    check_rig(rig, root)
    return rig


def scene_from_native(doc: Any, source: str) -> Scene:
    root = Node(doc, source)
    version = root.get("version").integer()
    if version > VERSION:
        raise root.get("version").fail(
            f"scene format version {version} is newer than this optimo-rt reads ({VERSION}); update optimo-rt"
        )
    rig = read_rig(root)
    frames = root.get("frames")
    lo, hi = frames.get("min").number(), frames.get("max").number()
    if not hi > lo:
        raise frames.get("max").fail(f"max ({hi}) must be greater than min ({lo})")
    names = set(rig.names) | {h.name for h in rig.ik_handles}
    settings = read_settings(root.get_or("settings", {}), names, set(rig.names))
    char = root.get_or("character", None)
    character = None
    if char.value is not None:
        stored = char.get("gltf").string()
        character = CharacterRef(character_path(stored, source), char.get_or("skin", 0).integer())
    original = None
    orig_node = root.get_or("original", None)
    if orig_node.value is not None:
        original = read_rig(orig_node)
        if [j.name for j in original.joints] != rig.names or [j.parent for j in original.joints] != [
            j.parent for j in rig.joints
        ]:
            raise orig_node.fail("the original motion's rig does not match the scene's")
    return Scene(
        original=original,
        character=character,
        rig=rig,
        min_frame=lo,
        max_frame=hi,
        fps=frames.get("fps").positive(),
        settings=settings,
        name=root.get_or("name", "untitled").string(),
    )
