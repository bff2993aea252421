"""Issue 11's reproducers, checked against references that optimo-rt did not write: the Khronos
glTF-Validator, the ``bvhio`` BVH parser, scipy's quaternion slerp, Pillow-written JPEG."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from optimo_rt.cli import main
from optimo_rt.errors import InputError
from optimo_rt.io.bvh import save_bvh, scene_from_bvh
from optimo_rt.io.gltf import character_from_gltf, open_gltf, scene_from_gltf
from optimo_rt.io.gltf_export import save_gltf
from optimo_rt.io.scenes import load_scene
from optimo_rt.model.curves import Channel
from optimo_rt.model.key_reduction import reduce_keys, reduce_keys_report
from optimo_rt.model.pose import pose_angles, world_matrices
from optimo_rt.model.rig import Joint, Rig
from tests.conftest import shared_file
from tests.gltf_validator import problems, validate

FOX = "gltf/Fox/glTF-Binary/Fox.glb"
SIMPLE = "gltf/SimpleSkin/glTF-Embedded/SimpleSkin.gltf"
CMU = "bvh/cmu_via_bvh11/131_01.bvh"


# -- glTF: the validator -------------------------------------------------------------------------------
def _export_cases() -> list[tuple[str, str | None, str]]:
    out: list[tuple[str, str | None, str]] = []
    for ext in ("glb", "gltf"):
        out += [(FOX, "Survey", ext), (FOX, "Run", ext), (SIMPLE, None, ext), ("builtin:skirt", None, ext)]
    out.append(("builtin:conductor", None, "gltf"))
    return out


@pytest.mark.parametrize(("source", "animation", "ext"), _export_cases())
def test_every_export_passes_the_khronos_validator(
    tmp_path: Path, source: str, animation: str | None, ext: str
) -> None:
    spec = source if source.startswith("builtin:") else str(shared_file(source))
    scene = load_scene(spec, animation)
    out = tmp_path / f"out.{ext}"
    save_gltf(scene, out)
    report = validate(out)
    issues = report["issues"]
    assert problems(report) == []
    assert (issues["numErrors"], issues["numWarnings"], issues["numInfos"]) == (0, 0, 0)


def test_the_fox_as_gltf_stores_its_texture_once_and_no_unused_accessor(tmp_path: Path) -> None:
    out = tmp_path / "fox.gltf"
    save_gltf(load_scene(shared_file(FOX)), out)
    doc = json.loads(out.read_text())
    assert all("bufferView" not in im and im["uri"].startswith("data:image/png") for im in doc["images"])
    used = {
        a
        for m in doc["meshes"]
        for p in m["primitives"]
        for a in [*p["attributes"].values(), p.get("indices")]
    } - {None}
    used |= {s["inverseBindMatrices"] for s in doc["skins"]}
    used |= {x for a in doc["animations"] for s in a["samplers"] for x in (s["input"], s["output"])}
    assert used == set(range(len(doc["accessors"])))


def test_a_skin_with_unnamed_joints_exports(tmp_path: Path) -> None:
    """Reproducer: `convert SimpleSkin.gltf x.glb` -> ValueError: 'joint_1' is not in list."""
    out = tmp_path / "x.glb"
    assert main(["convert", str(shared_file(SIMPLE)), str(out)]) == 0
    back, _ = scene_from_gltf(out)
    assert back.rig.names == load_scene(shared_file(SIMPLE)).rig.names


def test_generated_character_is_written_in_metres(tmp_path: Path) -> None:
    """A centimetre scene (meters_per_unit 0.01) was written 100 times too tall."""
    metres = load_scene("builtin:waving")
    cm_rig = Rig(
        tuple(replace(j, offset=tuple(100.0 * x for x in j.offset)) for j in metres.rig.joints),  # type: ignore[arg-type]
        metres.rig.ik_handles,
    )
    cm = replace(metres, rig=cm_rig, settings=replace(metres.settings, meters_per_unit=0.01))
    out = tmp_path / "cm.glb"
    save_gltf(cm, out)
    back, _ = scene_from_gltf(out)
    assert back.rig.size() == pytest.approx(metres.rig.size(), rel=1e-6)  # metres, as glTF says
    assert back.settings.meters_per_unit == 1.0


def test_time_origin_round_trips_a_scene_that_starts_at_frame_0(tmp_path: Path) -> None:
    waving = load_scene("builtin:waving")
    shifted = replace(waving, rig=_shift_keys(waving.rig, -waving.min_frame), min_frame=0.0,
                      max_frame=waving.max_frame - waving.min_frame)  # fmt: skip
    out = tmp_path / "zero.glb"
    save_gltf(shifted, out)
    back, _ = scene_from_gltf(out)
    assert back.min_frame == 0.0 and back.max_frame == pytest.approx(shifted.max_frame, abs=1e-5)  # float32 s
    frames = np.arange(0.0, shifted.max_frame + 1.0)
    idx = [back.rig.index(n) for n in shifted.rig.names]  # glTF import orders joints by depth
    np.testing.assert_allclose(
        world_matrices(back, pose_angles(back, frames))[:, idx],
        world_matrices(shifted, pose_angles(shifted, frames)),
        atol=1e-5,
    )


def _shift_keys(rig: Rig, by: float) -> Rig:
    def shift(c: Channel) -> Channel:
        if not c.animated:
            return c
        k = c.keys.copy()
        k[:, 0] += by
        return Channel(c.value, k)

    joints = tuple(replace(j, channels=tuple(shift(c) for c in j.channels)) for j in rig.joints)  # type: ignore[arg-type]
    return Rig(joints, rig.ik_handles)


# glTF LINEAR rotations against scipy's Slerp: tests/test_broken_tangents.py


def test_jpeg_textures_are_read(tmp_path: Path) -> None:
    from PIL import Image

    doc = json.loads(shared_file("gltf/Fox/glTF/Fox.gltf").read_text())
    img = Image.open(shared_file("gltf/Fox/glTF/Texture.png")).convert("RGB")
    img.save(tmp_path / "Texture.jpg", quality=95)
    doc["images"][0]["uri"] = "Texture.jpg"
    (tmp_path / "Fox.gltf").write_text(json.dumps(doc))
    (tmp_path / "Fox.bin").write_bytes(shared_file("gltf/Fox/glTF/Fox.bin").read_bytes())
    scene, _ = scene_from_gltf(tmp_path / "Fox.gltf")
    mesh, warnings = character_from_gltf(tmp_path / "Fox.gltf", scene.rig)
    assert warnings == [] and mesh.texture is not None
    expected = np.asarray(Image.open(tmp_path / "Texture.jpg").convert("RGB"))
    np.testing.assert_array_equal(mesh.texture[:, :, :3], expected)
    assert mesh.texture.shape[2] == 4 and np.all(mesh.texture[:, :, 3] == 255)


def test_png_textures_match_pillow() -> None:
    from PIL import Image

    from optimo_rt.io.png import decode_image

    raw = shared_file("gltf/Fox/glTF/Texture.png").read_bytes()
    np.testing.assert_array_equal(decode_image(raw), np.asarray(Image.open(io.BytesIO(raw)).convert("RGBA")))
    with pytest.raises(InputError) as e:
        decode_image(b"GIF89a" + bytes(40), "tex")
    assert e.value.source == "tex"


# -- sampling rate and the optimized motion ------------------------------------------------------------
def test_fps_option_and_the_warning_when_samples_cannot_show_the_change(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fox = load_scene(shared_file(FOX), "Walk")
    # an "optimized" motion that differs from the original only between the keys (one on every frame)
    tail = fox.rig.index("b_Tail02_013")
    c = fox.rig.joints[tail].channels[2]
    keys = c.keys.copy()
    keys[:, 2] = np.clip(keys[:, 2] + 0.6, -1.4, 1.4)
    rx, ry, _ = fox.rig.joints[tail].channels
    changed = replace(
        fox, rig=fox.rig.with_joint_channels(tail, (rx, ry, Channel(c.value, keys))), original=fox.rig
    )
    path = tmp_path / "opt.json"
    from optimo_rt.io.scenes import save_scene

    save_scene(changed, path)
    capsys.readouterr()
    assert main(["convert", str(path), str(tmp_path / "a.glb")]) == 0
    assert "--fps" in capsys.readouterr().err
    assert main(["convert", str(path), str(tmp_path / "b.glb"), "--fps", "96"]) == 0
    assert "differs from the original" not in capsys.readouterr().err
    g = open_gltf(tmp_path / "b.glb")
    times = g.accessor(g.doc.animations[0].samplers[0].input)[:, 0]
    np.testing.assert_allclose(np.diff(times), 1 / 96, rtol=1e-4)


def test_bvh_frame_time_is_exact_when_the_range_is_not_whole(tmp_path: Path) -> None:
    """Fox Run spans frames 1..28.8: samples were 0.99286 frames apart under a 1/24 s Frame Time."""
    bvhio = pytest.importorskip("bvhio", reason="the bvhio BVH parser (test extra) is the reference")

    run = load_scene(shared_file(FOX), "Run")
    out = tmp_path / "run.bvh"
    save_bvh(run, out)
    root = bvhio.readAsHierarchy(str(out))
    frames = 1.0 + np.arange(len(root.Keyframes))
    assert frames[-1] >= run.max_frame and frames[-2] < run.max_frame
    ours = world_matrices(run, pose_angles(run, frames), frames)  # the hip travels (its translation keys)
    worst = 0.0
    for f in range(0, len(frames), 4):
        root.loadPose(f)
        for joint, _, _ in root.layout():
            if joint.Name in run.rig.names:
                k = run.rig.index(joint.Name)
                worst = max(worst, float(np.abs(ours[f, k, :3, 3] - np.array(joint.PositionWorld)).max()))
    assert worst < 1e-3  # centimetres; bvhio works in float32
    assert "Frame Time: 0.041666666666666664" in out.read_text()


# -- BVH import: bvhio is the reference ------------------------------------------------------------------
def test_cmu_bvh_imports_as_the_reference_parser_reads_it() -> None:
    bvhio = pytest.importorskip("bvhio", reason="the bvhio BVH parser (test extra) is the reference")

    path = shared_file(CMU)
    scene, warnings = scene_from_bvh(path)
    assert scene.fps == 120.0 and scene.max_frame == 994.0 and any("CMU units" in w for w in warnings)
    root = bvhio.readAsHierarchy(str(path))
    layout = root.layout()
    assert len(layout) == 31 and {j.Name for j, _, _ in layout} <= set(scene.rig.names)
    worst = 0.0
    for f in (0, 137, 500, 993):
        root.loadPose(f)
        t = np.array([1.0 + f])
        ours = world_matrices(scene, pose_angles(scene, t), t)[0]
        for joint, _, _ in layout:
            worst = max(
                worst, float(np.abs(ours[scene.rig.index(joint.Name), :3, 3] - joint.PositionWorld).max())
            )
    assert worst < 1e-4  # every joint, ZYX and ZXY channel orders alike, root travelling


def test_bvh_round_trip_keeps_the_travelling_root(tmp_path: Path) -> None:
    scene, _ = scene_from_bvh(shared_file("bvh/cmu_via_bvh11/131_03.bvh"))
    out = tmp_path / "again.bvh"
    save_bvh(scene, out)
    back, _ = scene_from_bvh(out)
    frames = np.arange(1.0, scene.max_frame + 1.0, 7.0)
    assert back.rig.names == scene.rig.names  # End Sites go out as End Sites and come back as joints
    np.testing.assert_allclose(
        world_matrices(back, pose_angles(back, frames), frames),
        world_matrices(scene, pose_angles(scene, frames), frames),
        atol=1e-9,
    )
    assert out.read_text().count("End Site") == open(
        shared_file("bvh/cmu_via_bvh11/131_03.bvh")
    ).read().count("End Site")


@pytest.mark.parametrize(
    ("relative", "needle"),
    [
        ("mjcf/mujoco_humanoid/humanoid.xml", "MJCF model"),
        ("maya_anim/ssbh_editor_fork/example.anim", "curves"),
    ],
)
def test_unsupported_inputs_name_the_format_seen(relative: str, needle: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "optimo_rt", "info", str(shared_file(relative))],
        capture_output=True,
        text=True,
    )
    if relative.endswith(".anim"):
        assert proc.returncode == 0  # info reads a .anim on its own
        return
    assert proc.returncode == 2 and needle in proc.stderr and "JSON" not in proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


# -- crashes on valid input --------------------------------------------------------------------------------
def test_two_roots_give_one_line_errors(tmp_path: Path) -> None:
    z = (Channel(), Channel(), Channel())
    keys = Channel(0.0, np.array([[1.0, 0.0, 0.0, -1.0, 1.0], [5.0, 1.0, 0.0, -1.0, 1.0]]))
    joints = (Joint("a", -1, (0.0, 0.0, 0.0), (keys, z[1], z[2])), Joint("b", -1, (1.0, 0.0, 0.0), z))
    from optimo_rt.io.scenes import save_scene
    from optimo_rt.model.scene import Scene

    src = tmp_path / "two.json"
    save_scene(Scene(Rig(joints), 1.0, 5.0, 24.0), src)
    for out, extra in (("x.bvh", []), ("x.json", ["--format", "optimo"])):
        proc = subprocess.run([sys.executable, "-m", "optimo_rt", "convert", str(src), str(tmp_path / out), *extra],
                              capture_output=True, text=True)  # fmt: skip
        assert proc.returncode == 2 and "root" in proc.stderr and "Traceback" not in proc.stderr
        assert not (tmp_path / out).exists()


def test_info_into_a_closed_pipe_is_quiet() -> None:
    proc = subprocess.run(
        f"{sys.executable} -m optimo_rt info builtin:skirt | head -1",
        shell=True,
        capture_output=True,
        text=True,
    )
    assert proc.stdout.startswith("scene ") and proc.stderr == ""


# -- key reduction ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(("source", "animation"), [(CMU, None), (FOX, "Survey")])
def test_key_reduction_meets_the_targets(source: str, animation: str | None) -> None:
    """At most 10 % of the keys, every frame within 0.5 deg: measured by sampling the reduced curves at
    the original keys' frames and comparing with the keys' own values (not the fit's error)."""
    scene = load_scene(shared_file(source), animation)
    reduced, report = reduce_keys_report(scene, 0.5)
    keys_before = keys_after = 0
    worst = 0.0
    for a, b in zip(scene.rig.joints, reduced.rig.joints, strict=True):
        for ca, cb in zip(a.channels, b.channels, strict=True):
            keys_before += len(ca.keys)
            keys_after += len(cb.keys)
            if ca.animated:
                worst = max(worst, float(np.max(np.abs(cb.evaluate(ca.keys[:, 0])[0] - ca.keys[:, 1]))))
    assert keys_after <= 0.10 * keys_before
    assert np.degrees(worst) <= 0.5 + 1e-9
    assert report.keys_after >= keys_after and report.worst_rotation_deg <= 0.5 + 1e-9


def test_reduced_keys_are_valid_and_reduce_keys_is_the_scene_form() -> None:
    from optimo_rt.model.curves import validate_keys
    from optimo_rt.solver.problem import build_problem

    scene = load_scene(shared_file(FOX))
    reduced = reduce_keys(scene, 1.0)
    for r in reduced.channel_refs():
        c = reduced.channel(r)
        if c.animated:
            validate_keys(c.keys, "reduced", r.label(reduced.rig))
    # the file's linear keys are held (broken tangents): reduction gives the optimizer aligned keys
    assert build_problem(scene).n == 0 and build_problem(reduced).n > 0
    assert reduced.key_count() < scene.key_count() / 10
    with pytest.raises(ValueError):
        reduce_keys(scene, 0.0)


def test_convert_reduce_keys(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "fox.json"
    assert main(["convert", str(shared_file(FOX)), str(out), "--reduce-keys", "0.5"]) == 0
    assert "reduced" in capsys.readouterr().out
    assert load_scene(out).key_count() < load_scene(shared_file(FOX)).key_count() / 10


# -- time origins and silent loss --------------------------------------------------------------------------
def test_anim_keys_onto_a_scene_of_another_rate_are_reported(tmp_path: Path) -> None:
    """A 24 fps .anim onto a 120 fps scene lands its frame 48 on frame 236: outside a 1..100 scene."""
    from optimo_rt.io.maya_anim import dumps_anim, import_anim, read_anim

    waving = load_scene("builtin:waving")  # 24 fps, frames 1..48
    p = tmp_path / "w.anim"
    p.write_text(dumps_anim(waving))
    fast = replace(waving, fps=120.0, max_frame=100.0)
    notes: list[str] = []
    out = import_anim(read_anim(p), fast, notes)
    keys = out.rig.joints[out.rig.index("left_elbow")].channels[2].keys
    src = waving.rig.joints[waving.rig.index("left_elbow")].channels[2].keys
    np.testing.assert_allclose(keys[:, 0], 1.0 + (src[:, 0] - 1.0) * 5.0)  # frame 1 is 0 s on both sides
    assert any("outside the scene's frames 1..100" in n and "24 fps" in n for n in notes)


def test_exports_say_what_they_cannot_hold(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    fox = load_scene(shared_file(FOX))
    weights = replace(
        fox.settings.weights, regularization=2.0, kernels=(), joint_regularization={"b_Hip_01": 3.0}
    )
    from optimo_rt.model.terms import parse_term

    settings = replace(fox.settings, weights=weights, terms=(parse_term("jerk:0.5"),))
    scene = replace(fox, settings=settings)
    src = tmp_path / "fox.json"
    from optimo_rt.io.scenes import save_scene

    save_scene(scene, src)
    capsys.readouterr()
    assert main(["convert", str(src), str(tmp_path / "o.json"), "--format", "optimo"]) == 0
    err = capsys.readouterr().err
    for needle in (
        "length unit (0.01 m",
        "regularization 2",
        "1 per-joint weight",
        "cost terms (jerk",
        "character",
    ):
        assert needle in err, needle
    assert main(["convert", str(src), str(tmp_path / "o.json")]) == 0  # optimo-rt's own format holds all
    assert "cannot hold" not in capsys.readouterr().err
