"""glTF 2.0 skinned characters (read with pygltflib): skeleton -> rig, mesh -> character, animation -> keys.

- The skin's joints become the rig, named as in the file; non-joint ancestors of a root joint are
  folded into its offset and rest rotation. Scales other than 1 on the skeleton are not supported.
- The chosen animation (the first by default) becomes keys: one key per keyframe on each Euler
  channel, quaternions turned into continuous Euler XYZ curves, a joint's translation into its
  translation channels, in its parent's frame (see :mod:`optimo_rt.io.gltf_samplers` for what
  LINEAR, STEP and CUBICSPLINE become: LINEAR exactly linear segments on broken keys, which the
  optimizer holds). Time 0 s is frame 1, unless the file names its first frame
  (``extras.optimo_rt_first_frame`` on the animation, as optimo-rt writes it). Scales and morph
  weights are held at rest (a warning where they move).
- The mesh keeps 4 influences per vertex; a file with more keeps the 4 largest (a warning). The
  base-colour texture is read as PNG or JPEG (Pillow); a missing or unreadable one falls back to the
  material's base colour (a warning).
- glTF lengths are metres; a skeleton taller than 10 units is taken to be in centimetres (a warning),
  as many exporters (the glTF sample Fox among them) write.

Problems are :class:`InputError` naming the file and the glTF element.
"""

from __future__ import annotations

import base64
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from optimo_rt.errors import InputError
from optimo_rt.io.gltf_samplers import (
    INTERPOLATIONS,
    Sampler,
    cubic_rotation_keys,
    translation_keys,
    value_keys,
)
from optimo_rt.io.names import text_problem
from optimo_rt.io.png import decode_image
from optimo_rt.model.character import INFLUENCES, CharacterMesh, flat_normals
from optimo_rt.model.curves import Channel, FloatArray, V
from optimo_rt.model.ik import euler_xyz_from_matrix, euler_xyz_track
from optimo_rt.model.rig import Joint, Rig
from optimo_rt.model.scene import CharacterRef, Scene, Settings, default_root

DEFAULT_FPS = 24.0
_DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
# a still channel written in float32 by another tool's arithmetic (Blender) differs from its value by
# a few float32 roundings: a relative change this small is no motion
_STILL_REL = 1e-6
_ANGLE_TOL = 1e-7  # radians: a rotation channel that moves less holds still


def _still(values: FloatArray, at: FloatArray | float | None = None) -> bool:
    """Whether float32 ``values`` (K, W) hold still (at ``at`` when given), to ``_STILL_REL`` of the
    largest of them (a vector's roundings scale with its length, not with each component)."""
    v = np.asarray(values, dtype=np.float64)
    ref = v[:1] if at is None else np.asarray(at, dtype=np.float64)
    size = max(1.0, float(np.abs(v).max(initial=0.0)), float(np.abs(ref).max(initial=0.0)))
    return bool(np.all(np.abs(v - ref) <= _STILL_REL * size))


def is_gltf_path(path: str | Path) -> bool:
    return str(path).lower().endswith((".gltf", ".glb"))


MAX_BUFFER_BYTES = 1 << 31  # 2 GiB: a glTF buffer (a declared byteLength) past this is refused


def external_file(gltf: str | Path, uri: str) -> Path:
    """The file a glTF's (non-data) URI names: relative to the glTF's folder, as every reader resolves it."""
    return Path(gltf).parent / uri


def external_uris(doc: Any) -> list[str]:
    """The URIs of a glTF document (its JSON as a dict) that name other files: buffers and images."""
    out = []
    for key in ("buffers", "images"):
        items = doc.get(key) if isinstance(doc, dict) else None
        for item in items if isinstance(items, list) else []:
            uri = item.get("uri") if isinstance(item, dict) else None
            if isinstance(uri, str) and uri and not uri.startswith("data:"):
                out.append(uri)
    return out


