"""glTF 2.0 export of a motion onto its character: rotations as quaternions sampled (LINEAR).

A scene read from a glTF file keeps that file's meshes, skin, materials and textures; its animations
are replaced by the scene's motion (their accessors and bytes are dropped). A scene with a generated
character gets the capsule mesh and a skin, in metres (``meters_per_unit`` applied), so the result
opens (and re-imports) as a skinned character anywhere. Samples follow :mod:`optimo_rt.io.timing`
(frame 1 is 0 s; ``rate`` samples a second, the scene's fps by default). A .glb holds images in its
binary chunk, a .gltf as data URIs. The output is meant to pass the Khronos glTF-Validator with no
error and no warning (the tests run it).
"""

from __future__ import annotations

import base64
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from optimo_rt.errors import InputError
from optimo_rt.io.atomic import write_bytes_atomic
from optimo_rt.io.gltf import (
    FIRST_FRAME_EXTRA,
    _rest_rig,
    _skeleton,
    check_carried_data,
    open_gltf,
    true_bounds,
)
from optimo_rt.io.timing import FIRST_FRAME, exact_frames, seconds, time_origin
from optimo_rt.model.character import generated_character
from optimo_rt.model.curves import FloatArray
from optimo_rt.model.pose import joint_offsets, pose_angles
from optimo_rt.model.rig import Rig, euler_xyz
from optimo_rt.model.scene import Scene

ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


def quaternions(r: FloatArray) -> FloatArray:
    """glTF quaternions (..., 4) = (x, y, z, w) of rotation matrices (..., 3, 3)."""
    m = r.reshape(-1, 3, 3)
    q = np.empty((len(m), 4))
    for k, a in enumerate(m):
        t = np.trace(a)
        if t > 0:
            s = 2.0 * np.sqrt(t + 1.0)
            q[k] = [(a[2, 1] - a[1, 2]) / s, (a[0, 2] - a[2, 0]) / s, (a[1, 0] - a[0, 1]) / s, 0.25 * s]
        elif a[0, 0] > a[1, 1] and a[0, 0] > a[2, 2]:
            s = 2.0 * np.sqrt(1.0 + a[0, 0] - a[1, 1] - a[2, 2])
            q[k] = [0.25 * s, (a[0, 1] + a[1, 0]) / s, (a[0, 2] + a[2, 0]) / s, (a[2, 1] - a[1, 2]) / s]
        elif a[1, 1] > a[2, 2]:
            s = 2.0 * np.sqrt(1.0 + a[1, 1] - a[0, 0] - a[2, 2])
            q[k] = [(a[0, 1] + a[1, 0]) / s, 0.25 * s, (a[1, 2] + a[2, 1]) / s, (a[0, 2] - a[2, 0]) / s]
        else:
            s = 2.0 * np.sqrt(1.0 + a[2, 2] - a[0, 0] - a[1, 1])
            q[k] = [(a[0, 2] + a[2, 0]) / s, (a[1, 2] + a[2, 1]) / s, 0.25 * s, (a[1, 0] - a[0, 1]) / s]
    return (q / np.linalg.norm(q, axis=1, keepdims=True)).reshape(*r.shape[:-2], 4)


def _continuous(q: FloatArray) -> FloatArray:
    """Flip signs so that consecutive quaternions of each joint (F, J, 4) lie in the same hemisphere."""
    out = q.copy()
    for f in range(1, len(out)):
        flip = np.einsum("jk,jk->j", out[f], out[f - 1]) < 0
        out[f, flip] *= -1.0
    return out


