"""Frame time of the viewport at 1280x720 offscreen (EGL), split into bone upload, draw and readback.

For the Fox (when ../shared/data is there) and builtin:waving. Side by side, an empty frame (clear and
readback only) gives the pipeline's fixed cost; ``ratio`` is a full frame against it.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from benchmarks.common import ROOT, parser, report
from optimo_rt.io.scenes import load_scene
from optimo_rt.model.pose import pose_angles
from optimo_rt.render.characters import load_character
from optimo_rt.render.context import renderer_name, standalone_context
from optimo_rt.render.offscreen import framing_camera
from optimo_rt.render.viewport import Frame, Viewport

FOX = ROOT.parent / "shared" / "data" / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"


def measure(ctx: object, spec: str, frames: int = 60) -> dict[str, object]:
    scene = load_scene(spec)
    character, _ = load_character(scene)
    vp = Viewport(ctx, scene, character, (1280, 720))
    times = np.linspace(scene.min_frame, scene.max_frame, frames)
    angles = pose_angles(scene, times)
    cam = framing_camera(scene, character, times)
    bones, draw, read, total, empty = [], [], [], [], []
    for k in range(frames):
        t0 = time.perf_counter()
        st = vp.draw(Frame(angles[k], cam, ghost_angles=angles[0]))
        vp.read()
        total.append(time.perf_counter() - t0)
        bones.append(st.bones)
        draw.append(st.draw)
        read.append(vp.times.readback)
        t0 = time.perf_counter()
        vp.fbo.use()
        vp.ctx.clear(0.0, 0.0, 0.0, 1.0)
        vp.ctx.finish()
        vp.fbo.read(components=3, alignment=1)
        empty.append(time.perf_counter() - t0)
    vp.release()
    med = statistics.median
    return {
        "scene": "Fox.glb" if spec == str(FOX) else spec,
        "vertices": len(character.positions),
        "joints": len(scene.rig.joints),
        "bones_ms": 1e3 * med(bones[5:]),
        "draw_ms": 1e3 * med(draw[5:]),
        "readback_ms": 1e3 * med(read[5:]),
        "frame_ms": 1e3 * med(total[5:]),
        "empty_frame_ms": 1e3 * med(empty[5:]),
        "ratio": med(total[5:]) / med(empty[5:]),
    }


def main() -> None:
    args = parser(__doc__ or "").parse_args()
    os.environ.pop("DISPLAY", None)
    ctx = standalone_context()
    specs = ([str(FOX)] if FOX.exists() else []) + ["builtin:waving"]
    rows = [measure(ctx, s) for s in specs]
    if not args.json:
        print(renderer_name(ctx))
    report(rows, args.json, [(k, "{:.2f}" if k.endswith(("ms", "ratio")) else "{}") for k in rows[0]])


if __name__ == "__main__":
    main()
