"""Open and save scenes by name: ``builtin:NAME``, a native scene or an OptiMo scene (told by content)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from optimo_rt.errors import InputError
from optimo_rt.io.atomic import write_text_atomic
from optimo_rt.io.gltf import is_gltf_path, scene_from_gltf
from optimo_rt.io.jsondoc import load_json
from optimo_rt.io.native import dumps_native, looks_like_native, scene_from_native
from optimo_rt.io.optimo_json import dumps_optimo, looks_like_optimo, scene_from_optimo
from optimo_rt.model.builtin import BUILTIN
from optimo_rt.model.scene import Scene, check_scene

if TYPE_CHECKING:
    from optimo_rt.io.bvh import UpAxis

BUILTIN_PREFIX = "builtin:"
FORMATS = ("native", "optimo")


def load_scene(
    spec: str | Path,
    animation: str | None = None,
    warn: Callable[[str], None] | None = None,
    up: UpAxis = "auto",
) -> Scene:
    """A scene from ``builtin:NAME``, a JSON scene, a glTF character (its ``animation``, default the
    first) or a BVH file (read with ``up`` as its up axis, see :func:`scene_from_bvh`); any problem is
    an :class:`InputError`, lesser ones go to ``warn``. Every number is checked against the bounds of
    :mod:`optimo_rt.model.limits` (:func:`check_scene`)."""
    scene = _read_scene(spec, animation, warn, up)
    check_scene(scene, str(spec))
    return scene


def _read_scene(
    spec: str | Path, animation: str | None, warn: Callable[[str], None] | None, up: UpAxis
) -> Scene:
    text = str(spec)
    if up != "auto" and not _is_bvh(text):
        raise InputError("--up", up, f"only a BVH file has an up axis to choose, not {text} (Y up)")
    if is_gltf_path(text):
        scene, warnings = scene_from_gltf(text, animation)
        for w in warnings:
            (warn or _ignore)(w)
        return scene
    if animation is not None:
        raise InputError("--animation", animation, "only a glTF file has animations to choose from")
    if text.lower().endswith(".anim"):
        raise InputError(
            text, "", "a .anim file holds curves, not a rig: import it onto a scene with "
            "'optimo-rt convert FILE.anim OUT --onto SCENE'"
        )  # fmt: skip
    if text.startswith(BUILTIN_PREFIX):
        name = text[len(BUILTIN_PREFIX) :]
        if name not in BUILTIN:
            raise InputError(text, "", f"no such built-in scene; choose from {', '.join(sorted(BUILTIN))}")
        return BUILTIN[name]()
    path = Path(spec)
    kind = sniff_format(path)
    if kind == "bvh":
        from optimo_rt.io.bvh import scene_from_bvh

        scene, warnings = scene_from_bvh(path, up)
        for w in warnings:
            (warn or _ignore)(w)
        return scene
    if kind not in ("json", "unknown"):
        raise InputError(str(path), "", f"{UNSUPPORTED[kind]}; {READABLE}")
    if kind == "unknown" and path.suffix.lower() != ".json":
        first = path.read_bytes()[:40].decode("utf-8", "replace").split()
        start = first[0] if first else "nothing"
        raise InputError(str(path), "", f"not a scene file (it starts with {start!r}); {READABLE}")
    doc = load_json(path)
    if looks_like_native(doc):
        return scene_from_native(doc, str(path))
    if looks_like_optimo(doc):
        return scene_from_optimo(doc, str(path), name=path.stem)
    raise InputError(
        str(path),
        "(top level)",
        "not a scene: expected an optimo-rt scene ('format') or an OptiMo scene ('joints')",
    )


def _is_bvh(text: str) -> bool:
    return not (is_gltf_path(text) or text.startswith(BUILTIN_PREFIX)) and sniff_format(Path(text)) == "bvh"


READABLE = (
    "optimo-rt reads its own scenes and OptiMo scenes (.json), glTF 2.0 characters (.glb, .gltf), "
    "BVH motion capture (.bvh) and, onto a scene, Maya .anim curves"
)
UNSUPPORTED = {
    "mjcf": "an MJCF model (MuJoCo XML), not a scene",
    "xml": "an XML file, not a scene",
    "fbx": "an FBX file, which optimo-rt does not read (export glTF or BVH from your tool)",
    "anim": "a Maya .anim file holds curves, not a rig: import it with 'convert FILE.anim OUT --onto SCENE'",
    "c3d": "a C3D marker file, which optimo-rt does not read",
    "asf": "an ASF/AMC skeleton, which optimo-rt does not read (convert it to BVH)",
    "obj": "a Wavefront OBJ mesh, not an animated scene",
    "binary": "a binary file of an unknown kind, not a scene",
}


def sniff_format(path: Path) -> str:
    """What a file holds, by its first bytes: json, bvh, mjcf, xml, fbx, anim, c3d, asf, obj, binary or
    unknown (glTF is told by its extension before this)."""
    try:
        with open(path, "rb") as f:
            head = f.read(4096)
    except FileNotFoundError:
        raise InputError(str(path), "", "no such file") from None
    except OSError as e:
        raise InputError(str(path), "", e.strerror or str(e)) from None
    text = head.lstrip(b"\xef\xbb\xbf").lstrip()
    if text.startswith((b"{", b"[")):
        return "json"
    if text.startswith(b"HIERARCHY"):
        return "bvh"
    if text.startswith(b"<"):
        return "mjcf" if b"<mujoco" in head else "xml"
    if head.startswith(b"Kaydara FBX Binary") or text.startswith(b"; FBX"):
        return "fbx"
    if text.startswith(b"animVersion"):
        return "anim"
    if len(head) > 1 and head[1] == 0x50 and b"\x00" in head[:512]:
        return "c3d"
    if text.startswith((b"#", b":version", b":name")) and b":bonedata" in head:
        return "asf"
    if text.startswith((b"v ", b"# ", b"o ", b"mtllib")) and b"\nv " in head:
        return "obj"
    if b"\x00" in head:
        return "binary"
    return "unknown"


def _ignore(_: str) -> None:
    pass


def dumps_scene(scene: Scene, fmt: str = "native", folder: str | Path | None = None) -> str:
    """The scene's text, to be saved in ``folder`` (a native scene names its character relative to it)."""
    if fmt == "native":
        return dumps_native(scene, folder)
    if fmt == "optimo":
        return dumps_optimo(scene)
    raise ValueError(f"unknown scene format {fmt!r}; choose from {', '.join(FORMATS)}")


def save_scene(scene: Scene, path: str | Path, fmt: str = "native") -> None:
    """Write atomically: the old file stays whole until the new one is complete on disk."""
    roots = [j.name for j in scene.rig.joints if j.parent < 0]
    if fmt == "optimo" and len(roots) != 1:
        raise InputError(
            str(path),
            "",
            f"the OptiMo format holds one root joint; the scene has {len(roots)} ({', '.join(roots[:4])})",
        )
    write_text_atomic(path, dumps_scene(scene, fmt, Path(path).parent))


def native_path(spec: str | Path) -> Path | None:
    """``spec`` when it is a file in optimo-rt's own format (Save may write it back), else None:
    an OptiMo scene, a glTF file or a built-in is never overwritten by Save (it asks for a name)."""
    text = str(spec)
    if text.startswith(BUILTIN_PREFIX) or not text.lower().endswith(".json"):
        return None
    try:
        return Path(spec) if looks_like_native(load_json(Path(spec))) else None
    except InputError:
        return None