class _Blob:
    """Binary data, buffer views and accessors being added to a glTF document."""

    def __init__(self, doc: Any, data: bytes) -> None:
        self.doc = doc
        self.data = bytearray(data)

    def add(
        self, array: np.ndarray, kind: str, component: int, target: int | None = None, minmax: bool = False
    ) -> int:
        import pygltflib

        while len(self.data) % 4:
            self.data.append(0)
        raw = np.ascontiguousarray(array).tobytes()
        view = pygltflib.BufferView(buffer=0, byteOffset=len(self.data), byteLength=len(raw), target=target)
        self.data += raw
        self.doc.bufferViews.append(view)
        flat = np.asarray(array).reshape(len(array), -1)
        acc = pygltflib.Accessor(
            bufferView=len(self.doc.bufferViews) - 1,
            componentType=component,
            count=len(array),
            type=kind,
            min=flat.min(axis=0).tolist() if minmax else None,
            max=flat.max(axis=0).tolist() if minmax else None,
        )
        self.doc.accessors.append(acc)
        return len(self.doc.accessors) - 1


def _generated_document(scene: Scene) -> tuple[Any, list[int], dict[int, FloatArray], bytes]:
    """A new document with the rig as nodes, the generated mesh and a skin, in metres. The nodes' rest
    is the mesh's bind pose (every angle zero, as its inverse bind matrices): Blender's rest view and
    its bind pose agree; the motion, constant channels included, is in the animation."""
    import pygltflib

    mpu = scene.settings.meters_per_unit
    scaled = (
        replace(j, offset=(j.offset[0] * mpu, j.offset[1] * mpu, j.offset[2] * mpu)) for j in scene.rig.joints
    )
    rig = Rig(tuple(scaled), scene.rig.ik_handles)
    doc = pygltflib.GLTF2(asset=pygltflib.Asset(generator="optimo-rt", version="2.0"))
    doc.buffers = [pygltflib.Buffer(byteLength=0)]
    doc.bufferViews, doc.accessors = [], []
    for j in rig.joints:  # at the bind pose of the generated mesh (all angles zero): one rest for both
        doc.nodes.append(
            pygltflib.Node(name=j.name, translation=list(j.offset), rotation=[0.0, 0.0, 0.0, 1.0])
        )
    for i, j in enumerate(rig.joints):
        if j.parent >= 0:
            doc.nodes[j.parent].children = [*(doc.nodes[j.parent].children or []), i]
    mesh = generated_character(rig)
    # a joint index that carries no weight must be 0 (glTF: unused influences point at joint 0)
    joints = np.where(mesh.weights > 0, mesh.joints, 0)
    blob = _Blob(doc, b"")
    attrs = pygltflib.Attributes(
        POSITION=blob.add(mesh.positions.astype("f4"), "VEC3", 5126, ARRAY_BUFFER, minmax=True),
        NORMAL=blob.add(mesh.normals.astype("f4"), "VEC3", 5126, ARRAY_BUFFER),
        JOINTS_0=blob.add(joints.astype("u2"), "VEC4", 5123, ARRAY_BUFFER),
        WEIGHTS_0=blob.add(mesh.weights.astype("f4"), "VEC4", 5126, ARRAY_BUFFER),
    )
    indices = blob.add(mesh.indices.astype("u4").reshape(-1, 1), "SCALAR", 5125, ELEMENT_ARRAY_BUFFER)
    ibm = blob.add(mesh.inverse_bind.transpose(0, 2, 1).astype("f4").reshape(-1, 16), "MAT4", 5126)
    doc.meshes = [
        pygltflib.Mesh(name="generated", primitives=[pygltflib.Primitive(attributes=attrs, indices=indices)])
    ]
    doc.skins = [pygltflib.Skin(joints=list(range(len(rig.joints))), inverseBindMatrices=ibm)]
    doc.nodes.append(pygltflib.Node(name="character", mesh=0, skin=0))
    roots = [i for i, j in enumerate(rig.joints) if j.parent < 0]
    doc.scenes = [pygltflib.Scene(nodes=[*roots, len(doc.nodes) - 1])]
    doc.scene = 0
    return doc, list(range(len(rig.joints))), {}, bytes(blob.data)