@dataclass
class GltfFile:
    path: Path
    doc: Any  # pygltflib.GLTF2
    warnings: list[str]
    _buffers: dict[int, bytes] = field(default_factory=dict)  # each buffer read (or decoded) once

    @property
    def source(self) -> str:
        return str(self.path)

    def fail(self, place: str, message: str) -> InputError:
        return InputError(self.source, place, message)

    def buffer(self, index: int) -> bytes:
        buffers = self.doc.buffers or []
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(buffers):
            raise self.fail("buffers", f"no buffer {index} (the file has {len(buffers)})")
        if index not in self._buffers:
            self._buffers[index] = self._read_buffer(index)
        return self._buffers[index]

    def _read_buffer(self, index: int) -> bytes:
        buf = self.doc.buffers[index]
        place = f"buffers[{index}]"
        size = buf.byteLength
        if isinstance(size, bool) or not isinstance(size, int) or size < 0:
            raise self.fail(place, f"byteLength must be a whole number >= 0, got {size!r}")
        if size > MAX_BUFFER_BYTES:
            raise self.fail(place, f"byteLength {size} is past the {MAX_BUFFER_BYTES} bytes optimo-rt reads")
        uri = buf.uri
        if uri is None:
            blob = self.doc.binary_blob()
            data = bytes(blob) if blob is not None else b""
        elif not isinstance(uri, str):
            raise self.fail(place, f"uri must be a string, got {uri!r}")
        elif uri.startswith("data:"):
            try:
                data = base64.b64decode(uri.split(",", 1)[1])
            except (ValueError, IndexError) as e:
                raise self.fail(place, f"bad data URI: {e}") from None
        else:
            file = external_file(self.path, uri)
            try:
                if not file.is_file():
                    what = "is not a regular file" if file.exists() else "no such file"
                    raise self.fail(place, f"{file}: {what}")
                with open(file, "rb") as f:
                    data = f.read(size)  # never more than declared: a huge or endless file costs nothing
            except OSError as e:
                raise self.fail(place, f"cannot read {file}: {e.strerror or e}") from None
        if len(data) < size:
            raise self.fail(place, f"truncated: {len(data)} bytes of {size}")
        return data

    def whole(self, place: str, name: str, value: Any, minimum: int = 0) -> int:
        """A count, offset or length field: a whole number (not a boolean) >= ``minimum``."""
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.fail(place, f"{name} must be a whole number >= {minimum}, got {value!r}")
        return value

    def view_bytes(self, index: int) -> tuple[bytes, int, int, int | None]:
        """(buffer bytes, offset, length, stride) of a buffer view, bounds checked."""
        views = self.doc.bufferViews
        if index is None or not 0 <= index < len(views):
            raise self.fail("bufferViews", f"no buffer view {index}")
        v = views[index]
        place = f"bufferViews[{index}]"
        offset = self.whole(place, "byteOffset", v.byteOffset or 0)
        length = self.whole(place, "byteLength", v.byteLength)
        if v.byteStride is not None:
            self.whole(place, "byteStride", v.byteStride, 1)
        data = self.buffer(v.buffer)
        if offset + length > len(data):
            raise self.fail(
                f"bufferViews[{index}]", f"runs past the end of buffer {v.buffer} (truncated file?)"
            )
        return data, offset, v.byteLength, v.byteStride

    def accessor(self, index: int, normalize: bool = True) -> NDArray[Any]:
        """The accessor's elements (count, width); normalized integers as floats in [0, 1] or [-1, 1]
        unless ``normalize`` is False (the stored integers, which min and max describe)."""
        accessors = self.doc.accessors
        if index is None or not 0 <= index < len(accessors):
            raise self.fail("accessors", f"no accessor {index}")
        a = accessors[index]
        place = f"accessors[{index}]"
        self.whole(place, "count", a.count)
        self.whole(place, "byteOffset", a.byteOffset or 0)
        if a.sparse is not None:
            raise self.fail(place, "sparse accessors are not supported")
        if a.componentType not in _DTYPES or a.type not in _WIDTH:
            raise self.fail(place, f"unsupported component type {a.componentType} / {a.type}")
        dtype = np.dtype(_DTYPES[a.componentType]).newbyteorder("<")
        width = _WIDTH[a.type]
        if a.normalized and a.componentType in (5125, 5126):
            raise self.fail(place, "normalized is only for 8- and 16-bit integer components")
        if a.count * width * dtype.itemsize > MAX_BUFFER_BYTES:
            raise self.fail(place, f"count {a.count} is past the {MAX_BUFFER_BYTES} bytes optimo-rt reads")
        if a.bufferView is None:
            return np.zeros((a.count, width), dtype=dtype)
        data, offset, length, stride = self.view_bytes(a.bufferView)
        item = dtype.itemsize * width
        stride = stride or item
        if stride < item:
            raise self.fail(
                f"bufferViews[{a.bufferView}]", f"byteStride {stride} is below the element's {item} bytes"
            )
        start = offset + (a.byteOffset or 0)
        need = (a.count - 1) * stride + item if a.count else 0
        if (a.byteOffset or 0) + need > length:
            raise self.fail(
                place, f"needs {need} bytes past offset {a.byteOffset or 0}; the view has {length}"
            )
        raw = np.frombuffer(data, dtype=np.uint8, count=need, offset=start) if need else np.zeros(0, np.uint8)
        out: NDArray[Any]
        if stride == item:
            out = raw.view(dtype).reshape(a.count, width)
        else:
            rows = np.lib.stride_tricks.as_strided(raw, shape=(a.count, item), strides=(stride, 1))
            out = np.ascontiguousarray(rows).view(dtype).reshape(a.count, width)
        if a.normalized and normalize and dtype.kind in "ui":
            out = out.astype(np.float64) / float(2 ** (8 * dtype.itemsize - (dtype.kind == "i")) - 1)
        if dtype.kind == "f" and not np.isfinite(out).all():
            row = int(np.argwhere(~np.isfinite(out))[0][0])
            raise self.fail(place, f"element {row} is not a finite number")
        return out


