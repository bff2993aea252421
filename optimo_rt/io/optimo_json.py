"""The original OptiMo scene format (JSON), import and export.

A nested joint tree (``joints``: name, offset, rot_x/rot_y/rot_z as ``{var, curve}``, children),
``ik_handlers`` with pos_x/pos_y/pos_z target curves, ``min_frame``, ``max_frame``,
``frames_per_second``. Keys are ``[t, v, theta, t_b, t_f]``; export writes them back bit for bit.
"""

from __future__ import annotations

from typing import Any

from optimo_rt.errors import ExportError
from optimo_rt.io.channels import check_rig, ik_handle, joint, key_rows, read_keys
from optimo_rt.io.jsondoc import Node, dumps_json
from optimo_rt.model.curves import Channel
from optimo_rt.model.rig import POSITION_CHANNELS, ROTATION_CHANNELS, Joint, Rig
from optimo_rt.model.scene import Scene, Settings

OPTIMO_GRAVITY = (0.0, 0.0, 0.0)


def looks_like_optimo(doc: Any) -> bool:
    return isinstance(doc, dict) and "joints" in doc and isinstance(doc.get("joints"), dict)


def _channel(node: Node) -> Channel:
    var = node.get("var").number()
    keys = read_keys(node.get("curve"))
    return Channel(var, keys)


def scene_from_optimo(doc: Any, source: str, name: str = "untitled") -> Scene:
    root = Node(doc, source)
    root.obj()
    joints: list[Joint] = []
    todo: list[tuple[Node, int]] = [(root.get("joints"), -1)]  # depth first, children in order
    while todo:
        node, parent = todo.pop()
        jname = node.get("name").string()
        offset = node.get("offset").vector(3)
        chans = [_channel(node.get(c)) for c in ROTATION_CHANNELS]
        index = len(joints)
        joints.append(joint(jname, parent, offset, chans))
        todo.extend((child, index) for child in reversed(node.get_or("children", []).items()))
    handles = []
    for h in root.get_or("ik_handlers", []).items():
        chans = [_channel(h.get(c)) for c in POSITION_CHANNELS]
        handles.append(
            ik_handle(
                h.get("name").string(),
                h.get("root_name").string(),
                h.get("end_effector_name").string(),
                chans,
            )
        )
    rig = Rig(tuple(joints), tuple(handles))
    check_rig(rig, root)
    lo = root.get("min_frame").number()
    hi = root.get("max_frame").number()
    if not hi > lo:
        raise root.get("max_frame").fail(f"max_frame ({hi}) must be greater than min_frame ({lo})")
    fps = root.get("frames_per_second").positive()
    # OptiMo computed its torques without gravity (its time unit then cancels out of the normalized
    # cost): its scenes keep that physics, so results compare with the paper's; the user may switch it on
    settings = Settings(gravity=OPTIMO_GRAVITY)
    return Scene(rig=rig, min_frame=lo, max_frame=hi, fps=fps, name=name, settings=settings)


def _channel_doc(c: Channel) -> dict[str, Any]:
    return {"var": c.value, "curve": key_rows(c, broken=False)}


def optimo_from_scene(scene: Scene) -> dict[str, Any]:
    rig = scene.rig
    roots = [i for i, j in enumerate(rig.joints) if j.parent < 0]
    if len(roots) != 1:
        raise ExportError(
            f"the OptiMo format holds exactly one root joint; this rig has {len(roots)} "
            f"({', '.join(rig.joints[i].name for i in roots[:4])})"
        )
    docs: list[dict[str, Any]] = []
    for j in rig.joints:  # parents come before children: each joint's doc joins its parent's children
        d: dict[str, Any] = {"name": j.name, "offset": list(j.offset)}
        for axis, c in zip(ROTATION_CHANNELS, j.channels, strict=True):
            d[axis] = _channel_doc(c)
        d["children"] = []
        if j.parent >= 0:
            docs[j.parent]["children"].append(d)
        docs.append(d)
    handles = []
    for h in rig.ik_handles:
        hd: dict[str, Any] = {"name": h.name, "root_name": h.root, "end_effector_name": h.end_effector}
        for axis, c in zip(POSITION_CHANNELS, h.channels, strict=True):
            hd[axis] = _channel_doc(c)
        handles.append(hd)
    return {
        "frames_per_second": scene.fps,
        "ik_handlers": handles,
        "joints": docs[roots[0]],
        "max_frame": scene.max_frame,
        "min_frame": scene.min_frame,
    }


def dumps_optimo(scene: Scene) -> str:
    # indented as the original system writes, unless the tree is so deep that the indentation would
    # grow the file with the square of the depth (a 1,000-joint chain: 130 MB instead of 0.6 MB)
    depth = max(_depths(scene), default=0)
    indent = 3 if depth <= MAX_INDENTED_DEPTH else None
    return dumps_json(optimo_from_scene(scene), indent=indent, sort_keys=True) + "\n"


MAX_INDENTED_DEPTH = 64


def _depths(scene: Scene) -> list[int]:
    depth: list[int] = []
    for j in scene.rig.joints:  # parents first
        depth.append(depth[j.parent] + 1 if j.parent >= 0 else 1)
    return depth