def _mime(raw: bytes) -> str | None:
    if raw.startswith(b"\x89PNG"):
        return "image/png"
    if raw.startswith(b"\xff\xd8"):
        return "image/jpeg"
    return None


def _source_document(scene: Scene) -> tuple[Any, list[int], dict[int, FloatArray], bytes]:
    """The character's own document, all of its buffers gathered into one blob, images embedded."""
    import pygltflib

    assert scene.character is not None
    g = open_gltf(scene.character.path)
    doc = g.doc
    skel = _skeleton(g, scene.character.skin)
    names, _, _ = _rest_rig(g, skel)  # the names the import gave (joint_N for unnamed nodes)
    try:
        node_of = [skel.nodes[names.index(j.name)] for j in scene.rig.joints]
    except ValueError:
        missing = sorted(set(scene.rig.names) - set(names))
        raise InputError(
            str(g.path), f"skins[{scene.character.skin}]",
            f"the scene's joint(s) {', '.join(missing[:6])} are not in its glTF character",
        ) from None  # fmt: skip
    fold = {scene.rig.index(names[k]): m for k, m in skel.fold.items()}
    check_carried_data(g, scene.character.skin)
    true_bounds(g)
    blobs = [g.buffer(i) for i in range(len(doc.buffers))]
    offsets = np.cumsum([0] + [(len(b) + 3) // 4 * 4 for b in blobs])
    data = bytearray()
    for b in blobs:
        data += b
        while len(data) % 4:
            data.append(0)
    for v in doc.bufferViews:
        v.byteOffset = int((v.byteOffset or 0) + offsets[v.buffer])
        v.buffer = 0
    for image in doc.images or []:
        raw = None
        if image.uri and image.uri.startswith("data:"):
            raw = base64.b64decode(image.uri.split(",", 1)[1])
        elif image.uri and (g.path.parent / image.uri).is_file():
            raw = (g.path.parent / image.uri).read_bytes()
        if raw is not None:
            while len(data) % 4:
                data.append(0)
            doc.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=len(data), byteLength=len(raw)))
            data += raw
            image.bufferView = len(doc.bufferViews) - 1
            image.mimeType = _mime(raw) or image.mimeType or "image/png"
            image.uri = None
    doc.buffers = [pygltflib.Buffer(byteLength=len(data))]
    return doc, node_of, fold, bytes(data)


def _attribute_sets(doc: Any) -> list[Any]:
    out = []
    for mesh in doc.meshes or []:
        for prim in mesh.primitives or []:
            out.append(prim.attributes)
            out.extend(prim.targets or [])
    return out


def _remap(obj: Any, name: str, table: dict[int, int]) -> None:
    if isinstance(obj, dict):
        if obj.get(name) is not None:
            obj[name] = table[obj[name]]
    elif getattr(obj, name, None) is not None:
        setattr(obj, name, table[getattr(obj, name)])


def _attribute_names(attrs: Any) -> list[str]:
    items = attrs.items() if isinstance(attrs, dict) else vars(attrs).items()
    return [k for k, v in items if isinstance(v, int) and not isinstance(v, bool)]