def open_gltf(path: str | Path) -> GltfFile:
    import pygltflib

    p = Path(path)
    if not p.is_file():
        raise InputError(str(p), "", "no such file")
    try:
        doc = pygltflib.GLTF2().load(str(p))
    except Exception as e:
        raise InputError(str(p), "", f"not a readable glTF file ({type(e).__name__}: {e})") from None
    if doc is None:
        raise InputError(str(p), "", "not a readable glTF file")
    g = GltfFile(p, doc, [])
    _check_names(g)
    _check_references(g)
    return g


def _check_names(g: GltfFile) -> None:
    """Every name is a string that a UTF-8 file can hold (a JSON escape can make a lone surrogate)."""
    for kind in ("nodes", "animations", "skins", "meshes", "materials", "scenes"):
        for i, item in enumerate(getattr(g.doc, kind, None) or []):
            name = getattr(item, "name", None)
            if name is None:
                continue
            problem = f"must be a string, got {type(name).__name__}" if not isinstance(name, str) else None
            problem = problem or text_problem(name)
            if problem:
                raise g.fail(f"{kind}[{i}].name", problem)


def _check_references(g: GltfFile) -> None:
    """Every index in the document names an element that exists (else an error naming the field)."""
    doc = g.doc

    def count(name: str) -> int:
        return len(getattr(doc, name, None) or [])

    def check(place: str, value: Any, target: str, optional: bool = True) -> None:
        if value is None and optional:
            return
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < count(target):
            raise g.fail(place, f"no {target[:-1]} {value!r} (the file has {count(target)})")

    for i, v in enumerate(doc.bufferViews or []):
        check(f"bufferViews[{i}].buffer", v.buffer, "buffers", optional=False)
        end = (v.byteOffset or 0) + (v.byteLength or 0)
        if end > (doc.buffers[v.buffer].byteLength or 0):
            raise g.fail(f"bufferViews[{i}]", f"runs past the end of buffer {v.buffer}")
    for i, a in enumerate(doc.accessors or []):
        check(f"accessors[{i}].bufferView", a.bufferView, "bufferViews")
        if a.bufferView is not None and a.componentType in _DTYPES and a.type in _WIDTH:
            item = np.dtype(_DTYPES[a.componentType]).itemsize * _WIDTH[a.type]
            view = doc.bufferViews[a.bufferView]
            size = a.count if isinstance(a.count, int) else 0
            need = (a.byteOffset or 0) + ((size - 1) * (view.byteStride or item) + item if size > 0 else 0)
            if need > (view.byteLength or 0):
                message = f"{size} elements need {need} bytes; the view has {view.byteLength}"
                raise g.fail(f"accessors[{i}]", message)
    for i, n in enumerate(doc.nodes or []):
        check(f"nodes[{i}].mesh", n.mesh, "meshes")
        check(f"nodes[{i}].skin", n.skin, "skins")
        for k, c in enumerate(n.children or []):
            check(f"nodes[{i}].children[{k}]", c, "nodes", optional=False)
    for i, s in enumerate(doc.skins or []):
        check(f"skins[{i}].inverseBindMatrices", s.inverseBindMatrices, "accessors")
        for k, j in enumerate(s.joints or []):
            check(f"skins[{i}].joints[{k}]", j, "nodes", optional=False)
    for i, m in enumerate(doc.meshes or []):
        for k, prim in enumerate(m.primitives or []):
            place = f"meshes[{i}].primitives[{k}]"
            check(f"{place}.indices", prim.indices, "accessors")
            for name, value in vars(prim.attributes).items() if prim.attributes is not None else ():
                check(f"{place}.attributes.{name}", value, "accessors")
    for i, a in enumerate(doc.animations or []):
        for k, s in enumerate(a.samplers or []):
            check(f"animations[{i}].samplers[{k}].input", s.input, "accessors", optional=False)
            check(f"animations[{i}].samplers[{k}].output", s.output, "accessors", optional=False)
        for k, c in enumerate(a.channels or []):
            if c.target is not None:
                check(f"animations[{i}].channels[{k}].target.node", c.target.node, "nodes")
    for i, image in enumerate(doc.images or []):
        check(f"images[{i}].bufferView", image.bufferView, "bufferViews")


