"""Blender (the ``bpy`` module from the package index) as an independent reader and writer of the
files optimo-rt exchanges, for the tests.

Blender runs in a child process (its state is global and it is slow to start): a script reads or
writes a file and prints one JSON line back. ``OPTIMO_BPY_PATH`` may name a folder put in front of
the child's ``sys.path`` (``pip install --target DIR bpy``: bpy 5.0 wants numpy 1.26, which that
folder then holds without touching the environment's own numpy); ``OPTIMO_RT_BLENDER_PYTHON`` may
name another Python that has bpy. Where bpy cannot be imported
the tests that need it skip and say why.

Blender's importers turn glTF's and BVH's Y-up into its Z-up, ``(x, y, z) -> (x, -z, y)``; the
readings here are turned back, so they compare with optimo-rt's own axes directly.
"""

from __future__ import annotations

import functools
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

_MARK = "OPTIMO_BLENDER_JSON "

_PRELUDE = """
import json, sys
import bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
args = json.loads(sys.argv[1])
def reply(value):
    print("OPTIMO_BLENDER_JSON " + json.dumps(value), flush=True)
def read(path):
    if path.lower().endswith(".bvh"):
        bpy.ops.import_anim.bvh(filepath=path, **args.get("bvh_options", {}))
    else:
        bpy.ops.import_scene.gltf(filepath=path, **args.get("gltf_options", {}))
    return next(o for o in bpy.data.objects if o.type == "ARMATURE")
def heads(arm, frames=None, seconds=None):
    out = {b.name: [] for b in arm.pose.bones}
    scene = bpy.context.scene
    if seconds is not None:  # glTF time 0 is Blender's frame 0
        frames = [s * scene.render.fps / scene.render.fps_base for s in seconds]
    for f in frames:
        whole = int(f // 1)
        scene.frame_set(whole, subframe=f - whole)
        for b in arm.pose.bones:
            x, y, z = arm.matrix_world @ b.head
            out[b.name].append([x, z, -y])  # Blender's Z-up back to the file's Y-up
    return out
"""


def _python() -> str:
    return os.environ.get("OPTIMO_RT_BLENDER_PYTHON") or sys.executable


def _env() -> dict[str, str]:
    env = dict(os.environ)
    extra = os.environ.get("OPTIMO_BPY_PATH")
    env["PYTHONPATH"] = extra or ""  # the child needs bpy only, never this checkout's modules
    return env


@functools.cache
def _missing() -> str | None:
    """Why Blender cannot run here (None: it can)."""
    probe = subprocess.run(
        [_python(), "-c", "import bpy, numpy; bpy.ops.import_scene.gltf; bpy.ops.import_anim.bvh"],
        capture_output=True, text=True, env=_env(), timeout=600,
    )  # fmt: skip
    if probe.returncode == 0:
        return None
    last = (probe.stderr.strip().splitlines() or ["no output"])[-1]
    return f"needs Blender's bpy module (pip install bpy; OPTIMO_BPY_PATH names a folder holding it): {last}"


def run_blender(script: str, **args: Any) -> Any:
    """Run ``script`` (after a prelude that defines ``args``, ``reply``, ``read`` and ``heads``) in a
    fresh Blender; the value it passed to ``reply``. Skips the test where Blender is absent."""
    why = _missing()
    if why is not None:
        pytest.skip(why)
    proc = subprocess.run(
        [_python(), "-c", _PRELUDE + script, json.dumps(args)],
        capture_output=True, text=True, env=_env(), timeout=600,
    )  # fmt: skip
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith(_MARK)]
    assert proc.returncode == 0 and lines, proc.stdout[-2000:] + proc.stderr[-2000:]
    return json.loads(lines[-1][len(_MARK) :])


def bone_heads(
    path: Path, frames: list[float] | None = None, seconds: list[float] | None = None, **args: Any
) -> dict[str, np.ndarray]:
    """Each bone's head (F, 3), in the file's Y-up axes and units, after Blender imported ``path``: at
    Blender frames ``frames`` (a BVH's first frame is Blender's frame 1) or at ``seconds`` (a glTF's
    time 0 is Blender's frame 0), fractional frames evaluated as subframes."""
    script = "reply(heads(read(args['path']), args['frames'], args['seconds']))"
    got = run_blender(script, path=str(path), frames=frames, seconds=seconds, **args)
    return {name: np.array(v, dtype=np.float64) for name, v in got.items()}
