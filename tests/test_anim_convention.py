"""The .anim tangent convention, checked against an evaluator written here from Autodesk's reading.

The reference (the devkit's ``animEngine`` and ``MFnAnimCurve``): a fixed tangent (angle a in the
file's angular unit, weight w) is the vector ``3 w (cos a, sin a)`` in (seconds, internal units:
radians for angular curves, centimetres for linear ones); the segment's Bezier control points lie a
third of that vector from the keys. A non-weighted curve keeps the direction only, control points a
third of the segment away in time. This file parses and evaluates .anim text on its own (no code of
optimo_rt.io.maya_anim), by bisection on the Bezier's time polynomial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from optimo_rt.io.maya_anim import dumps_anim, import_anim, read_anim
from optimo_rt.io.scenes import load_scene
from optimo_rt.model.builtin import BUILTIN
from optimo_rt.model.curves import Channel
from optimo_rt.model.rig import Joint, Rig
from optimo_rt.model.scene import Scene, Settings
from tests.conftest import shared_file

RATES = {"game": 15.0, "film": 24.0, "pal": 25.0, "ntsc": 30.0, "show": 48.0, "palf": 50.0, "ntscf": 60.0}
TO_RAD = {"deg": math.pi / 180.0, "rad": 1.0, "min": math.pi / 10800.0, "sec": math.pi / 648000.0}
TO_CM = {"mm": 0.1, "cm": 1.0, "m": 100.0, "in": 2.54}


@dataclass
class RefCurve:
    node: str
    attr: str
    output: str = "unitless"
    weighted: bool = False
    keys: list[list[str]] = field(default_factory=list)


def parse(text: str) -> tuple[dict[str, str], list[RefCurve]]:
    header: dict[str, str] = {}
    curves: list[RefCurve] = []
    in_keys = False
    for raw in text.splitlines():
        line = raw.strip().rstrip(";").strip()
        words = line.split()
        if not words:
            continue
        if words[0] == "keys":
            in_keys = True
        elif words[0] == "}":
            in_keys = False
        elif in_keys:
            curves[-1].keys.append(words)
        elif words[0] == "anim" and len(words) == 7:
            curves.append(RefCurve(node=words[3], attr=words[2]))
        elif curves and words[0] == "output":
            curves[-1].output = words[1]
        elif curves and words[0] == "weighted":
            curves[-1].weighted = words[1] == "1"
        elif len(words) == 2:
            header[words[0]] = words[1]
    return header, curves


def reference_evaluate(header: dict[str, str], curve: RefCurve, seconds: np.ndarray) -> np.ndarray:
    """Values (internal units) of ``curve`` at ``seconds`` (the file's frame 0 being 0 s)."""
    fps = RATES[header["timeUnit"]]
    ang = TO_RAD[header["angularUnit"]]
    to_internal = {"angular": ang, "linear": TO_CM[header["linearUnit"]]}.get(curve.output, 1.0)
    x = np.array([float(k[0]) / fps for k in curve.keys])
    y = np.array([float(k[1]) * to_internal for k in curve.keys])
    tan_in, tan_out = [], []
    for k in curve.keys:
        assert k[2] == "fixed" and k[3] == "fixed", "the reference reads fixed tangents only"
        a_in, w_in, a_out, w_out = (float(v) for v in k[7:11])
        tan_in.append((3 * w_in * math.cos(a_in * ang), 3 * w_in * math.sin(a_in * ang)))
        tan_out.append((3 * w_out * math.cos(a_out * ang), 3 * w_out * math.sin(a_out * ang)))
    out = np.empty_like(seconds)
    for n, s in enumerate(seconds):
        if s <= x[0]:
            out[n] = y[0]
            continue
        if s >= x[-1]:
            out[n] = y[-1]
            continue
        i = int(np.searchsorted(x, s, side="right") - 1)
        span = x[i + 1] - x[i]
        px = [x[i], 0.0, 0.0, x[i + 1]]
        py = [y[i], 0.0, 0.0, y[i + 1]]
        (ox, oy), (ix, iy) = tan_out[i], tan_in[i + 1]
        if not curve.weighted:  # direction only, a third of the segment in time
            ox, oy = span, span * oy / ox
            ix, iy = span, span * iy / ix
        px[1], py[1] = x[i] + ox / 3, y[i] + oy / 3
        px[2], py[2] = x[i + 1] - ix / 3, y[i + 1] - iy / 3

        def bez(p: list[float], u: float) -> float:
            v = 1 - u
            return v * v * v * p[0] + 3 * v * v * u * p[1] + 3 * v * u * u * p[2] + u * u * u * p[3]

        lo, hi = 0.0, 1.0
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            if bez(px, mid) < s:
                lo = mid
            else:
                hi = mid
        out[n] = bez(py, 0.5 * (lo + hi))
    return out


def _scene_channels(scene: Scene) -> dict[tuple[str, str], tuple[Channel, float]]:
    """(node, attr) -> (channel, internal units per scene unit)."""
    out: dict[tuple[str, str], tuple[Channel, float]] = {}
    ik = scene.rig.ik_joints()
    for i, j in enumerate(scene.rig.joints):
        for axis, attr in enumerate(("rotateX", "rotateY", "rotateZ")):
            if j.channels[axis].animated and i not in ik:
                out[(j.name, attr)] = (j.channels[axis], 1.0)
        for axis, attr in enumerate(("translateX", "translateY", "translateZ")):
            if j.translation is not None and j.translation[axis].animated:
                out[(j.name, attr)] = (j.translation[axis], scene.settings.meters_per_unit * 100.0)
    for h in scene.rig.ik_handles:
        for axis, attr in enumerate(("translateX", "translateY", "translateZ")):
            if h.channels[axis].animated:
                out[(h.name, attr)] = (h.channels[axis], scene.settings.meters_per_unit * 100.0)
    return out


def _export_error(scene: Scene, angular: str, linear: str) -> float:
    header, curves = parse(dumps_anim(scene, angular, linear))
    channels = _scene_channels(scene)
    assert {(c.node, c.attr) for c in curves} == set(channels)
    worst = 0.0
    for c in curves:
        channel, to_internal = channels[(c.node, c.attr)]
        frames = np.linspace(channel.keys[0, 0], channel.keys[-1, 0], 301)
        ours = channel.evaluate(frames)[0] * to_internal
        ref = reference_evaluate(header, c, frames / scene.fps)
        worst = max(worst, float(np.max(np.abs(ref - ours)) / to_internal))
    return worst


@pytest.mark.parametrize("spec", [f"builtin:{n}" for n in sorted(BUILTIN)])
@pytest.mark.parametrize(("angular", "linear"), [("deg", "cm"), ("rad", "m"), ("min", "in")])
def test_export_reads_in_the_reference_as_the_scene_plays(spec: str, angular: str, linear: str) -> None:
    """Every exported curve, evaluated the devkit's way, is the scene's curve (radians / scene units)."""
    assert _export_error(load_scene(spec), angular, linear) < 1e-9


def test_export_of_the_optimo_stick_figure(stick_figure_path: Path) -> None:
    assert _export_error(load_scene(stick_figure_path), "deg", "cm") < 1e-9


def _one_joint(fps: float, frames: tuple[float, float], mpu: float = 1.0) -> Scene:
    z = (Channel(), Channel(), Channel())
    joints = (Joint("root", -1, (0.0, 0.0, 0.0), z), Joint("arm", 0, (0.0, 1.0, 0.0), z))
    return Scene(Rig(joints), frames[0], frames[1], fps, settings=Settings(meters_per_unit=mpu))


HAND_WRITTEN = """animVersion 1.1;
mayaVersion 2024;
timeUnit film;
linearUnit cm;
angularUnit deg;
startTime 1;
endTime 25;
anim rotate.rotateZ rotateZ arm 1 0 0;
animData {
  input time;
  output angular;
  weighted WEIGHTED;
  preInfinity constant;
  postInfinity constant;
  keys {
    1 0 fixed fixed 1 0 0 0 0.1 60 0.12;
    9 80 fixed fixed 1 0 0 -5 0.2 -5 0.05;
    25 -30 fixed fixed 1 0 0 10 0.3 10 0.3;
  }
}
"""


@pytest.mark.parametrize("weighted", ["1", "0"])
def test_import_plays_a_hand_written_file_as_the_reference_does(tmp_path: Path, weighted: str) -> None:
    text = HAND_WRITTEN.replace("WEIGHTED", weighted)
    p = tmp_path / "arm.anim"
    p.write_text(text)
    scene = import_anim(read_anim(p), _one_joint(24.0, (1.0, 25.0)))
    channel = scene.rig.joints[1].channels[2]
    header, curves = parse(text)
    frames = np.linspace(1.0, 25.0, 481)
    ref = reference_evaluate(header, curves[0], frames / 24.0)  # equal rates: scene frame = file frame
    np.testing.assert_allclose(channel.evaluate(frames)[0], ref, atol=1e-10)
    if weighted == "1":
        # the out handle of key 1 is 0.12 s long along 60 degrees (radians per second): its x is
        # 0.06 s = 1.44 frames at 24 fps
        assert channel.keys[0, 4] == pytest.approx(0.12 * math.cos(math.radians(60)) * 24.0)


def test_import_of_a_linear_curve_reads_tangents_in_centimetres(tmp_path: Path) -> None:
    """A translate curve in metres: values convert from metres, tangent y stays in centimetres."""
    conductor = load_scene("builtin:conductor")
    handle = conductor.rig.ik_handles[0].name
    text = f"""animVersion 1.1;
timeUnit ntsc;
linearUnit m;
angularUnit deg;
anim translate.translateY translateY {handle} 0 0 0;
animData {{
  input time;
  output linear;
  weighted 1;
  keys {{
    1 0.5 fixed fixed 1 0 0 0 0.1 80 0.3;
    31 1.5 fixed fixed 1 0 0 -45 0.2 -45 0.2;
  }}
}}
"""
    p = tmp_path / "ik.anim"
    p.write_text(text)
    scene = import_anim(read_anim(p), conductor)
    channel = scene.rig.ik_handles[0].channels[1]
    header, curves = parse(text)
    frames = np.linspace(1.0, 25.0, 97)  # scene frames at 24 fps: file frames 1 + (f - 1) * 30 / 24
    seconds = (1.0 + (frames - 1.0) * 30.0 / 24.0) / 30.0
    ref_cm = reference_evaluate(header, curves[0], seconds)
    np.testing.assert_allclose(channel.evaluate(frames)[0] * conductor.settings.meters_per_unit * 100, ref_cm,
                               atol=1e-9)  # fmt: skip


def test_anim_lines_carry_depth_children_and_attribute_index() -> None:
    """As Maya's own files do (example.anim writes `anim joint1 0 1 0;`, `... joint2 0 1 4;`)."""
    maya = shared_file("maya_anim/ssbh_editor_fork/example.anim").read_text()
    idx = [line.split()[-1].rstrip(";") for line in maya.splitlines() if " joint2 " in line]
    assert idx == [str(i) for i in range(10)]  # Maya numbers a node's attributes 0, 1, 2, ...
    text = dumps_anim(load_scene("builtin:waving"))
    anim_lines = [line.rstrip(";").split() for line in text.splitlines() if line.startswith("anim ")]
    scene = load_scene("builtin:waving")
    rig = scene.rig
    seen: list[str] = []
    depth_of: dict[str, int] = {}
    for words in anim_lines:
        node = words[1] if len(words) == 5 else words[3]
        depth, children, index = (int(w) for w in words[-3:])
        i = rig.index(node)
        d, k = 0, i
        while rig.joints[k].parent >= 0:
            k = rig.joints[k].parent
            d += 1
        assert depth == d and children == len(rig.children(i))
        depth_of[node] = d
        if len(words) == 7:
            assert index == sum(1 for w in anim_lines if len(w) == 7 and w[3] == node and int(w[-1]) < index)
        if node not in seen:
            seen.append(node)
    # depth-first order: the nodes that follow a node, up to the next one no deeper, are its descendants
    for pos, name in enumerate(seen):
        below: set[str] = set()
        for other in seen[pos + 1 :]:
            if depth_of[other] <= depth_of[name]:
                break
            below.add(other)
        descendants: set[str] = set()
        todo = rig.children(rig.index(name))
        while todo:
            k = todo.pop()
            descendants.add(rig.joints[k].name)
            todo += rig.children(k)
        assert below == descendants


def test_a_travelling_root_goes_out_and_back_as_translate_curves(tmp_path: Path) -> None:
    from dataclasses import replace

    from optimo_rt.model.curves import auto_tangents

    waving = load_scene("builtin:waving")
    walk = Channel(0.0, auto_tangents([1.0, 20.0, 48.0], [0.0, 0.8, 2.0], "spline"))
    root = replace(waving.rig.joints[0], translation=(walk, Channel(1.0), Channel(0.0)))
    scene = replace(waving, rig=Rig((root, *waving.rig.joints[1:]), waving.rig.ik_handles))
    text = dumps_anim(scene)
    header, curves = parse(text)
    tx = next(c for c in curves if c.node == root.name and c.attr == "translateX")
    frames = np.linspace(1.0, 48.0, 95)
    ref_cm = reference_evaluate(header, tx, frames / scene.fps)
    np.testing.assert_allclose(ref_cm / 100.0, walk.evaluate(frames)[0], atol=1e-12)  # metres
    path = tmp_path / "walk.anim"
    path.write_text(text)
    back = import_anim(read_anim(path), waving)
    assert back.rig.joints[0].translation is not None
    np.testing.assert_allclose(back.rig.joints[0].translation[0].keys, walk.keys, atol=1e-12)