def _quat_matrix(q: FloatArray) -> FloatArray:
    """Rotation matrices (..., 3, 3) of glTF quaternions (..., 4) = (x, y, z, w)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.empty((*q.shape[:-1], 3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - z * w)
    r[..., 0, 2] = 2 * (x * z + y * w)
    r[..., 1, 0] = 2 * (x * y + z * w)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - x * w)
    r[..., 2, 0] = 2 * (x * z - y * w)
    r[..., 2, 1] = 2 * (y * z + x * w)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def _numbers(g: GltfFile, place: str, field: str, value: Any, count: int) -> FloatArray:
    """A node's ``field``: ``count`` finite numbers (or an error naming the node and the field)."""
    try:
        out = np.array(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        out = np.zeros(0)
    if len(out) != count:
        raise g.fail(place, f"{field} needs {count} numbers, got {value!r}"[:200])
    if not np.isfinite(out).all():
        raise g.fail(place, f"{field} holds a number that is not finite")
    return out


def _unit_quaternions(g: GltfFile, place: str, q: FloatArray) -> FloatArray:
    norm = np.linalg.norm(q, axis=-1)
    if not (norm > 1e-6).all():
        raise g.fail(place, "a rotation quaternion has (nearly) zero length")
    return q


def _local(node: Any, g: GltfFile, place: str) -> FloatArray:
    m = np.eye(4)
    if node.matrix is not None:
        m = _numbers(g, place, "matrix", node.matrix, 16).reshape(4, 4).T
        scale = np.linalg.norm(m[:3, :3], axis=0)
    else:
        if node.rotation is not None:
            q = _numbers(g, place, "rotation", node.rotation, 4)
            m[:3, :3] = _quat_matrix(_unit_quaternions(g, place, q))
        if node.translation is not None:
            m[:3, 3] = _numbers(g, place, "translation", node.translation, 3)
        scale = _numbers(g, place, "scale", node.scale if node.scale is not None else [1.0, 1.0, 1.0], 3)
    if np.abs(scale - 1.0).max() > 1e-5:
        raise g.fail(place, f"scale {np.round(scale, 6).tolist()} on the skeleton is not supported")
    return m


@dataclass(frozen=True)
class Skeleton:
    nodes: list[int]  # rig joint index -> glTF node
    parents: list[int]
    local: list[FloatArray]  # rest local transform (root: with its non-joint ancestors folded in)
    fold: dict[int, FloatArray]  # rig root index -> ancestors' world transform


def _skeleton(g: GltfFile, skin_index: int) -> Skeleton:
    doc = g.doc
    if not doc.skins:
        raise g.fail("skins", "the file has no skin: optimo-rt needs a skinned character")
    if not 0 <= skin_index < len(doc.skins):
        raise g.fail("skins", f"no skin {skin_index} (the file has {len(doc.skins)})")
    joints = list(doc.skins[skin_index].joints or [])
    if not joints:
        raise g.fail(f"skins[{skin_index}].joints", "the skin has no joints")
    nodes = len(doc.nodes or [])
    for k, n in enumerate(joints):
        if not isinstance(n, int) or not 0 <= n < nodes:
            raise g.fail(f"skins[{skin_index}].joints[{k}]", f"no node {n!r} (the file has {nodes})")
    if len(set(joints)) != len(joints):
        raise g.fail(f"skins[{skin_index}].joints", "a node is listed twice")
    parent_of = _parents(g)
    joint_set = set(joints)

    def depth(n: int) -> int:
        d = 0
        while n in parent_of:
            n = parent_of[n]
            d += 1
        return d

    order = sorted(joints, key=lambda n: (depth(n), joints.index(n)))
    index = {n: k for k, n in enumerate(order)}
    parents, local, fold = [], [], {}
    for k, n in enumerate(order):
        a = parent_of.get(n)
        chain = []
        while a is not None and a not in joint_set:
            chain.append(a)
            a = parent_of.get(a)
        m = _local(doc.nodes[n], g, f"nodes[{n}]")
        if a is None:
            world = np.eye(4)
            for anc in reversed(chain):
                world = world @ _local(doc.nodes[anc], g, f"nodes[{anc}]")
            fold[k] = world
            m = world @ m
            parents.append(-1)
        else:
            if chain:
                raise g.fail(f"nodes[{n}]", "a joint whose parent joint is reached through a non-joint node")
            parents.append(index[a])
        local.append(m)
    return Skeleton(order, parents, local, fold)


def _parents(g: GltfFile) -> dict[int, int]:
    """Each node's parent, checked: children exist, no node has two parents, the hierarchy has no cycle."""
    nodes = g.doc.nodes or []
    parent_of: dict[int, int] = {}
    for i, n in enumerate(nodes):
        for c in n.children or []:
            if not isinstance(c, int) or not 0 <= c < len(nodes):
                raise g.fail(f"nodes[{i}].children", f"no node {c!r} (the file has {len(nodes)})")
            if c == i:
                raise g.fail(f"nodes[{i}].children", f"node {i} lists itself as its child")
            if c in parent_of:
                raise g.fail(f"nodes[{c}]", f"node {c} is the child of both node {parent_of[c]} and node {i}")
            parent_of[c] = i
    for start in parent_of:
        seen = {start}
        n = parent_of[start]
        while n in parent_of:
            if n in seen:
                name = nodes[n].name or "unnamed"
                raise g.fail(f"nodes[{n}]", f"node {n} ({name}) is its own ancestor: a cycle")
            seen.add(n)
            n = parent_of[n]
    return parent_of


def _rest_rig(g: GltfFile, skel: Skeleton) -> tuple[list[str], list[tuple[float, float, float]], FloatArray]:
    names, offsets = [], []
    rest = np.zeros((len(skel.nodes), 3))
    seen: set[str] = set()
    for k, n in enumerate(skel.nodes):
        name = g.doc.nodes[n].name or f"joint_{n}"
        while name in seen:
            name = f"{name}_{n}"
        seen.add(name)
        names.append(name)
        m = skel.local[k]
        offsets.append((float(m[0, 3]), float(m[1, 3]), float(m[2, 3])))
        rest[k] = euler_xyz_from_matrix(m[None, :3, :3], np.zeros((1, 3)))[0]
    return names, offsets, rest


def _animation_name(index: int, anim: Any) -> str:
    """The name that picks an animation: its own, or ``animation N`` where it has none."""
    return anim.name if isinstance(anim.name, str) and anim.name else f"animation {index}"


def animation_names(path: str | Path) -> list[str]:
    """The names of a glTF file's animations, in order (``animation N`` for an unnamed one)."""
    return [_animation_name(i, a) for i, a in enumerate(open_gltf(path).doc.animations or [])]


def _animation(g: GltfFile, name: str | None) -> tuple[int, Any] | None:
    anims = g.doc.animations or []
    if not anims:
        if name is not None:
            raise g.fail("animations", f"no animation {name!r}: the file has none")
        return None
    if name is None:
        return 0, anims[0]
    for i, a in enumerate(anims):
        if _animation_name(i, a) == name:
            return i, a
    names = ", ".join(repr(_animation_name(i, a)) for i, a in enumerate(anims))
    raise g.fail("animations", f"no animation {name!r}; the file has {names}")


FIRST_FRAME_EXTRA = "optimo_rt_first_frame"


def _first_frame(anim: Any) -> float:
    """The frame at time 0 s: 1, or what optimo-rt wrote in the animation's extras."""
    extras = anim.extras if isinstance(anim.extras, dict) else {}
    value = extras.get(FIRST_FRAME_EXTRA, 1.0)
    if isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value):
        return float(value)
    return 1.0