def _prune(doc: Any, data: bytes) -> bytes:
    """Drop accessors and buffer views nothing refers to, and the bytes only they held."""
    used_acc: set[int] = set()
    for attrs in _attribute_sets(doc):
        used_acc.update(
            (attrs[k] if isinstance(attrs, dict) else getattr(attrs, k)) for k in _attribute_names(attrs)
        )
    for mesh in doc.meshes or []:
        for prim in mesh.primitives or []:
            if prim.indices is not None:
                used_acc.add(prim.indices)
    for skin in doc.skins or []:
        if skin.inverseBindMatrices is not None:
            used_acc.add(skin.inverseBindMatrices)
    for anim in doc.animations or []:
        for sampler in anim.samplers:
            used_acc.update((sampler.input, sampler.output))
    acc_map = {old: new for new, old in enumerate(sorted(used_acc))}
    doc.accessors = [doc.accessors[i] for i in sorted(used_acc)]
    used_views = {a.bufferView for a in doc.accessors if a.bufferView is not None}
    used_views |= {im.bufferView for im in doc.images or [] if im.bufferView is not None}
    view_map: dict[int, int] = {}
    out = bytearray()
    views: list[Any] = []
    for old in sorted(used_views):
        v = doc.bufferViews[old]
        while len(out) % 4:
            out.append(0)
        start = v.byteOffset or 0
        chunk = data[start : start + v.byteLength]
        v.byteOffset = len(out)
        out += chunk
        view_map[old] = len(views)
        views.append(v)
    doc.bufferViews = views
    for a in doc.accessors:
        _remap(a, "bufferView", view_map)
    for im in doc.images or []:
        _remap(im, "bufferView", view_map)
    for attrs in _attribute_sets(doc):
        for k in _attribute_names(attrs):
            _remap(attrs, k, acc_map)
    for mesh in doc.meshes or []:
        for prim in mesh.primitives or []:
            _remap(prim, "indices", acc_map)
    for skin in doc.skins or []:
        _remap(skin, "inverseBindMatrices", acc_map)
    for anim in doc.animations or []:
        for sampler in anim.samplers:
            sampler.input, sampler.output = acc_map[sampler.input], acc_map[sampler.output]
    while len(out) % 4:
        out.append(0)
    return bytes(out)


def _clean_vertex_data(doc: Any, data: bytes, source: Path) -> bytes:
    """What the validator asks of vertex data, applied to a character's own file: joint indices that
    carry zero weight set to 0 (a corrected copy of the accessor), and the targets of vertex and index
    buffer views set."""
    from optimo_rt.io.gltf import GltfFile

    doc.set_binary_blob(data)
    g = GltfFile(source, doc, [])
    blob = _Blob(doc, data)
    for mesh in doc.meshes or []:
        for prim in mesh.primitives or []:
            attrs = prim.attributes
            for n in range(4):
                ji, wi = getattr(attrs, f"JOINTS_{n}", None), getattr(attrs, f"WEIGHTS_{n}", None)
                if ji is None or wi is None:
                    continue
                joints, weights = g.accessor(ji), g.accessor(wi)
                unused = (weights == 0) & (joints != 0)
                if unused.any():
                    fixed = np.where(unused, 0, joints).astype(joints.dtype)
                    acc = doc.accessors[ji]
                    setattr(attrs, f"JOINTS_{n}", blob.add(fixed, acc.type, acc.componentType, ARRAY_BUFFER))
    for mesh in doc.meshes or []:
        for prim in mesh.primitives or []:
            for k in _attribute_names(prim.attributes):
                view = doc.accessors[getattr(prim.attributes, k)].bufferView
                if view is not None and doc.bufferViews[view].target is None:
                    doc.bufferViews[view].target = ARRAY_BUFFER
            if prim.indices is not None:
                view = doc.accessors[prim.indices].bufferView
                if view is not None and doc.bufferViews[view].target is None:
                    doc.bufferViews[view].target = ELEMENT_ARRAY_BUFFER
    return bytes(blob.data)


def gltf_bytes(
    scene: Scene, binary: bool = True, rate: float | None = None, also: Sequence[Scene] = ()
) -> bytes:
    """The scene's motion on its character as .glb (or .gltf with an embedded buffer) bytes, sampled
    ``rate`` times a second (default: the scene's fps) on the grid of :mod:`optimo_rt.io.timing`;
    the motions of ``also`` (scenes of the same rig: a file's other animations) follow as more
    animations."""

    doc, node_of, fold, data = _source_document(scene) if scene.character else _generated_document(scene)
    if scene.character:
        data = _clean_vertex_data(doc, data, Path(scene.character.path))
    doc.animations = []
    data = _prune(doc, data)  # the file's own animations go: their accessors and bytes too
    blob = _Blob(doc, data)
    for motion in (scene, *also):
        if motion.rig.names != scene.rig.names:
            raise InputError(motion.name, "", f"its rig is not {scene.name}'s: one file holds one rig")
        doc.animations.append(_motion(motion, blob, node_of, fold, rate))
    return _finish(doc, blob, binary)


