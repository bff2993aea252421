from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from optimo_rt.cli import main
from optimo_rt.errors import InputError
from optimo_rt.io.bvh import read_bvh, sample_frames, save_bvh
from optimo_rt.io.gltf import character_from_gltf, scene_from_gltf
from optimo_rt.io.gltf_export import save_gltf
from optimo_rt.io.maya_anim import dumps_anim, import_anim, read_anim
from optimo_rt.io.scenes import load_scene
from optimo_rt.model.builtin import BUILTIN
from optimo_rt.model.curves import Channel
from optimo_rt.model.pose import pose_angles, world_matrices
from optimo_rt.model.rig import Joint, Rig
from optimo_rt.model.scene import Scene
from tests.conftest import shared_file


def _all_channels(scene: Scene) -> list[Channel]:
    return [scene.channel(r) for r in scene.channel_refs()]


def _assert_same_curves(a: Scene, b: Scene) -> None:
    for ca, cb in zip(_all_channels(a), _all_channels(b), strict=True):
        assert ca.animated == cb.animated
        if ca.animated:
            # float precision through the units: an angle near 90 degrees (steep slopes in small
            # units such as arc minutes) leaves cos(angle) a few ulps of relative precision fewer
            np.testing.assert_allclose(cb.keys, ca.keys, rtol=1e-10, atol=1e-10)
        else:
            assert cb.value == ca.value


def _scenes() -> list[str]:
    return [f"builtin:{n}" for n in sorted(BUILTIN)]


@pytest.mark.parametrize("spec", _scenes())
@pytest.mark.parametrize(("angular", "linear"), [("deg", "cm"), ("rad", "m"), ("min", "in")])
def test_anim_round_trip_keeps_keys_and_tangents(
    tmp_path: Path, spec: str, angular: str, linear: str
) -> None:
    scene = load_scene(spec)
    path = tmp_path / "motion.anim"
    path.write_text(dumps_anim(scene, angular, linear))
    back = import_anim(read_anim(path), scene)
    _assert_same_curves(scene, back)


def test_anim_round_trip_of_the_optimo_stick_figure(tmp_path: Path, stick_figure_path: Path) -> None:
    scene = load_scene(stick_figure_path)
    path = tmp_path / "stick.anim"
    path.write_text(dumps_anim(scene))
    _assert_same_curves(scene, import_anim(read_anim(path), scene))
    assert "fixed fixed" in path.read_text() and "weighted 1;" in path.read_text()


def _joints_rig(names: list[str], fps: float = 24.0) -> Scene:
    z = (Channel(), Channel(), Channel())
    joints = tuple(Joint(n, i - 1, (0.0, 0.1, 0.0), z) for i, n in enumerate(names))
    return Scene(Rig(joints), 1.0, 10.0, fps)


def test_the_real_example_anim_reads_and_imports() -> None:
    path = shared_file("maya_anim/ssbh_editor_fork/example.anim")
    anim = read_anim(path)
    assert (anim.time_unit, anim.fps, anim.angular_unit, anim.linear_unit) == ("ntscf", 60.0, "deg", "cm")
    assert len(dict.fromkeys(anim.nodes)) == 5 and len(anim.curves) == 20
    assert sum(len(c.keys) for c in anim.curves) == 60
    tx = next(c for c in anim.curves if c.node == "joint2" and c.attribute == "translateX")
    assert [(k.time, k.value, k.tin, k.tout) for k in tx.keys] == [
        (1, 1.3784618, "auto", "auto"),
        (3, 2.4244321, "auto", "auto"),
    ]
    vis = next(c for c in anim.curves if c.node == "joint5" and c.attribute == "visibility")
    assert {k.tin for k in vis.keys} == {"spline"} and {k.tout for k in vis.keys} == {"step"}
    scene = _joints_rig(["joint1", "joint2", "joint3", "joint4", "joint5"])
    notes: list[str] = []
    out = import_anim(anim, scene, notes)
    rz = out.rig.joints[4].channels[2]
    # 60 fps keys at 1, 2, 3, 4 (0, 1/60, 2/60, 3/60 s; frame 1 is 0 s) land on 24 fps frames 1, 1.4, 1.8, 2.2
    np.testing.assert_allclose(rz.keys[:, 0], [1.0, 1.4, 1.8, 2.2])
    np.testing.assert_array_equal(rz.keys[:, 1], 0.0)
    np.testing.assert_allclose(rz.keys[:, 3:5], [[-0.4 / 3, 0.4 / 3]] * 4)
    # a joint's translate curves are its translation channels (cm in the file, metres in the scene)
    moved = out.rig.joints[1].translation
    assert moved is not None and not any("translateX curve(s) skipped" in n for n in notes)
    np.testing.assert_allclose(moved[0].keys[:, 1], [0.013784618, 0.024244321])
    assert any("auto tangents approximated" in n for n in notes)