def _sampler(g: GltfFile, anim: Any, ch: Any, place: str, width: int) -> Sampler:
    """The sampler of animation channel ``ch``, read and checked (``width`` numbers a key)."""
    samplers = anim.samplers or []
    if not isinstance(ch.sampler, int) or not 0 <= ch.sampler < len(samplers):
        raise g.fail(place, f"no sampler {ch.sampler!r} (the animation has {len(samplers)})")
    sampler = samplers[ch.sampler]
    interpolation = sampler.interpolation or "LINEAR"
    if not isinstance(interpolation, str) or interpolation not in INTERPOLATIONS:
        raise g.fail(place, f"unknown interpolation {interpolation!r} (LINEAR, STEP or CUBICSPLINE)")
    times = g.accessor(sampler.input)[:, 0].astype(np.float64)
    output = g.accessor(sampler.output).astype(np.float64)
    per_key = 3 if interpolation == "CUBICSPLINE" else 1
    what = "rotations" if width == 4 else "translations"
    if len(output) != per_key * len(times) or output.shape[1] != width:
        raise g.fail(place, f"{len(times)} key times but {len(output) // per_key} {what}")
    if len(times) and not np.all(np.diff(times) > 0):
        raise g.fail(place, "key times must increase strictly")
    return Sampler.of(times, output, interpolation)


def _still_or_keyed(keyed: list[FloatArray], frames: FloatArray, lengths: bool) -> list[Channel | None]:
    """Channels of keys; one that does not move holds its value (None: no key at all): angles by
    ``_ANGLE_TOL`` radians, ``lengths`` (translations) by :func:`_still`."""
    out: list[Channel | None] = []
    for keys in keyed:
        v = keys[:, V]
        if len(frames) == 0:
            out.append(None)
        elif len(v) < 2 or (_still(v[:, None]) if lengths else np.ptp(v) <= _ANGLE_TOL):
            out.append(Channel(float(v[0])))
        else:
            out.append(Channel(0.0, keys))
    return out


def _moves_off_rest(g: GltfFile, anim: Any, ch: Any, place: str, target: str) -> bool:
    """Whether a scale or morph-weights channel holds anything but the rest (scale 1: the skeleton's
    only one; weights: all zero), i.e. whether holding it at rest loses motion."""
    samplers = anim.samplers or []
    if not isinstance(ch.sampler, int) or not 0 <= ch.sampler < len(samplers):
        raise g.fail(place, f"no sampler {ch.sampler!r} (the animation has {len(samplers)})")
    values = g.accessor(samplers[ch.sampler].output).astype(np.float64)
    return not _still(values, 1.0 if target == "scale" else 0.0)


def _translation(
    moved: list[Channel | None] | None, offset: tuple[float, float, float]
) -> tuple[Channel, Channel, Channel] | None:
    """A joint's translation channels (its offset where an axis has none); None when they neither move
    nor hold it anywhere but at its offset."""
    if moved is None:
        return None
    held_off = any(
        c is not None and not c.animated and not _still(np.array([[c.value]]), offset[a])
        for a, c in enumerate(moved)
    )
    if not held_off and not any(c is not None and c.animated for c in moved):
        return None
    full = [c if c is not None else Channel(offset[a]) for a, c in enumerate(moved)]
    return (full[0], full[1], full[2])