def _motion(
    scene: Scene, blob: _Blob, node_of: list[int], fold: dict[int, FloatArray], rate: float | None
) -> Any:
    """The scene's motion as a glTF animation (its samplers' data added to ``blob``)."""
    import pygltflib

    frames = exact_frames(scene, rate)
    angles = pose_angles(scene, frames)
    local = euler_xyz(angles)  # (F, J, 3, 3)
    for j, m in fold.items():
        local[:, j] = np.linalg.inv(m[:3, :3]) @ local[:, j]
    quats = _continuous(quaternions(local)).astype("f4")
    times = blob.add(seconds(frames, scene).astype("f4").reshape(-1, 1), "SCALAR", 5126, minmax=True)
    samplers, channels = [], []
    for j in range(len(scene.rig.joints)):
        out = blob.add(quats[:, j], "VEC4", 5126)
        samplers.append(pygltflib.AnimationSampler(input=times, output=out, interpolation="LINEAR"))
        target = pygltflib.AnimationChannelTarget(node=node_of[j], path="rotation")
        channels.append(pygltflib.AnimationChannel(sampler=len(samplers) - 1, target=target))
    # a root's translation channels (mocap) travel: in the document's units, in the folded parent's frame
    scale = 1.0 if scene.character else scene.settings.meters_per_unit
    moved = joint_offsets(scene, frames) * scale
    for j, joint in enumerate(scene.rig.joints):
        if joint.translation is None:
            continue
        p = moved[:, j]
        if j in fold:
            inv = np.linalg.inv(fold[j])
            p = p @ inv[:3, :3].T + inv[:3, 3]
        out = blob.add(p.astype("f4"), "VEC3", 5126)
        samplers.append(pygltflib.AnimationSampler(input=times, output=out, interpolation="LINEAR"))
        target = pygltflib.AnimationChannelTarget(node=node_of[j], path="translation")
        channels.append(pygltflib.AnimationChannel(sampler=len(samplers) - 1, target=target))
    origin = time_origin(scene)
    extras = {} if origin == FIRST_FRAME else {FIRST_FRAME_EXTRA: origin}
    name = scene.name or "optimo-rt"
    return pygltflib.Animation(name=name, samplers=samplers, channels=channels, extras=extras)


def _finish(doc: Any, blob: _Blob, binary: bool) -> bytes:
    """The document's bytes: .glb with its binary chunk, or .gltf with images and buffer as data URIs."""
    if not binary:  # a .gltf embeds images as data URIs (never also as a buffer view)
        for image in doc.images or []:
            if image.bufferView is not None:
                view = doc.bufferViews[image.bufferView]
                raw = bytes(blob.data[view.byteOffset : view.byteOffset + view.byteLength])
                image.uri = f"data:{image.mimeType or 'image/png'};base64," + base64.b64encode(raw).decode()
                image.bufferView = None
                image.mimeType = None
        blob.data = bytearray(_prune(doc, bytes(blob.data)))
    while len(blob.data) % 4:
        blob.data.append(0)
    doc.buffers[0].byteLength = len(blob.data)
    if binary:
        doc.buffers[0].uri = None
        doc.set_binary_blob(bytes(blob.data))
        return bytes(b"".join(doc.save_to_bytes()))
    doc.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(bytes(blob.data)).decode()
    text: str = doc.gltf_to_json()
    return text.encode("utf-8")


def save_gltf(scene: Scene, path: str | Path, rate: float | None = None, also: Sequence[Scene] = ()) -> None:
    binary = str(path).lower().endswith(".glb")
    write_bytes_atomic(path, gltf_bytes(scene, binary=binary, rate=rate, also=also))