def test_tangent_types_and_units_are_converted(tmp_path: Path) -> None:
    text = """animVersion 1.1;
mayaVersion 2024;
timeUnit film;
linearUnit cm;
angularUnit deg;
anim rotate.rotateZ rotateZ arm 0 1 0;
animData {
  input time;
  output angular;
  weighted 0;
  keys {
    1 0 linear linear 1 0 0;
    11 90 fixed fixed 1 0 0 45 1 45 1;
    21 0 step step 1 0 0;
    31 90 clamped clamped 1 0 0;
  }
}
"""
    p = tmp_path / "arm.anim"
    p.write_text(text)
    notes: list[str] = []
    out = import_anim(read_anim(p), _joints_rig(["root", "arm"]), notes)
    keys = out.rig.joints[1].channels[2].keys
    np.testing.assert_allclose(keys[:, 1], np.radians([0, 90, 0, 90]))
    assert keys[0, 2] == pytest.approx(np.arctan(np.radians(90) / 10))  # linear: the secant
    # fixed 45 degrees in (seconds, radians: the internal unit): 1 radian per second = 1/24 per frame
    assert keys[1, 2] == pytest.approx(np.arctan(1.0 / 24.0))
    assert keys[2, 2] == 0.0  # step: drawn flat
    np.testing.assert_allclose(keys[:, 4], [10 / 3, 10 / 3, 10 / 3, 10 / 3])  # non-weighted: thirds
    assert any("line 14" in n and "step" in n for n in notes)


@pytest.mark.parametrize(
    ("text", "place", "needle"),
    [
        ("animVersion 1.1;\ntimeUnit warp;\n", "line 2", "unknown time unit 'warp'"),
        ("animVersion 1.1;\nangularUnit grad;\n", "line 2", "unknown angular unit"),
        ("animVersion 1.1;\nanim rotate.rotateX rotateX a 0 1 0;\nanimData {\n  keys {\n    1 0 auto auto 1 0 0;\n",
         "line 5", "ends inside a block"),
        ("animVersion 1.1;\nanim rotate.rotateX rotateX a 0 1 0;\nanimData {\n  keys {\n    1 zero auto auto 1 0 0;\n  }\n}\n",
         "line 5", "must be numbers"),
        ("animVersion 1.1;\nanim rotate.rotateX rotateX a 0 1 0;\nanimData {\n  keys {\n    1 0 curly auto 1 0 0;\n  }\n}\n",
         "line 5", "unknown tangent type 'curly'"),
        ("mayaVersion 2024;\n", "line 1", "no animVersion"),
    ],
)  # fmt: skip
def test_malformed_anim_names_the_line(tmp_path: Path, text: str, place: str, needle: str) -> None:
    p = tmp_path / "bad.anim"
    p.write_text(text)
    with pytest.raises(InputError) as e:
        read_anim(p)
    assert e.value.source == str(p) and e.value.place == place and needle in e.value.message