def scene_from_gltf(
    path: str | Path, animation: str | None = None, fps: float = DEFAULT_FPS, skin: int = 0
) -> tuple[Scene, list[str]]:
    """The rig, keys and character of a glTF file, and the warnings met on the way."""
    g = open_gltf(path)
    skel = _skeleton(g, skin)
    names, offsets, rest = _rest_rig(g, skel)
    channels: list[list[Channel]] = [[Channel(float(v)) for v in rest[k]] for k in range(len(names))]
    translations: dict[int, list[Channel | None]] = {}
    duration = 0.0
    first = 1.0
    chosen = _animation(g, animation)
    anim_name = ""
    if chosen is not None:
        ai, anim = chosen
        anim_name = _animation_name(ai, anim)
        first = _first_frame(anim)
        node_to_joint = {n: k for k, n in enumerate(skel.nodes)}
        ignored: dict[str, int] = {}  # channels whose motion is lost, by kind
        stepped = False
        worst_cubic, added = -1.0, 0
        for ci, ch in enumerate(anim.channels):
            if ch.target is None:
                raise g.fail(f"animations[{ai}].channels[{ci}]", "the channel has no target")
            node = ch.target.node
            place = f"animations[{ai}].channels[{ci}]"
            if node not in node_to_joint:
                continue
            k = node_to_joint[node]
            target = ch.target.path
            if target not in ("rotation", "translation", "scale", "weights"):
                message = f"must be rotation, translation, scale or weights, got {target!r}"
                raise g.fail(f"{place}.target.path", message)
            if target not in ("rotation", "translation"):
                if _moves_off_rest(g, anim, ch, place, target):
                    ignored[target] = ignored.get(target, 0) + 1
                continue
            s = _sampler(g, anim, ch, place, 4 if target == "rotation" else 3)
            stepped = stepped or (
                s.interpolation == "STEP" and not _still(s.values)
            )  # a still one loses nothing
            frames = first + s.times * fps
            duration = max(duration, float(s.times[-1]) if len(s.times) else 0.0)
            fold = skel.fold.get(k, np.eye(4))
            if target == "translation":
                translations[k] = _still_or_keyed(
                    translation_keys(s, frames, fps, fold), frames, lengths=True
                )
                continue
            place_q = place

            def matrices(q: FloatArray, fold: FloatArray = fold, place_q: str = place_q) -> FloatArray:
                return np.asarray(fold[:3, :3] @ _quat_matrix(_unit_quaternions(g, place_q, q)))

            if s.interpolation == "CUBICSPLINE" and len(s.times) > 1:
                keyed, worst, more = cubic_rotation_keys(s, first, fps, matrices, rest[k])
                worst_cubic, added = max(worst_cubic, worst), added + more
            else:
                euler = euler_xyz_track(matrices(s.values), rest[k])
                keyed = [value_keys(frames, euler[:, a], s.interpolation) for a in range(3)]
            still = _still_or_keyed(keyed, frames, lengths=False)
            channels[k] = [c if c is not None else Channel(float(rest[k, a])) for a, c in enumerate(still)]
        if stepped:
            g.warnings.append(f"{g.source}: animation {anim_name!r}: STEP channels drawn with flat tangents")
        if worst_cubic >= 0.0:
            g.warnings.append(
                f"{g.source}: animation {anim_name!r}: CUBICSPLINE rotations (a spline on quaternion "
                f"components) drawn as Euler Bezier segments with {added} key(s) added, within "
                f"{worst_cubic:.3g} deg of the file's"
            )
        for kind, n in sorted(ignored.items()):
            g.warnings.append(
                f"{g.source}: animation {anim_name!r}: {n} {kind} channel(s) that move are held at rest"
            )
    joints = tuple(
        Joint(
            names[k], skel.parents[k], offsets[k], (channels[k][0], channels[k][1], channels[k][2]),
            translation=_translation(translations.get(k), offsets[k]),
        )
        for k in range(len(names))
    )  # fmt: skip
    rig = Rig(joints)
    height = rig.size()
    settings = Settings(root=default_root(rig))
    if height > 10.0:
        settings = replace(settings, meters_per_unit=0.01)
        g.warnings.append(
            f"{g.source}: the skeleton is {height:.0f} units tall: taking its units as centimetres"
        )
    scene = Scene(
        rig=rig,
        min_frame=first,
        max_frame=first + max(duration * fps, 1.0),
        fps=fps,
        settings=settings,
        name=f"{g.path.stem}" + (f" ({anim_name})" if anim_name else ""),
        character=CharacterRef(str(g.path), skin),
    )
    return scene, g.warnings


_FACTORS = (
    ("baseColorFactor", "pbrMetallicRoughness"), ("metallicFactor", "pbrMetallicRoughness"),
    ("roughnessFactor", "pbrMetallicRoughness"), ("emissiveFactor", None), ("alphaCutoff", None),
)  # fmt: skip


