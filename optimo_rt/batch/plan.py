"""What a batch does to every clip (the plan) and which clips it does it to (the inputs).

A plan holds the ``optimize`` command's options by name (``reg``, ``max_evals``, ``algorithm``,
``kernel``, ``term`` ...: whatever that command takes, checked by its own argparse actions) and the
``convert`` steps: key reduction, the export's format and rate; and the per-clip deadline. It comes from
the command line, from a plan file (TOML or JSON, sections ``[optimize]``, ``[convert]``, ``[batch]``),
or both (the command line wins). A clip's key hashes its input's bytes, the plan and the versions of the
code that computes it, so a clip done once is never done again.
"""

from __future__ import annotations

import argparse
import glob
import hashlib
import json
import os
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from optimo_rt.cli import ANIM_NEEDS_RIG, AUTO_FPS  # convert's own rule and its --fps auto
from optimo_rt.errors import InputError
from optimo_rt.io.scenes import BUILTIN_PREFIX

IMPORTED_SUFFIXES = (".json", ".glb", ".gltf", ".bvh")  # what `optimize` opens by itself
ANIM_SUFFIX = ".anim"  # curves without a rig: clips only with the plan's ``onto`` scene
EXPORT_SUFFIX = {"native": ".json", "optimo": ".json", "anim": ".anim", "gltf": ".glb", "bvh": ".bvh"}
# optimize's options that a batch sets itself (where the outputs go, the terminal) or has no use for
NOT_PLANNED = frozenset({"help", "scene", "output", "format", "summary_json", "quiet"})
CONVERT_KEYS = ("reduce_keys", "export", "fps", "onto")
BATCH_KEYS = ("deadline",)


@dataclass(frozen=True)
class Plan:
    """The steps of every clip: ``optimize`` holds the optimize command's options that differ from
    its defaults (by argparse ``dest``); ``reduce_keys`` (degrees) refits clips whose curves have a key
    on nearly every frame; ``export`` (a convert format) and ``fps``; ``deadline`` seconds per clip;
    ``onto``: the scene (absolute path) whose rig receives the curves of the ``.anim`` clips."""

    optimize: Mapping[str, Any] = field(default_factory=dict)
    reduce_keys: float | None = None
    export: str | None = None
    fps: float | str | None = None  # samples per second, or "auto" (convert's --fps auto)
    deadline: float | None = None
    onto: str | None = None

    def as_dict(self) -> dict[str, Any]:
        return {
            "optimize": {k: self.optimize[k] for k in sorted(self.optimize)},
            "convert": {
                "reduce_keys": self.reduce_keys,
                "export": self.export,
                "fps": self.fps,
                "onto": self.onto,
            },
            "batch": {"deadline": self.deadline},
        }

    def canonical(self) -> str:
        return json.dumps(self.as_dict(), sort_keys=True, separators=(",", ":"))

    def digest(self) -> str:
        """The plan's own hash (its plugins' and its ``onto`` scene's bytes included): which plan a
        manifest line ran."""
        h = hashlib.sha256(self.canonical().encode())
        for path in self.optimize.get("plugin", None) or []:
            h.update(_file_bytes(path))
        for chunk in input_bytes(self.onto) if self.onto else []:
            h.update(hashlib.sha256(chunk).digest())
        return h.hexdigest()[:16]

    @staticmethod
    def from_dict(data: Mapping[str, Any]) -> Plan:
        """The plan :meth:`as_dict` wrote (``OUTDIR/plans/DIGEST.json``)."""
        convert = data.get("convert", {})
        return Plan(
            dict(data.get("optimize", {})),
            convert.get("reduce_keys"),
            convert.get("export"),
            convert.get("fps"),
            data.get("batch", {}).get("deadline"),
            convert.get("onto"),
        )


def versions() -> dict[str, str]:
    """The versions of what computes a clip: a new one recomputes every clip."""
    import mujoco
    import nlopt
    import numpy

    import optimo_rt

    return {
        "optimo_rt": optimo_rt.__version__,
        "mujoco": str(mujoco.__version__),
        "nlopt": str(nlopt.__version__),
        "numpy": str(numpy.__version__),
        "python": f"{sys.version_info.major}.{sys.version_info.minor}",
        "source": source_digest(),
    }


