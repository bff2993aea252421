"""Seeded fuzzer of the file formats and options: mutated inputs through ``info``, ``optimize``, ``convert``.

Seeds are the tool's own scenes (native, OptiMo, .anim, glTF and BVH exports of the built-ins) and,
when ``../shared/data`` is there, the OptiMo stick figure, the Maya .anim example, the glTF Fox and
SimpleSkin and a CMU BVH. Each case mutates one seed (truncation, bit flips, wrong types, huge and
non-finite numbers, deep nesting, cycles, zero-length bones, duplicate names, keys at identical times,
out-of-range indices, ...) and runs one command on it in a forked child (its own memory limit, a
timeout, ``optimo_rt.cli.main`` called in-process there with captured output).

Outcome classes (as in issue #12): (a) exit 0 and every output sane (our own reader accepts it, no
non-finite number in it or on stdout); (b) exit 2, one error line naming the file or option, no output
file; (c) a traceback or a crash; (e) a hang past the timeout; (g) exit 0 with NaN/inf or an output our
reader rejects, or a stray file written (MUJOCO_LOG.TXT, a temporary). (x) anything else (an exit 2 that
left an output or said more than one line, another exit code).

    python -m benchmarks.fuzz_formats [--count 320] [--seed 12] [--jobs 2] [--timeout 60] [--json]
"""

from __future__ import annotations

import base64
import contextlib
import io
import json
import os
import re
import select
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
FORMATS = ("native", "optimo", "anim", "gltf", "bvh", "options")
CLASSES = ("a", "b", "c", "e", "g", "x")
MEMORY_LIMIT = 3 << 30  # bytes of address space a case may use
NUMERIC = re.compile(r"(?<![\w.])[-+]?(nan|inf|infinity)(?![\w])", re.IGNORECASE)
DEEP = 200_000  # nesting of a depth bomb


@dataclass(frozen=True)
class Seed:
    fmt: str
    name: str
    suffix: str
    data: bytes
    onto: str = ""  # a .anim seed: the scene whose rig receives it


@dataclass(frozen=True)
class Case:
    fmt: str
    seed: str
    mutation: str
    suffix: str
    data: bytes
    onto: str = ""
    options: tuple[str, ...] = ()  # an "options" case: extra command-line words
    command: str = ""  # "info", "optimize", "convert", "render-frames"
    signal: tuple[str, float] | None = None  # a stop signal the case gets (name, seconds into its command)


@dataclass
class Outcome:
    cls: str
    rc: int | None
    detail: str
    case: Case
    argv: list[str] = field(default_factory=list)
    seconds: float = 0.0


# -- seeds --------------------------------------------------------------------------------------------
def seeds(shared: Path = SHARED) -> dict[str, list[Seed]]:
    from optimo_rt.io.bvh import dumps_bvh
    from optimo_rt.io.gltf_export import gltf_bytes
    from optimo_rt.io.maya_anim import dumps_anim
    from optimo_rt.io.native import dumps_native
    from optimo_rt.io.optimo_json import dumps_optimo
    from optimo_rt.model.builtin import BUILTIN

    out: dict[str, list[Seed]] = {f: [] for f in FORMATS}
    for name in ("waving", "conductor", "fox-tail"):
        scene = BUILTIN[name]()
        out["native"].append(Seed("native", name, ".json", dumps_native(scene).encode()))
        out["optimo"].append(Seed("optimo", name, ".json", dumps_optimo(scene).encode()))
        out["anim"].append(Seed("anim", name, ".anim", dumps_anim(scene).encode(), onto=f"builtin:{name}"))
        out["bvh"].append(Seed("bvh", name, ".bvh", dumps_bvh(scene).encode()))
    fox = BUILTIN["fox-tail"]()
    out["gltf"].append(Seed("gltf", "fox-tail.glb", ".glb", gltf_bytes(fox, binary=True)))
    out["gltf"].append(Seed("gltf", "fox-tail.gltf", ".gltf", gltf_bytes(fox, binary=False)))
    out["options"].append(Seed("options", "waving", ".json", dumps_native(BUILTIN["waving"]()).encode()))
    stick = shared / "optimo-scenes" / "scene-stick-figure.json"
    if stick.is_file():
        out["optimo"].append(Seed("optimo", "stick-figure", ".json", stick.read_bytes()))
    example = shared / "maya_anim" / "ssbh_editor_fork" / "example.anim"
    if example.is_file():
        out["anim"].append(Seed("anim", "example", ".anim", example.read_bytes(), onto="builtin:waving"))
    for rel, suffix in (
        ("SimpleSkin/glTF-Embedded/SimpleSkin.gltf", ".gltf"),
        ("Fox/glTF-Binary/Fox.glb", ".glb"),
    ):
        p = shared / "gltf" / rel
        if p.is_file():
            out["gltf"].append(Seed("gltf", p.name, suffix, p.read_bytes()))
    bvh = shared / "bvh" / "cmu_via_bvh11" / "131_01.bvh"
    if bvh.is_file():
        out["bvh"].append(Seed("bvh", bvh.name, ".bvh", _short_bvh(bvh.read_text(), 60).encode()))
    return out