def test_joint_names_that_do_not_match_the_rig(tmp_path: Path) -> None:
    p = tmp_path / "other.anim"
    p.write_text(dumps_anim(load_scene("builtin:waving")))
    with pytest.raises(InputError) as e:
        import_anim(read_anim(p), load_scene("builtin:fox-tail"))
    assert (
        e.value.place.startswith("line ") and "left_elbow" in e.value.message and "tail_01" in e.value.message
    )


def _frames_match(scene: Scene, back: Scene, atol: float) -> None:
    frames = sample_frames(scene)
    a = world_matrices(scene, pose_angles(scene, frames))
    b = world_matrices(back, pose_angles(back, frames))
    idx = [back.rig.index(n) for n in scene.rig.names]
    np.testing.assert_allclose(b[:, idx], a, atol=atol)


def test_gltf_export_of_the_fox_loads_back_onto_the_fox(tmp_path: Path) -> None:
    fox = load_scene(shared_file("gltf/Fox/glTF-Binary/Fox.glb"), animation="Walk")
    out = tmp_path / "fox_walk.glb"
    save_gltf(fox, out)
    back, _ = scene_from_gltf(out)
    _frames_match(fox, back, atol=1e-3)  # centimetres; float32 quaternions
    mesh, warnings = character_from_gltf(out, back.rig)
    assert mesh.texture is not None and not warnings
    original, _ = character_from_gltf(shared_file("gltf/Fox/glTF-Binary/Fox.glb"), fox.rig)
    np.testing.assert_array_equal(mesh.positions, original.positions)


@pytest.mark.parametrize("spec", _scenes())
def test_gltf_export_of_a_generated_character_reimports(tmp_path: Path, spec: str) -> None:
    scene = load_scene(spec)
    out = tmp_path / "motion.gltf"
    save_gltf(scene, out)
    doc = json.loads(out.read_text())
    moving = sum(j.translation is not None for j in scene.rig.joints)  # a rotation each, a translation
    assert doc["asset"]["version"] == "2.0"
    assert len(doc["animations"][0]["channels"]) == len(scene.rig.joints) + moving
    back, _ = scene_from_gltf(out)
    _frames_match(scene, back, atol=1e-5)


@pytest.mark.parametrize("spec", _scenes())
def test_bvh_export_matches_forward_kinematics_at_every_frame(tmp_path: Path, spec: str) -> None:
    scene = load_scene(spec)
    out = tmp_path / "motion.bvh"
    save_bvh(scene, out)
    motion = read_bvh(out)
    assert motion.frame_time == pytest.approx(1.0 / scene.fps)
    frames = sample_frames(scene)
    ours = world_matrices(scene, pose_angles(scene, frames), frames)[:, :, :3, 3]  # translations played
    idx = [motion.names.index(n) for n in scene.rig.names]
    np.testing.assert_allclose(motion.world_positions()[:, idx], ours, atol=1e-9)


def test_convert_command(tmp_path: Path) -> None:
    anim, optimo, native = tmp_path / "w.anim", tmp_path / "w_optimo.json", tmp_path / "w.json"
    assert main(["convert", "builtin:waving", str(anim)]) == 0
    assert main(["convert", "builtin:waving", str(optimo), "--format", "optimo"]) == 0
    assert main(["convert", str(anim), str(native), "--onto", str(optimo)]) == 0  # JSON told apart by content
    _assert_same_curves(load_scene("builtin:waving"), load_scene(native))
    assert main(["convert", "builtin:fox-tail", str(tmp_path / "t.bvh")]) == 0
    assert main(["convert", "builtin:fox-tail", str(tmp_path / "t.glb")]) == 0
    proc = subprocess.run([sys.executable, "-m", "optimo_rt", "convert", str(anim), str(tmp_path / "x.json")],
                          capture_output=True, text=True)  # fmt: skip
    assert proc.returncode == 2 and "--onto" in proc.stderr and "Traceback" not in proc.stderr
    proc = subprocess.run(
        [sys.executable, "-m", "optimo_rt", "info", str(anim)], capture_output=True, text=True
    )
    assert proc.returncode == 0 and "left_elbow:" in proc.stdout and "fixed" in proc.stdout
