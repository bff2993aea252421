"""Open and save scenes by name: ``builtin:NAME``, a native scene or an OptiMo scene (told by content)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from optimo_rt.errors import InputError
from optimo_rt.io.atomic import write_text_atomic
from optimo_rt.io.gltf import is_gltf_path, scene_from_gltf
from optimo_rt.io.jsondoc import load_json
from optimo_rt.io.native import dumps_native, looks_like_native, scene_from_native
from optimo_rt.io.optimo_json import dumps_optimo, looks_like_optimo, scene_from_optimo
from optimo_rt.model.builtin import BUILTIN
from optimo_rt.model.scene import Scene, check_scene

BUILTIN_PREFIX = "builtin:"
FORMATS = ("native", "optimo")


def load_scene(
    spec: str | Path, animation: str | None = None, warn: Callable[[str], None] | None = None
) -> Scene:
    """A scene from ``builtin:NAME``, a JSON scene or a glTF character (its ``animation``, default the
    first); any problem is an :class:`InputError`, lesser ones go to ``warn``. Every number is checked
    against the bounds of :mod:`optimo_rt.model.limits` (:func:`check_scene`)."""
    scene = _read_scene(spec, animation, warn)
    check_scene(scene, str(spec))
    return scene


def _read_scene(spec: str | Path, animation: str | None, warn: Callable[[str], None] | None) -> Scene:
    text = str(spec)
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


def _ignore(_: str) -> None:
    pass


def dumps_scene(scene: Scene, fmt: str = "native") -> str:
    if fmt == "native":
        return dumps_native(scene)
    if fmt == "optimo":
        return dumps_optimo(scene)
    raise ValueError(f"unknown scene format {fmt!r}; choose from {', '.join(FORMATS)}")


def save_scene(scene: Scene, path: str | Path, fmt: str = "native") -> None:
    """Write atomically: the old file stays whole until the new one is complete on disk."""
    write_text_atomic(path, dumps_scene(scene, fmt))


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