def _short_bvh(text: str, frames: int) -> str:
    head, _, motion = text.partition("MOTION")
    lines = [ln for ln in motion.splitlines() if ln.strip()]
    data = [ln for ln in lines if not ln.startswith(("Frames:", "Frame Time:"))][:frames]
    ft = next((ln for ln in lines if ln.startswith("Frame Time:")), "Frame Time: 0.0333333")
    return head + "MOTION\n" + f"Frames: {len(data)}\n{ft}\n" + "\n".join(data) + "\n"


# -- mutations ----------------------------------------------------------------------------------------
Rng = np.random.Generator

ODD_VALUES: list[Any] = [
    1e308,
    -1e308,
    1e300,
    1e-300,
    0,
    -1,
    0.0,
    2**31,
    2**63,
    10**7,
    "x",
    "",
    [],
    {},
    None,
    True,
    float("nan"),
    float("inf"),
    -float("inf"),
    [1e308, 1e308, 1e308],
    [0, 0, 0],
    "\u00e9\u4e2d\U0001f600",
]


def _paths(
    doc: Any, prefix: tuple[Any, ...] = (), out: list[tuple[Any, ...]] | None = None
) -> list[tuple[Any, ...]]:
    out = [] if out is None else out
    stack: list[tuple[Any, tuple[Any, ...]]] = [(doc, prefix)]
    while stack:
        node, path = stack.pop()
        if path:
            out.append(path)
        if isinstance(node, dict):
            stack.extend((v, (*path, k)) for k, v in node.items())
        elif isinstance(node, list):
            stack.extend((v, (*path, i)) for i, v in enumerate(node))
    return out


def _at(doc: Any, path: tuple[Any, ...]) -> Any:
    for p in path:
        doc = doc[p]
    return doc


DEEP_MARK = "__optimo_fuzz_deep__"


def _dumps(doc: Any) -> bytes:
    """JSON text of ``doc`` (NaN written as the NaN token); a ``DEEP_MARK`` string becomes a nesting bomb."""
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 20_000))  # a 1,100-joint OptiMo chain nests 2,200 deep
    try:
        text = json.dumps(doc, allow_nan=True)
    finally:
        sys.setrecursionlimit(limit)
    text = text.replace(json.dumps(HUGE_MARK), "1e400")
    return text.replace(json.dumps(DEEP_MARK), "[" * DEEP + "0" + "]" * DEEP).encode()


def _text_mutation(data: bytes, rng: Rng) -> tuple[str, bytes]:
    kind = str(rng.choice(["truncate", "bitflip", "delete-span", "duplicate-span"]))
    n = len(data)
    if kind == "truncate":
        return kind, data[: int(rng.integers(0, max(n, 1)))]
    if kind == "bitflip":
        b = bytearray(data)
        for _ in range(int(rng.integers(1, 9))):
            i = int(rng.integers(0, n))
            b[i] ^= 1 << int(rng.integers(0, 8))
        return kind, bytes(b)
    a = int(rng.integers(0, n))
    e = min(n, a + int(rng.integers(1, 200)))
    if kind == "delete-span":
        return kind, data[:a] + data[e:]
    return kind, data[:e] + data[a:e] + data[e:]


def _json_tree_mutation(doc: Any, rng: Rng) -> str:
    paths = _paths(doc)
    path = paths[int(rng.integers(0, len(paths)))]
    parent = _at(doc, path[:-1])
    key = path[-1]
    kind = str(rng.choice(["odd-value", "delete", "duplicate", "deep", "empty-container"]))
    if kind == "odd-value":
        value = ODD_VALUES[int(rng.integers(0, len(ODD_VALUES)))]
        parent[key] = value
        return f"{'.'.join(map(str, path))}={value!r}"
    if kind == "delete":
        del parent[key]
        return f"delete {'.'.join(map(str, path))}"
    if kind == "duplicate" and isinstance(parent, list):
        parent.insert(key, json.loads(json.dumps(parent[key])))
        return f"duplicate {'.'.join(map(str, path))}"
    if kind == "deep":
        parent[key] = DEEP_MARK
        return f"depth bomb at {'.'.join(map(str, path))}"
    parent[key] = [] if isinstance(parent[key], list) else {}
    return f"empty {'.'.join(map(str, path))}"