def check_carried_data(g: GltfFile, skin: int) -> None:
    """What an export carries over from a character's document is valid glTF, or an error naming the
    element: every mesh and skin accessor reads (bounds, counts, finite floats, joint indices within the
    skin), inverse bind matrices are float MAT4 with an affine last row, material factors are finite.
    Accessor min/max are not trusted: the export writes them anew (:func:`true_bounds`)."""
    doc = g.doc
    joints = len(doc.skins[skin].joints or [])
    for mi, mesh in enumerate(doc.meshes or []):
        for pi, prim in enumerate(mesh.primitives or []):
            place = f"meshes[{mi}].primitives[{pi}]"
            attrs = {k: v for k, v in vars(prim.attributes).items() if v is not None}
            counts = {k: len(g.accessor(v)) for k, v in attrs.items() if isinstance(v, int)}
            if len(set(counts.values())) > 1:
                raise g.fail(place, f"its attributes differ in count ({counts})")
            for k, v in attrs.items():
                if k.startswith("JOINTS_") and isinstance(v, int):
                    top = int(g.accessor(v).max(initial=0))
                    if top >= joints:
                        raise g.fail(place, f"{k} names joint {top}; skin {skin} has {joints}")
            if prim.indices is not None:
                g.accessor(prim.indices)
    for si, sk in enumerate(doc.skins or []):
        if sk.inverseBindMatrices is None:
            continue
        a = doc.accessors[sk.inverseBindMatrices]
        place = f"skins[{si}].inverseBindMatrices"
        if a.type != "MAT4" or a.componentType != 5126:
            got = f"{a.type} of component type {a.componentType}"
            raise g.fail(place, f"must be float MAT4 matrices, got {got}")
        m = g.accessor(sk.inverseBindMatrices).reshape(-1, 4, 4)
        if len(m) != len(sk.joints or []):
            raise g.fail(place, f"{len(m)} matrices for {len(sk.joints or [])} joints")
        if not np.allclose(m[:, :, 3], [0.0, 0.0, 0.0, 1.0], atol=1e-5):  # column-major: the last row
            raise g.fail(place, "a matrix whose last row is not 0 0 0 1 (not an affine transform)")
    for i, material in enumerate(doc.materials or []):
        for name, group in _FACTORS:
            owner = getattr(material, group, None) if group else material
            value = getattr(owner, name, None) if owner is not None else None
            if value is not None and not np.all(np.isfinite(np.asarray(value, dtype=float))):
                raise g.fail(f"materials[{i}].{name}", f"not a finite number ({value})")


def true_bounds(g: GltfFile) -> None:
    """Set every float accessor's min and max that the file gives to its data's (the validator checks
    them; a file whose bounds lie would otherwise pass its lie on)."""
    for i, a in enumerate(g.doc.accessors or []):
        if (a.min is None and a.max is None) or a.bufferView is None:
            continue
        data = g.accessor(i, normalize=False)  # min/max are of the stored values, normalized or not
        if len(data):
            lo, hi = data.min(axis=0), data.max(axis=0)
            cast = float if a.componentType == 5126 else int
            a.min, a.max = [cast(x) for x in lo], [cast(x) for x in hi]


