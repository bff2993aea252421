"""glTF 2.0 export of a motion onto its character: rotations as quaternions sampled per frame (LINEAR).

A scene read from a glTF file keeps that file's meshes, skin, materials and textures; its animations
are replaced by the scene's motion. A scene with a generated character gets the capsule mesh and a
skin, so the result opens (and re-imports) as a skinned character anywhere. Sample times are
``(frame - 1) / fps`` seconds, the inverse of the import's mapping.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from optimo_rt.errors import InputError
from optimo_rt.io.atomic import write_bytes_atomic
from optimo_rt.io.gltf import _rest_rig, _skeleton, open_gltf
from optimo_rt.model.character import generated_character
from optimo_rt.model.curves import FloatArray
from optimo_rt.model.pose import pose_angles
from optimo_rt.model.rig import euler_xyz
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
    """A new document with the rig as nodes, the generated mesh and a skin."""
    import pygltflib

    rig = scene.rig
    doc = pygltflib.GLTF2(asset=pygltflib.Asset(generator="optimo-rt", version="2.0"))
    doc.buffers = [pygltflib.Buffer(byteLength=0)]
    doc.bufferViews, doc.accessors = [], []
    for j in rig.joints:
        rest = np.array([[c.value for c in j.channels]])
        doc.nodes.append(
            pygltflib.Node(
                name=j.name, translation=list(j.offset), rotation=quaternions(euler_xyz(rest))[0].tolist()
            )
        )
    for i, j in enumerate(rig.joints):
        if j.parent >= 0:
            doc.nodes[j.parent].children = [*(doc.nodes[j.parent].children or []), i]
    mesh = generated_character(rig)
    blob = _Blob(doc, b"")
    attrs = pygltflib.Attributes(
        POSITION=blob.add(mesh.positions.astype("f4"), "VEC3", 5126, ARRAY_BUFFER, minmax=True),
        NORMAL=blob.add(mesh.normals.astype("f4"), "VEC3", 5126, ARRAY_BUFFER),
        JOINTS_0=blob.add(mesh.joints.astype("u2"), "VEC4", 5123, ARRAY_BUFFER),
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


def _source_document(scene: Scene) -> tuple[Any, list[int], dict[int, FloatArray], bytes]:
    """The character's own document, all of its buffers gathered into one blob, images embedded."""
    assert scene.character is not None
    g = open_gltf(scene.character.path)
    doc = g.doc
    skel = _skeleton(g, scene.character.skin)
    names = _rest_rig(g, skel)[0]  # the joint names the import gave (unnamed and repeated ones made unique)
    by_name = {name: n for name, n in zip(names, skel.nodes, strict=True)}
    missing = [j.name for j in scene.rig.joints if j.name not in by_name]
    if missing:
        raise InputError(
            scene.character.path, f"skins[{scene.character.skin}]",
            f"joint {missing[0]!r} of the scene is not in the character's skin",
        )  # fmt: skip
    node_of = [by_name[j.name] for j in scene.rig.joints]
    fold = {scene.rig.index(names[k]): m for k, m in skel.fold.items()}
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
        if image.uri and not image.uri.startswith("data:"):
            import pygltflib

            raw = (g.path.parent / image.uri).read_bytes() if (g.path.parent / image.uri).is_file() else None
            if raw is not None:
                while len(data) % 4:
                    data.append(0)
                doc.bufferViews.append(
                    pygltflib.BufferView(buffer=0, byteOffset=len(data), byteLength=len(raw))
                )
                data += raw
                image.bufferView = len(doc.bufferViews) - 1
                image.mimeType = image.mimeType or "image/png"
                image.uri = None
    import pygltflib

    doc.buffers = [pygltflib.Buffer(byteLength=len(data))]
    return doc, node_of, fold, bytes(data)


def gltf_bytes(scene: Scene, binary: bool = True, per_frame: int = 1) -> bytes:
    """The scene's motion on its character as .glb (or .gltf with an embedded buffer) bytes."""
    import base64

    import pygltflib

    doc, node_of, fold, data = _source_document(scene) if scene.character else _generated_document(scene)
    frames = np.linspace(
        scene.min_frame, scene.max_frame, round((scene.max_frame - scene.min_frame) * per_frame) + 1
    )
    angles = pose_angles(scene, frames)
    local = euler_xyz(angles)  # (F, J, 3, 3)
    for j, m in fold.items():
        local[:, j] = np.linalg.inv(m[:3, :3]) @ local[:, j]
    quats = _continuous(quaternions(local)).astype("f4")
    blob = _Blob(doc, data)
    start = 1.0 if scene.min_frame >= 1.0 else scene.min_frame
    times = blob.add(((frames - start) / scene.fps).astype("f4").reshape(-1, 1), "SCALAR", 5126, minmax=True)
    samplers, channels = [], []
    for j in range(len(scene.rig.joints)):
        out = blob.add(quats[:, j], "VEC4", 5126)
        samplers.append(pygltflib.AnimationSampler(input=times, output=out, interpolation="LINEAR"))
        target = pygltflib.AnimationChannelTarget(node=node_of[j], path="rotation")
        channels.append(pygltflib.AnimationChannel(sampler=len(samplers) - 1, target=target))
    doc.animations = [
        pygltflib.Animation(name=scene.name or "optimo-rt", samplers=samplers, channels=channels)
    ]
    while len(blob.data) % 4:
        blob.data.append(0)
    doc.buffers[0].byteLength = len(blob.data)
    if binary:
        doc.buffers[0].uri = None
        doc.set_binary_blob(bytes(blob.data))
        return bytes(b"".join(doc.save_to_bytes()))
    doc.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(bytes(blob.data)).decode()
    for image in doc.images or []:
        if image.bufferView is not None:
            view = doc.bufferViews[image.bufferView]
            raw = bytes(blob.data[view.byteOffset : view.byteOffset + view.byteLength])
            image.uri = f"data:{image.mimeType or 'image/png'};base64," + base64.b64encode(raw).decode()
    text: str = doc.gltf_to_json()
    return text.encode("utf-8")


def save_gltf(scene: Scene, path: str | Path) -> None:
    write_bytes_atomic(path, gltf_bytes(scene, binary=str(path).lower().endswith(".glb")))