def _native_special(doc: Any, rng: Rng) -> str:
    joints = doc["joints"]
    kind = str(
        rng.choice(
            [
                "chain",
                "zero-length",
                "same-times",
                "self-parent",
                "two-roots",
                "huge-offset",
                "dup-name",
                "frames-huge",
                "unicode-name",
                "fps-huge-int",
                "handle-subnormal",
                "surrogate-name",
                "frames-million",
                "joints-many",
            ]
        )
    )
    if kind == "frames-million":  # issue 23's sizes: a million frames (a MemoryError after 40 s before)
        doc["frames"]["max"] = doc["frames"]["min"] + 1e6
        return kind
    if kind == "joints-many":  # a star of 5,000 joints: past the joints' bound
        base = joints[0]["name"]
        joints += [{"name": f"star{k}", "parent": base, "offset": [0, 0.01, 0]} for k in range(5000)]
        return kind
    if kind == "fps-huge-int":
        doc["frames"]["fps"] = 10**16
        return kind
    if kind == "surrogate-name":
        joints[-1]["name"] = "\ud800"
        return kind
    if kind == "handle-subnormal":
        for j in joints:
            for c in j.get("channels", {}).values():
                if len(c.get("keys", [])) >= 2 and len(c["keys"][0]) >= 5:
                    c["keys"][0][4] = 5e-324
                    return kind
        return kind
    if kind == "chain":
        base = joints[0]["name"]
        for k in range(1100):
            joints.append(
                {"name": f"link{k}", "parent": base if k == 0 else f"link{k - 1}", "offset": [0, 0.01, 0]}
            )
    elif kind == "zero-length":
        for j in joints[1:]:
            j["offset"] = [0.0, 0.0, 0.0]
    elif kind == "same-times":
        for j in joints:
            for c in j.get("channels", {}).values():
                if len(c.get("keys", [])) >= 2:
                    c["keys"][1][0] = c["keys"][0][0]
                    return kind
    elif kind == "self-parent":
        joints[-1]["parent"] = joints[-1]["name"]
    elif kind == "two-roots":
        joints[-1]["parent"] = None
    elif kind == "huge-offset":
        joints[-1]["offset"] = [1e300, 0.0, 0.0]
    elif kind == "dup-name":
        joints[-1]["name"] = joints[0]["name"]
    elif kind == "frames-huge":
        doc["frames"]["max"] = 1e7
    else:
        joints[-1]["name"] = '\u00e9\u4e2d "<&>\U0001f600'
    return kind


def _optimo_special(doc: Any, rng: Rng) -> str:
    kind = str(rng.choice(["chain", "zero-length", "huge-offset", "frames-huge", "fps-tiny"]))
    root = doc["joints"]
    if kind == "chain":
        node = root
        while node.get("children"):
            node = node["children"][0]
        template = {c: {"var": 0.0, "curve": []} for c in ("rot_x", "rot_y", "rot_z")}
        for k in range(1100):
            child = {
                "name": f"link{k}",
                "offset": [0, 0.01, 0],
                **json.loads(json.dumps(template)),
                "children": [],
            }
            node["children"] = [child]
            node = child
    elif kind == "zero-length":
        stack = list(root.get("children", []))
        while stack:
            n = stack.pop()
            n["offset"] = [0, 0, 0]
            stack.extend(n.get("children", []))
    elif kind == "huge-offset":
        root.setdefault("children", [{}])[0]["offset"] = [0.0, 1e300, 0.0]
    elif kind == "frames-huge":
        doc["max_frame"] = 1e7
    else:
        doc["frames_per_second"] = 1e-300
    return kind


def _mutate_json(seed: Seed, rng: Rng) -> tuple[str, bytes]:
    r = float(rng.random())
    if r < 0.25:
        return _text_mutation(seed.data, rng)
    doc = json.loads(seed.data)
    if r < 0.45:
        label = (_native_special if seed.fmt == "native" else _optimo_special)(doc, rng)
        return label, _dumps(doc)
    if r < 0.5:
        return "depth bomb", b"[" * DEEP + b"]" * DEEP
    return _json_tree_mutation(doc, rng), _dumps(doc)


def _mutate_anim(seed: Seed, rng: Rng) -> tuple[str, bytes]:
    lines = seed.data.decode().splitlines()
    r = float(rng.random())
    if r < 0.2:
        return _text_mutation(seed.data, rng)
    i = int(rng.integers(0, len(lines)))
    if r < 0.3:
        lines.insert(i, ";")
        return "empty statement", ("\n".join(lines) + "\n").encode()
    if r < 0.5:
        word = str(
            rng.choice(["timeUnit", "animVersion", "startTime", "endTime", "angularUnit", "linearUnit"])
        )
        value = str(
            rng.choice(["infps", "nanfps", "1e309fps", "0fps", "-24fps", "nan", "inf", "-inf", "1e308", "x"])
        )
        lines = [ln for ln in lines if not ln.startswith(word)]
        lines.insert(1, f"{word} {value};")
        return f"{word} {value}", ("\n".join(lines) + "\n").encode()
    if r < 0.8:
        keys = [k for k, ln in enumerate(lines) if re.match(r"^\s+[-\d.]", ln)]
        if keys:
            i = keys[int(rng.integers(0, len(keys)))]
        words = lines[i].split()
        if words:
            w = int(rng.integers(0, len(words)))
            words[w] = str(rng.choice(["nan", "inf", "1e308", "-1e308", "1e-300", "0", "x", ";", "1e7"]))
            lines[i] = "    " + " ".join(words) + ("" if words[-1].endswith(";") else ";")
        return f"line {i + 1} token", ("\n".join(lines) + "\n").encode()
    kind = str(rng.choice(["delete-line", "duplicate-line", "swap-lines"]))
    if kind == "delete-line":
        del lines[i]
    elif kind == "duplicate-line":
        lines.insert(i, lines[i])
    else:
        j = min(i + 1, len(lines) - 1)
        lines[i], lines[j] = lines[j], lines[i]
    return f"{kind} {i + 1}", ("\n".join(lines) + "\n").encode()


def _glb_split(data: bytes) -> tuple[Any, bytes]:
    length = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20 : 20 + length])
    rest = data[20 + length :]
    blob = rest[8:] if len(rest) >= 8 else b""
    return doc, blob