def character_from_gltf(path: str | Path, rig: Rig, skin: int = 0) -> tuple[CharacterMesh, list[str]]:
    """The skinned mesh of ``skin`` with joints mapped onto ``rig`` by name."""
    g = open_gltf(path)
    doc = g.doc
    skel = _skeleton(g, skin)
    names, _, _ = _rest_rig(g, skel)
    try:
        rig_index = [rig.index(n) for n in names]
    except KeyError as e:
        raise g.fail(f"skins[{skin}]", f"joint {e.args[0]!r} is not in the scene's rig") from None
    skin_joints = list(doc.skins[skin].joints)
    to_rig = np.array([rig_index[skel.nodes.index(n)] for n in skin_joints], dtype=np.int32)
    meshes = [(i, n.mesh) for i, n in enumerate(doc.nodes) if n.mesh is not None and n.skin == skin]
    if not meshes:
        raise g.fail("nodes", f"no mesh uses skin {skin}")
    pos, nrm, uv, jnt, wgt, idx = [], [], [], [], [], []
    base = 0
    material = None
    for node_i, mesh_i in meshes:
        for pi, prim in enumerate(doc.meshes[mesh_i].primitives):
            place = f"meshes[{mesh_i}].primitives[{pi}]"
            if prim.mode not in (None, 4):
                g.warnings.append(f"{g.source}: {place}: not triangles (mode {prim.mode}), skipped")
                continue
            attrs = prim.attributes
            if attrs.POSITION is None:
                raise g.fail(place, "no POSITION attribute")
            if attrs.JOINTS_0 is None or attrs.WEIGHTS_0 is None:
                raise g.fail(place, "no JOINTS_0/WEIGHTS_0: the mesh is not skinned")
            p = g.accessor(attrs.POSITION).astype(np.float64)
            count = len(p)
            j = g.accessor(attrs.JOINTS_0).astype(np.int64)
            w = g.accessor(attrs.WEIGHTS_0).astype(np.float64)
            extra_j = getattr(attrs, "JOINTS_1", None)
            extra_w = getattr(attrs, "WEIGHTS_1", None)
            if extra_j is not None and extra_w is not None:
                j = np.concatenate([j, g.accessor(extra_j).astype(np.int64)], axis=1)
                w = np.concatenate([w, g.accessor(extra_w).astype(np.float64)], axis=1)
                g.warnings.append(
                    f"{g.source}: {place}: {j.shape[1]} influences a vertex, keeping the largest {INFLUENCES}"
                )
            if len(j) != count or len(w) != count:
                raise g.fail(place, "JOINTS_0/WEIGHTS_0 do not match POSITION in count")
            if j.max(initial=0) >= len(to_rig):
                raise g.fail(place, f"a joint index {int(j.max())} is past the skin's {len(to_rig)} joints")
            top = np.argsort(-w, axis=1)[:, :INFLUENCES]
            w = np.take_along_axis(w, top, axis=1)
            j = np.take_along_axis(j, top, axis=1)
            total = w.sum(axis=1, keepdims=True)
            w = np.where(total > 0, w / np.where(total > 0, total, 1.0), np.array([1.0, 0, 0, 0]))
            tri = (
                g.accessor(prim.indices)[:, 0].astype(np.uint32)
                if prim.indices is not None
                else np.arange(count, dtype=np.uint32)
            )
            if len(tri) % 3 or (len(tri) and tri.max() >= count):
                raise g.fail(place, "indices do not make triangles of this primitive's vertices")
            n = (
                g.accessor(attrs.NORMAL).astype(np.float64)
                if attrs.NORMAL is not None
                else flat_normals(p, tri)
            )
            t = (
                g.accessor(attrs.TEXCOORD_0).astype(np.float64)
                if attrs.TEXCOORD_0 is not None
                else np.zeros((count, 2))
            )
            pos.append(p)
            nrm.append(n)
            uv.append(t)
            jnt.append(to_rig[j])
            wgt.append(w)
            idx.append(tri + base)
            base += count
            if material is None and prim.material is not None:
                material = prim.material
        del node_i
    if not pos:
        raise g.fail("meshes", "no triangle primitive to draw")
    ibm_index = doc.skins[skin].inverseBindMatrices
    inverse_bind = np.tile(np.eye(4), (len(rig.joints), 1, 1))
    if ibm_index is not None:
        ibm = g.accessor(ibm_index).astype(np.float64)
        if len(ibm) != len(skin_joints):
            raise g.fail(
                f"skins[{skin}].inverseBindMatrices", f"{len(ibm)} matrices for {len(skin_joints)} joints"
            )
        inverse_bind[to_rig] = ibm.reshape(-1, 4, 4).transpose(0, 2, 1)
    color, texture = _material(g, material)
    mesh = CharacterMesh(
        positions=np.concatenate(pos).astype(np.float32),
        normals=np.concatenate(nrm).astype(np.float32),
        uvs=np.concatenate(uv).astype(np.float32),
        joints=np.concatenate(jnt).astype(np.int32),
        weights=np.concatenate(wgt).astype(np.float32),
        indices=np.concatenate(idx).astype(np.uint32),
        inverse_bind=inverse_bind,
        base_color=color,
        texture=texture,
        name=g.path.stem,
    )
    return mesh, g.warnings


def _material(
    g: GltfFile, index: int | None
) -> tuple[tuple[float, float, float, float], NDArray[np.uint8] | None]:
    doc = g.doc
    if index is None or not doc.materials or index >= len(doc.materials):
        return (0.8, 0.8, 0.8, 1.0), None
    pbr = doc.materials[index].pbrMetallicRoughness
    if pbr is None:
        return (0.8, 0.8, 0.8, 1.0), None
    f = pbr.baseColorFactor or [1.0, 1.0, 1.0, 1.0]
    color = (float(f[0]), float(f[1]), float(f[2]), float(f[3]))
    info = pbr.baseColorTexture
    if info is None:
        return color, None
    place = f"materials[{index}].baseColorTexture"
    try:
        tex = doc.textures[info.index]
        image = doc.images[tex.source]
        if image.bufferView is not None:
            data, offset, length, _ = g.view_bytes(image.bufferView)
            raw = data[offset : offset + length]
        elif image.uri and image.uri.startswith("data:"):
            raw = base64.b64decode(image.uri.split(",", 1)[1])
        elif image.uri:
            file = external_file(g.path, image.uri)
            if not file.is_file():
                raise ValueError(f"{file} is not a readable file")
            raw = file.read_bytes()
        else:
            raise ValueError("the image has no data")
        return color, decode_image(raw, f"{g.source}: {place}")
    except (InputError, OSError, ValueError, IndexError, TypeError) as e:
        reason = e.line() if isinstance(e, InputError) else str(e)
        g.warnings.append(f"{g.source}: {place}: texture unusable ({reason}); drawing the base colour")
        return color, None