def source_digest() -> str:
    """A hash of the package's Python source but the editor's (``ui/``): its defaults (the
    regularization, the cost terms) change a clip's result without a new version number."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        relative = path.relative_to(root).as_posix()
        if not relative.startswith("ui/"):
            h.update(relative.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def clip_key(source: str, plan: Plan, code_versions: Mapping[str, str]) -> str:
    """A clip's identity: a hash of its input's bytes (a .gltf's buffers and images too), the plan
    and the versions. Any problem reading the input is an :class:`InputError` naming it."""
    h = hashlib.sha256()
    for chunk in input_bytes(source):
        h.update(hashlib.sha256(chunk).digest())
    h.update(plan.canonical().encode())
    h.update(plan.digest().encode())
    h.update(json.dumps(dict(code_versions), sort_keys=True).encode())
    return h.hexdigest()[:20]


def input_bytes(source: str) -> list[bytes]:
    if source.startswith(BUILTIN_PREFIX):
        from optimo_rt.io.scenes import dumps_scene, load_scene

        return [source.encode(), dumps_scene(load_scene(source)).encode()]
    data = _file_bytes(source)
    out = [data]
    if source.lower().endswith(".gltf"):
        for uri in _gltf_uris(data):
            path = Path(source).parent / uri
            if path.is_file():
                out.append(path.name.encode() + b"\0" + _file_bytes(str(path)))
    return out


def _gltf_uris(data: bytes) -> list[str]:
    try:
        doc = json.loads(data)
    except (ValueError, UnicodeDecodeError):
        return []  # the import reports what is wrong with it
    if not isinstance(doc, dict):
        return []
    uris = []
    for kind in ("buffers", "images"):
        items = doc.get(kind)
        for item in items if isinstance(items, list) else []:
            uri = item.get("uri") if isinstance(item, dict) else None
            if isinstance(uri, str) and not uri.startswith("data:"):
                from urllib.parse import unquote

                uris.append(unquote(uri))
    return uris


def _file_bytes(path: str) -> bytes:
    try:
        return Path(path).read_bytes()
    except OSError as e:
        raise InputError(str(path), "", e.strerror or str(e)) from None


# --- inputs -----------------------------------------------------------------------------------------


def expand_inputs(inputs: Sequence[str], outdir: str | Path | None = None, anim: bool = False) -> list[str]:
    """Files, folders (every importable file below, sorted; hidden ones and ``outdir`` left out),
    globs (``**`` included) and ``builtin:NAME``, in the order given, each file once. ``anim``: the plan
    has a rig for ``.anim`` clips (``onto``): folders give theirs too; without it a ``.anim`` named is an
    error, as in ``convert``."""
    skip = Path(outdir).resolve() if outdir is not None else None
    suffixes = (*IMPORTED_SUFFIXES, ANIM_SUFFIX) if anim else IMPORTED_SUFFIXES
    out: list[str] = []
    seen: set[str] = set()

    def add(path: str) -> None:
        if not anim and path.lower().endswith(ANIM_SUFFIX):
            raise InputError(path, "", ANIM_NEEDS_RIG)
        real = path if path.startswith(BUILTIN_PREFIX) else os.path.realpath(path)
        if real not in seen:
            seen.add(real)
            out.append(path if path.startswith(BUILTIN_PREFIX) else str(Path(path).absolute()))

    for item in inputs:
        if item.startswith(BUILTIN_PREFIX):
            add(item)
        elif os.path.isdir(item):
            found = list(_below(Path(item), skip, suffixes))
            if not found:
                raise InputError(item, "", f"no clip in this folder (files ending {', '.join(suffixes)})")
            for path in found:
                add(str(path))
        elif os.path.exists(item):
            add(item)
        elif glob.has_magic(item):
            matches = sorted(p for p in glob.glob(item, recursive=True) if os.path.isfile(p))
            if not matches:
                raise InputError(item, "", "no file matches this pattern")
            for match in matches:
                add(match)
        else:
            raise InputError(item, "", "no such file or folder")
    return out


def _below(folder: Path, skip: Path | None, suffixes: tuple[str, ...]) -> Iterable[Path]:
    for root, dirs, files in os.walk(folder):
        here = Path(root)
        dirs[:] = sorted(
            d for d in dirs if not d.startswith(".") and (skip is None or (here / d).resolve() != skip)
        )
        for name in sorted(files):
            if not name.startswith(".") and name.lower().endswith(suffixes):
                yield here / name


def clip_name(source: str) -> str:
    """How a clip is shown: its file name (with its folder's name) or ``builtin:NAME``."""
    if source.startswith(BUILTIN_PREFIX):
        return source
    p = Path(source)
    return f"{p.parent.name}/{p.name}" if p.parent.name else p.name


# --- the plan from the command line and from a file --------------------------------------------------


def planned_actions(optimize_parser: argparse.ArgumentParser) -> list[argparse.Action]:
    """The optimize command's options that a plan carries (all but where its outputs go)."""
    return [a for a in optimize_parser._actions if a.option_strings and a.dest not in NOT_PLANNED]


def plan_from_args(args: argparse.Namespace, actions: Sequence[argparse.Action]) -> Plan:
    """The plan file's plan (``--plan``), with every option given on the command line over it."""
    base = read_plan_file(args.plan, actions) if args.plan else Plan()
    optimize = dict(base.optimize)
    for action in actions:
        value = getattr(args, action.dest, None)
        if value is not None and value != action.default:
            optimize[action.dest] = value
    if optimize.get("plugin"):  # a worker on another machine or folder loads them by absolute path
        optimize["plugin"] = [str(Path(p).resolve()) for p in optimize["plugin"]]
    plan = Plan(
        optimize,
        args.reduce_keys if args.reduce_keys is not None else base.reduce_keys,
        args.export if args.export is not None else base.export,
        args.fps if args.fps is not None else base.fps,
        args.deadline if args.deadline is not None else base.deadline,
        _scene_path(args.onto, Path.cwd()) if args.onto is not None else base.onto,
    )
    check_plan(plan, args.plan or "")
    plan.digest()  # reads the plugins: a missing one is the only line, before any cluster starts
    return plan


def _scene_path(path: str, folder: Path) -> str:
    """A scene named by a plan, as a worker anywhere reads it: ``builtin:NAME`` or an absolute path."""
    return path if path.startswith(BUILTIN_PREFIX) else str((folder / path).resolve())


def check_plan(plan: Plan, source: str) -> None:
    """The plan's own numbers (a clip's options are checked against each clip by the optimize code)."""

    def where(option: str, section: str, key: str) -> tuple[str, str]:
        return (source, f"[{section}] {key}") if source else (option, "")

    if plan.reduce_keys is not None and not (plan.reduce_keys > 0 and plan.reduce_keys < float("inf")):
        raise InputError(
            *where("--reduce-keys", "convert", "reduce_keys"), "the tolerance must be degrees > 0"
        )
    if plan.fps is not None:
        if plan.fps != AUTO_FPS and not (isinstance(plan.fps, float) and 0 < plan.fps < float("inf")):
            raise InputError(
                *where("--fps", "convert", "fps"), "the rate must be samples per second > 0, or auto"
            )
        if plan.export not in ("gltf", "bvh"):
            raise InputError(
                *where("--fps", "convert", "fps"), "only sampled exports (--export gltf or bvh) take a rate"
            )
    if plan.export is not None and plan.export not in EXPORT_SUFFIX:
        raise InputError(*where("--export", "convert", "export"), f"choose from {', '.join(EXPORT_SUFFIX)}")
    if plan.deadline is not None and not 0 < plan.deadline < float("inf"):
        raise InputError(*where("--deadline", "batch", "deadline"), "the deadline must be seconds > 0")


def read_plan_file(path: str, actions: Sequence[argparse.Action]) -> Plan:
    """A plan file: TOML (``.toml``) or JSON, sections ``[optimize]`` (the optimize command's options,
    ``max_evals`` or ``max-evals``), ``[convert]`` (``reduce_keys``, ``export``, ``fps``) and
    ``[batch]`` (``deadline``). Each value is checked as the command line checks it."""
    raw = _file_bytes(path)
    data: Any
    if path.lower().endswith(".toml"):
        try:
            import tomllib
        except ImportError:  # Python 3.10
            raise InputError(path, "", "a TOML plan needs Python 3.11 or later; write it as JSON") from None
        try:
            data = tomllib.loads(raw.decode("utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
            raise InputError(path, "", f"not valid TOML: {e}") from None
    else:
        try:
            data = json.loads(raw)
        except (ValueError, UnicodeDecodeError) as e:
            raise InputError(path, "", f"not valid JSON: {e}") from None
    if not isinstance(data, dict):
        raise InputError(path, "", "a plan is a table (object) with sections optimize, convert, batch")
    for section in data:
        if section not in ("optimize", "convert", "batch"):
            raise InputError(path, section, "unknown section: the sections are optimize, convert, batch")
        if not isinstance(data[section], dict):
            raise InputError(path, section, "a section is a table (object) of options")
    by_dest = {a.dest: a for a in actions}
    optimize: dict[str, Any] = {}
    for key, value in data.get("optimize", {}).items():
        dest = key.replace("-", "_")
        if dest not in by_dest:
            raise InputError(
                path, f"[optimize] {key}", f"unknown option; known: {', '.join(sorted(by_dest))}"
            )
        optimize[dest] = _option_value(by_dest[dest], value, path, f"[optimize] {key}")
    convert = {k.replace("-", "_"): v for k, v in data.get("convert", {}).items()}
    batch = {k.replace("-", "_"): v for k, v in data.get("batch", {}).items()}
    for section, values, known in (("convert", convert, CONVERT_KEYS), ("batch", batch, BATCH_KEYS)):
        for key in values:
            if key not in known:
                raise InputError(path, f"[{section}] {key}", f"unknown option; known: {', '.join(known)}")
    fps = convert.get("fps")
    numbers = {"reduce_keys": _number(convert.get("reduce_keys"), path, "[convert] reduce_keys")}
    numbers["fps"] = fps if fps == AUTO_FPS else _number(fps, path, "[convert] fps")
    export = convert.get("export")
    if export is not None and not isinstance(export, str):
        raise InputError(path, "[convert] export", f"expected one of {', '.join(EXPORT_SUFFIX)}")
    deadline = _number(batch.get("deadline"), path, "[batch] deadline")
    onto = convert.get("onto")
    if onto is not None and not isinstance(onto, str):
        raise InputError(path, "[convert] onto", "expected the path of the scene whose rig takes .anim clips")
    if onto is not None:
        onto = _scene_path(onto, Path(path).parent)  # relative to the plan file
    plan = Plan(optimize, numbers["reduce_keys"], export, numbers["fps"], deadline, onto)
    check_plan(plan, path)
    return plan


def _number(value: Any, path: str, place: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(path, place, f"expected a number, not {value!r}")
    return float(value)


def _option_value(action: argparse.Action, value: Any, path: str, place: str) -> Any:
    """A plan file's value as the command line's parser would have made it from the words."""
    if action.nargs == 0:  # a flag
        if not isinstance(value, bool):
            raise InputError(path, place, "expected true or false")
        return value
    many = isinstance(action, argparse._AppendAction)
    items = value if many and isinstance(value, list) else [value]
    if not many and isinstance(value, list):
        raise InputError(path, place, "expected one value, not a list")
    out = []
    for item in items:
        if isinstance(item, bool) or not isinstance(item, str | int | float):
            raise InputError(path, place, f"expected a value as on the command line, not {item!r}")
        try:
            converted = action.type(str(item)) if callable(action.type) else str(item)
        except (TypeError, ValueError):
            raise InputError(path, place, f"{item!r} is not a valid value") from None
        if action.choices is not None and converted not in action.choices:
            raise InputError(path, place, f"{item!r}: choose from {', '.join(map(str, action.choices))}")
        out.append(converted)
    return out if many else out[0]