def _glb_join(doc: Any, blob: bytes) -> bytes:
    text = json.dumps(doc, allow_nan=True).encode()
    text += b" " * (-len(text) % 4)
    blob += b"\0" * (-len(blob) % 4)
    body = struct.pack("<I4s", len(text), b"JSON") + text + struct.pack("<I4s", len(blob), b"BIN\0") + blob
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def _gltf_special(doc: Any, blob: bytearray, rng: Rng) -> str:
    nodes = doc["nodes"]
    joints = doc["skins"][0]["joints"]
    kind = str(
        rng.choice(
            [
                "cycle",
                "self-child",
                "sampler-index",
                "matrix-length",
                "matrix-nan",
                "rotation-length",
                "rotation-zero",
                "skin-joint-index",
                "accessor-count",
                "buffer-index",
                "huge-translation",
                "nan-buffer",
                "buffer-view-index",
                "child-index",
                "dup-names",
                # issue 23 (the third campaign): fields that lie, numeric extremes, odd names, gimbal lock
                "count-bool",
                "count-negative",
                "count-huge-int",
                "offset-negative",
                "path-null",
                "uri-device",
                "normalized-float",
                "ibm-not-mat4",
                "minmax-lie",
                "factor-huge",
                "surrogate-name",
                "pitch-90",
            ]
        )
    )
    j0, j1 = joints[0], joints[-1]
    lie = _gltf_lie(doc, kind, j1)
    if lie is not None:
        return lie
    if kind == "cycle":
        nodes[j1].setdefault("children", []).append(j0)
    elif kind == "self-child":
        nodes[j1].setdefault("children", []).append(j1)
    elif kind == "sampler-index" and doc.get("animations"):
        doc["animations"][0]["channels"][0]["sampler"] = 999
    elif kind == "matrix-length":
        nodes[j1]["matrix"] = [1.0, 0.0, 0.0]
    elif kind == "matrix-nan":
        nodes[j1]["matrix"] = [float("nan")] * 16
    elif kind == "rotation-length":
        nodes[j1]["rotation"] = [0.0, 1.0]
    elif kind == "rotation-zero":
        nodes[j1]["rotation"] = [0.0, 0.0, 0.0, 0.0]
    elif kind == "skin-joint-index":
        joints.append(10_000)
    elif kind == "accessor-count":
        doc["accessors"][int(rng.integers(0, len(doc["accessors"])))]["count"] = 10**9
    elif kind == "buffer-index":
        doc["bufferViews"][0]["buffer"] = 7
    elif kind == "buffer-view-index":
        doc["accessors"][0]["bufferView"] = 999
    elif kind == "child-index":
        nodes[j0].setdefault("children", []).append(999)
    elif kind == "huge-translation":
        nodes[j1]["translation"] = [1e300, 0.0, 0.0]
    elif kind == "dup-names":
        for n in nodes:
            n["name"] = "same"
    else:
        floats = [
            a for a in doc["accessors"] if a.get("componentType") == 5126 and a.get("bufferView") is not None
        ]
        a = floats[int(rng.integers(0, len(floats)))]
        v = doc["bufferViews"][a["bufferView"]]
        start = (v.get("byteOffset", 0) + a.get("byteOffset", 0)) // 4 * 4
        count = max(1, v["byteLength"] // 4)
        at = start + 4 * int(rng.integers(0, count))
        if at + 4 <= len(blob):
            blob[at : at + 4] = struct.pack("<f", float(rng.choice([np.nan, np.inf, -np.inf, 3e38])))
    return kind


HUGE_MARK = "__optimo_fuzz_1e400__"  # becomes the number 1e400 in the JSON text (a float's infinity)


def _gltf_lie(doc: Any, kind: str, joint: int) -> str | None:
    """The third campaign's glTF fields that lie (None: ``kind`` is not one of them)."""
    accessors, nodes = doc["accessors"], doc["nodes"]
    if kind == "count-bool":
        accessors[0]["count"] = True
    elif kind == "count-negative":
        accessors[-1]["count"] = -1
    elif kind == "count-huge-int":
        accessors[0]["count"] = 10**16
    elif kind == "offset-negative":
        doc["bufferViews"][0]["byteOffset"] = -8
    elif kind == "path-null" and doc.get("animations"):
        doc["animations"][0]["channels"][0]["target"]["path"] = None
    elif kind == "uri-device":
        doc["buffers"][0]["uri"] = "/dev/zero"
    elif kind == "normalized-float":
        next(a for a in accessors if a.get("componentType") == 5126)["normalized"] = True
    elif kind == "ibm-not-mat4" and doc.get("skins"):
        doc["skins"][0]["inverseBindMatrices"] = next(
            i for i, a in enumerate(accessors) if a.get("type") == "VEC3"
        )
    elif kind == "minmax-lie":
        for a in accessors:
            if "min" in a:
                a["min"] = [1e9] * len(a["min"])
    elif kind == "factor-huge":
        doc["materials"] = [{"pbrMetallicRoughness": {"baseColorFactor": [HUGE_MARK, 1, 1, 1]}}]
        for mesh in doc.get("meshes", []):
            for prim in mesh.get("primitives", []):
                prim["material"] = 0
    elif kind == "surrogate-name":
        nodes[joint]["name"] = "\ud800"
    elif kind == "pitch-90":  # Ry(90) Rx(30): a valid rotation at the Euler singularity
        s = float(np.sqrt(0.5))
        c15, s15 = float(np.cos(np.radians(15))), float(np.sin(np.radians(15)))
        nodes[joint]["rotation"] = [s * s15, s * c15, -s * s15, s * c15]
    else:
        return None
    return kind


def _mutate_gltf(seed: Seed, rng: Rng) -> tuple[str, bytes]:
    r = float(rng.random())
    if r < 0.2:
        return _text_mutation(seed.data, rng)
    binary = seed.suffix == ".glb"
    if binary:
        doc, raw = _glb_split(seed.data)
    else:
        doc = json.loads(seed.data)
        uri = doc["buffers"][0].get("uri", "")
        raw = base64.b64decode(uri.split(",", 1)[1]) if uri.startswith("data:") else b""
    blob = bytearray(raw)
    label = _gltf_special(doc, blob, rng) if r < 0.6 else _json_tree_mutation(doc, rng)
    if binary:
        return label, _glb_join(doc, bytes(blob))
    if (
        raw
        and isinstance(doc.get("buffers"), list)
        and doc["buffers"]
        and isinstance(doc["buffers"][0], dict)
    ):
        doc["buffers"][0]["uri"] = (
            "data:application/octet-stream;base64," + base64.b64encode(bytes(blob)).decode()
        )
    return label, _dumps(doc)


def _mutate_bvh(seed: Seed, rng: Rng) -> tuple[str, bytes]:
    text = seed.data.decode()
    r = float(rng.random())
    if r < 0.35:
        return _text_mutation(seed.data, rng)
    if r < 0.45:
        head, _, tail = text.partition("MOTION")
        deep = "".join(
            f"JOINT d{k}\n{{\nOFFSET 0 1 0\nCHANNELS 3 Zrotation Yrotation Xrotation\n" for k in range(1100)
        )
        head = head.replace("End Site", deep + "End Site", 1) + "}\n" * 1100
        return "deep chain", (head + "MOTION" + tail).encode()
    if r < 0.6:  # issue 23: a negative CHANNELS count, an End Site holding a joint, a Z-up skeleton,
        # a header announcing ten million frames (past the keys' bound: refused before the frames)
        kind = str(rng.choice(["channels-negative", "end-site-joint", "z-up", "frames-huge-header"]))
        if kind == "frames-huge-header":
            return kind, re.sub(r"Frames:\s+\d+", "Frames: 10000000", text, count=1).encode()
        if kind == "channels-negative":
            return kind, text.replace("CHANNELS 3", "CHANNELS -2", 1).encode()
        if kind == "end-site-joint":
            inner = "JOINT toe\n{\nOFFSET 0 0 1\nCHANNELS 3 Zrotation Yrotation Xrotation\n}\n"
            at = text.find("End Site")
            close = text.find("}", at)
            return kind, (text[:close] + inner + text[close:]).encode()
        lines = []
        for line in text.splitlines():  # offsets (x, y, z) -> (x, -z, y): the same skeleton, Z up
            words = line.split()
            if words[:1] == ["OFFSET"] and len(words) == 4:
                x, y, z = words[1:]
                line = f"OFFSET {x} {z[1:] if z.startswith('-') else '-' + z} {y}"
            lines.append(line)
        return kind, ("\n".join(lines) + "\n").encode()
    tokens = text.split(" ")
    i = int(rng.integers(0, len(tokens)))
    tokens[i] = str(
        rng.choice(["nan", "inf", "1e308", "-1e308", "0", "-1", "1e-300", "x", "{", "}", "99999999"])
    )
    return f"token {i}", " ".join(tokens).encode()


OPTION_VALUES = [
    "1e308",
    "-1",
    "0",
    "nan",
    "inf",
    "1e-300",
    "2147483648",
    "x",
    "1:1e308:1e-300",
    "1e308:1e308",
    "5:1e-300",
    "-5",
    "3",
    "5e-324",
    "10000000000000000",
    "auto",
]
OPTION_SPECS: list[tuple[str, str, Callable[[str], list[str]]]] = [
    ("optimize", "--max-evals", lambda v: ["--max-evals", v]),
    ("optimize", "--kernel", lambda v: ["--kernel", v if ":" in v else f"10:{v}"]),
    ("optimize", "--torque-weight", lambda v: ["--torque-weight", v]),
    ("optimize", "--term jerk", lambda v: ["--term", f"jerk:{v}"]),
    ("optimize", "--term pose", lambda v: ["--term", f"pose:{v}:1"]),
    ("optimize", "--term range", lambda v: ["--term", f"range:left_shoulder.rot_z:-1:{v}:1"]),
    ("optimize", "--reg", lambda v: ["--reg", v]),
    ("optimize", "--joint-reg", lambda v: ["--joint-reg", f"left_elbow={v}"]),
    ("render", "--frames", lambda v: ["--frames", v]),
    ("render", "--columns", lambda v: ["--columns", v]),
    ("render", "--size", lambda v: ["--size", f"{v}x{v}"]),
    ("convert", "--fps", lambda v: ["--fps", v]),
    ("convert", "--animation", lambda v: ["--animation", v]),
]


def mutate(seed: Seed, rng: Rng, index: int) -> Case:
    """One mutated case of ``seed``; ``index`` picks the command (the formats' commands in turn)."""
    if seed.fmt == "options":
        cmd, label, make = OPTION_SPECS[int(rng.integers(0, len(OPTION_SPECS)))]
        value = OPTION_VALUES[int(rng.integers(0, len(OPTION_VALUES)))]
        return Case(
            "options",
            seed.name,
            f"{label} {value}",
            seed.suffix,
            seed.data,
            options=tuple(make(value)),
            command=cmd,
        )
    mutators: dict[str, Callable[[Seed, Rng], tuple[str, bytes]]] = {
        "native": _mutate_json,
        "optimo": _mutate_json,
        "anim": _mutate_anim,
        "gltf": _mutate_gltf,
        "bvh": _mutate_bvh,
    }
    try:
        label, data = mutators[seed.fmt](seed, rng)
    except (
        ValueError,
        KeyError,
        IndexError,
        TypeError,
        struct.error,
    ):  # the seed did not have what it needed
        label, data = _text_mutation(seed.data, rng)
    cmds = ("info", "convert", "convert-anim") if seed.fmt == "anim" else ("info", "optimize", "convert")
    return Case(seed.fmt, seed.name, label, seed.suffix, data, onto=seed.onto, command=cmds[index % 3])


STOP_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")


def signal_cases(count: int, seed: int, pool: dict[str, list[Seed]]) -> list[Case]:
    """Unmutated seeds of every format whose command gets a stop signal at a random moment of its
    first second: ``optimize`` any stop signal (it keeps its best: exit 0, a valid output), the
    commands with nothing to keep Ctrl+C (exit 130, one line, nothing written)."""
    rng = np.random.default_rng([seed, len(FORMATS)])
    kinds = [f for f in ("native", "optimo", "gltf", "bvh") if pool.get(f)]
    out = []
    for i in range(count):
        base = pool[kinds[i % len(kinds)]]
        s = base[int(rng.integers(0, len(base)))]
        command = ("optimize", "optimize", "info", "convert")[i % 4]
        name = str(rng.choice(STOP_SIGNALS)) if command == "optimize" else "SIGINT"
        delay = round(float(rng.random()), 3)
        label = f"{name} after {delay:g} s"
        stop = (name, delay)
        out.append(Case(s.fmt, s.name, label, s.suffix, s.data, onto=s.onto, command=command, signal=stop))
    return out


def cases(fmt: str, count: int, seed: int, pool: dict[str, list[Seed]]) -> list[Case]:
    rng = np.random.default_rng([seed, FORMATS.index(fmt)])
    base = pool[fmt]
    return [mutate(base[int(rng.integers(0, len(base)))], rng, i) for i in range(count)]


# -- running a case -----------------------------------------------------------------------------------
EXPORTS = (".json", ".anim", ".glb", ".bvh", ".gltf")


def argv_for(case: Case, index: int, workdir: Path, max_evals: int = 20) -> tuple[list[str], list[Path]]:
    """The command line of a case and the output files it may write."""
    inp = workdir / f"input{case.suffix}"
    if case.fmt == "options":
        if case.command == "render":
            out = workdir / "out.png"
            return ["render", str(inp), "-o", str(out), "--size", "32x32", *case.options], [out]
        if case.command == "convert":
            out = workdir / ("out.bvh" if index % 2 else "out.glb")
            return ["convert", str(inp), str(out), *case.options], [out]
        out = workdir / "out.json"
        return ["optimize", str(inp), "--max-evals", str(max_evals), "-o", str(out), *case.options], [out]
    if case.command == "info":
        return ["info", str(inp), "--cost"] if case.fmt != "anim" and index % 2 else ["info", str(inp)], []
    if case.command == "optimize":
        out = workdir / "out.json"
        fmt = ["--format", "optimo"] if index % 2 else []
        algo = ["--algorithm", "lbfgs"] if case.fmt == "gltf" else []
        return ["optimize", str(inp), "--max-evals", str(max_evals), "-q", "-o", str(out), *fmt, *algo], [out]
    if case.fmt == "anim":
        out = workdir / ("out.anim" if case.command == "convert-anim" else "out.json")
        return ["convert", str(inp), str(out), "--onto", case.onto], [out]
    ext = EXPORTS[index // 3 % len(EXPORTS)]
    out = workdir / f"out{ext}"
    extra = ["--format", "optimo"] if ext == ".json" and index % 2 else []
    return ["convert", str(inp), str(out), *extra], [out]


def _child(argv: list[str], workdir: Path, write_fd: int, stop: tuple[str, float] | None = None) -> None:
    """In the forked child: run the CLI in-process, send back rc / stdout / stderr / traceback.
    ``stop``: send this process the signal ``stop[0]`` ``stop[1]`` seconds into the command (ignored
    once the command is over: the case's answer is what the command did with it)."""
    result: dict[str, Any] = {"rc": None, "stdout": "", "stderr": "", "traceback": ""}
    out, err = io.StringIO(), io.StringIO()
    timer: threading.Timer | None = None
    if stop is not None:
        number = getattr(signal, stop[0])
        signal.signal(number, signal.SIG_IGN)  # what the command's handlers give back at its end
        timer = threading.Timer(stop[1], os.kill, (os.getpid(), number))
        timer.daemon = True
    try:
        os.setpgid(0, 0)  # a timeout kills the case and anything it started
        os.chdir(workdir)
        if argv[0] == "render":  # a GL context in a forked process can hang: render in a fresh one
            done = subprocess.run(
                [sys.executable, "-m", "optimo_rt", *argv], capture_output=True, text=True, check=False
            )
            out.write(done.stdout)
            err.write(done.stderr)
            result["rc"] = done.returncode
            if "Traceback (most recent call last)" in done.stderr:
                result["traceback"] = done.stderr[-3000:]
        else:
            import resource

            resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            os.dup2(devnull, 2)
            from optimo_rt.cli import main

            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                if timer is not None:
                    timer.start()
                try:
                    result["rc"] = main(argv)
                except SystemExit as e:  # argparse
                    result["rc"] = e.code if isinstance(e.code, int) else 1
                finally:
                    if timer is not None:
                        timer.cancel()
    except BaseException:
        result["traceback"] = traceback.format_exc()[-3000:]
    result["stdout"], result["stderr"] = out.getvalue()[-20000:], err.getvalue()[-5000:]
    payload = json.dumps(result).encode()
    with contextlib.suppress(OSError):
        view = memoryview(payload)
        while view:
            n = os.write(write_fd, view)
            view = view[n:]
    os._exit(0)


def _numbers_finite(text: str) -> bool:
    return NUMERIC.search(text) is None


def check_output(path: Path, input_path: Path | None = None) -> str:
    """'' when our own reader accepts ``path`` and it holds no non-finite number, else what is wrong."""
    from optimo_rt.errors import InputError

    try:
        if path.suffix in (".json", ".anim", ".bvh", ".gltf"):
            text = path.read_text(encoding="utf-8")
            if not _numbers_finite(text):
                return f"non-finite number in {path.name}"
        if path.suffix == ".json":
            from optimo_rt.io.scenes import load_scene

            load_scene(path)
        elif path.suffix == ".anim":
            from optimo_rt.io.maya_anim import read_anim

            read_anim(path)
        elif path.suffix == ".bvh":
            from optimo_rt.io.bvh import read_bvh

            m = read_bvh(path)
            if not (np.isfinite(m.frames).all() and np.isfinite(m.offsets).all()):
                return f"non-finite channel in {path.name}"
        elif path.suffix in (".glb", ".gltf"):
            from optimo_rt.io.gltf import open_gltf, scene_from_gltf

            scene_from_gltf(path)
            g = open_gltf(path)
            for i in range(len(g.doc.accessors)):
                a = g.accessor(i)
                if a.dtype.kind == "f" and not np.isfinite(a).all():
                    return f"non-finite accessor {i} in {path.name}"
        elif path.suffix == ".png":
            if not path.read_bytes().startswith(b"\x89PNG"):
                return "not a PNG"
    except InputError as e:
        return f"our reader rejects {path.name}: {e.line()}"
    except Exception as e:
        return f"our reader fails on {path.name}: {type(e).__name__}: {e}"
    return ""


def classify(
    result: dict[str, Any], argv: list[str], outputs: list[Path], workdir: Path, inp: Path
) -> tuple[str, str]:
    if result.get("traceback"):
        return "c", result["traceback"].strip().splitlines()[-1]
    rc = result["rc"]
    stray = sorted(p.name for p in workdir.iterdir() if p != inp and p not in outputs)
    if rc == 0:
        if stray:
            return "g", f"stray files {stray}"
        if not _numbers_finite(result["stdout"]):
            line = next(ln for ln in result["stdout"].splitlines() if not _numbers_finite(ln))
            return "g", f"non-finite on stdout: {line.strip()[:120]}"
        for p in outputs:
            if p.exists():
                problem = check_output(p, inp)
                if problem:
                    return "g", problem
        if argv[0] in ("optimize", "convert", "render") and not any(p.exists() for p in outputs):
            return "x", "exit 0 but no output"
        return "a", ""
    lines = [ln for ln in result["stderr"].splitlines() if ln.strip() and "warning:" not in ln]
    written = [p.name for p in outputs if p.exists()]
    if rc == 130:  # a Ctrl+C ended a command that has nothing to keep: one line, nothing written
        if lines == ["optimo-rt: interrupted"] and not written and not stray:
            return "b", lines[0]
        return "x", f"exit 130: {len(lines)} lines, wrote {written + stray}: {' | '.join(lines)[:200]}"
    if rc == 2:
        named = len(lines) == 1 and (
            str(inp) in lines[0]
            or " --" in lines[0]
            or any(str(p) in lines[0] for p in outputs)
            or "builtin:" in lines[0]
        )
        if named and not written and not stray:
            return "b", lines[0]
        return "x", f"exit 2: {len(lines)} lines, wrote {written + stray}: {' | '.join(lines)[:200]}"
    return "x", f"exit {rc}: {' | '.join(lines)[:200]}"


def _preload() -> None:
    """Import what the commands use before forking: each child then starts warm."""
    import optimo_rt.cli
    import optimo_rt.io.bvh
    import optimo_rt.io.gltf_export
    import optimo_rt.io.maya_anim
    import optimo_rt.solver.session  # noqa: F401


def run_cases(
    batch: Sequence[Case],
    jobs: int = 2,
    timeout: float = 60.0,
    progress: Callable[[Outcome], None] | None = None,
    max_evals: int = 20,
) -> list[Outcome]:
    """Run every case in a forked child (at most ``jobs`` at once); outcomes in the order of ``batch``."""
    _preload()
    outcomes: list[Outcome | None] = [None] * len(batch)
    running: dict[int, tuple[int, int, float, Path, list[str], list[Path], bytearray, float]] = {}
    pending = list(range(len(batch)))
    root = Path(tempfile.mkdtemp(prefix="optimo-fuzz-"))
    try:
        while pending or running:
            while pending and len(running) < jobs:
                i = pending.pop(0)
                case = batch[i]
                workdir = root / f"case{i}"
                workdir.mkdir()
                inp = workdir / f"input{case.suffix}"
                inp.write_bytes(case.data)
                argv, outputs = argv_for(case, i, workdir, max_evals)
                r, w = os.pipe()
                pid = os.fork()
                if pid == 0:
                    os.close(r)
                    _child(argv, workdir, w, case.signal)
                os.close(w)
                now = time.monotonic()
                running[r] = (i, pid, now + timeout, workdir, argv, outputs, bytearray(), now)
            soonest = min(v[2] for v in running.values())
            ready, _, _ = select.select(list(running), [], [], max(0.0, soonest - time.monotonic()))
            for fd in list(running):
                i, pid, deadline, workdir, argv, outputs, buf, began = running[fd]
                done = False
                if fd in ready:
                    chunk = os.read(fd, 1 << 16)
                    if chunk:
                        buf += chunk
                    else:
                        done = True
                elif time.monotonic() > deadline:
                    with contextlib.suppress(ProcessLookupError, PermissionError):
                        os.killpg(pid, signal.SIGKILL)
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(pid, signal.SIGKILL)
                    os.waitpid(pid, 0)
                    os.close(fd)
                    del running[fd]
                    outcomes[i] = Outcome(
                        "e", None, f"no answer after {timeout:g} s", batch[i], argv, timeout
                    )
                    if progress:
                        progress(outcomes[i])  # type: ignore[arg-type]
                    shutil.rmtree(workdir, ignore_errors=True)
                    continue
                if not done:
                    continue
                _, status = os.waitpid(pid, 0)
                os.close(fd)
                del running[fd]
                seconds = time.monotonic() - began
                inp = workdir / f"input{batch[i].suffix}"
                if not buf:
                    sig = os.WTERMSIG(status) if os.WIFSIGNALED(status) else 0
                    outcome = Outcome("c", None, f"the process died (signal {sig})", batch[i], argv, seconds)
                else:
                    result = json.loads(bytes(buf))
                    cls, detail = classify(result, argv, outputs, workdir, inp)
                    outcome = Outcome(cls, result["rc"], detail, batch[i], argv, seconds)
                outcomes[i] = outcome
                if progress:
                    progress(outcome)
                shutil.rmtree(workdir, ignore_errors=True)
    finally:
        for fd, (_, pid, *_rest) in running.items():
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(pid, signal.SIGKILL)
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
            with contextlib.suppress(ChildProcessError):
                os.waitpid(pid, 0)
            os.close(fd)
        shutil.rmtree(root, ignore_errors=True)
    return [o for o in outcomes if o is not None]


def table(outcomes: Sequence[Outcome]) -> list[dict[str, Any]]:
    rows = []
    for fmt in FORMATS:
        mine = [o for o in outcomes if o.case.fmt == fmt]
        if not mine:
            continue
        row: dict[str, Any] = {"format": fmt, "runs": len(mine)}
        row.update({c: sum(o.cls == c for o in mine) for c in CLASSES})
        rows.append(row)
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    from benchmarks.common import parser

    p = parser("Seeded fuzzer of optimo-rt's formats and options (issue #12 outcome table).")
    p.add_argument("--count", type=int, default=320, help="cases per format (each runs one command)")
    p.add_argument("--seed", type=int, default=12)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--timeout", type=float, default=60.0, help="seconds before a case counts as a hang")
    p.add_argument("--formats", default=",".join(FORMATS))
    p.add_argument("--show", default="ceg", help="print the cases of these classes")
    args = p.parse_args(argv)
    pool = seeds()
    batch = [c for f in args.formats.split(",") for c in cases(f, args.count, args.seed, pool)]
    t0 = time.perf_counter()
    outcomes = run_cases(batch, args.jobs, args.timeout)
    rows = table(outcomes)
    if args.json:
        print(
            json.dumps(
                {"seed": args.seed, "count": args.count, "seconds": time.perf_counter() - t0, "table": rows},
                indent=2,
            )
        )
        return 0
    print(f"seed {args.seed}, {args.count} cases per format, {time.perf_counter() - t0:.0f} s")
    print("| format | runs | " + " | ".join(CLASSES) + " |")
    print("|---|---|" + "---|" * len(CLASSES))
    for r in rows:
        print(f"| {r['format']} | {r['runs']} | " + " | ".join(str(r[c]) for c in CLASSES) + " |")
    for o in outcomes:
        if o.cls in args.show:
            what = f"{o.case.fmt} {o.case.seed} {o.case.mutation[:80]!r}"
            print(f"[{o.cls}] {what}: {' '.join(o.argv[:1])}: {o.detail[:200]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
