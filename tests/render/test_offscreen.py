from __future__ import annotations

import subprocess
import sys
import zipfile
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from optimo_rt.io.gltf import character_from_gltf, scene_from_gltf
from optimo_rt.io.png import read_png, write_png
from optimo_rt.model.builtin import waving
from optimo_rt.model.character import generated_character
from optimo_rt.model.pose import pose_angles, world_matrices
from optimo_rt.model.scene import ChannelRef, Scene
from optimo_rt.render.camera import OrbitCamera
from optimo_rt.render.offscreen import framing_camera
from optimo_rt.render.viewport import BACKGROUND, Frame, Viewport
from tests.conftest import ROOT, shared_file

GOLDEN = ROOT / "tests" / "golden" / "waving_frame12.png"


def _render(ctx: Any, scene: Scene, frame: float, camera: OrbitCamera, size=(192, 144), character=None):  # type: ignore[no-untyped-def]
    ch = character or generated_character(scene.rig)
    vp = Viewport(ctx, scene, ch, size)
    try:
        vp.draw(Frame(pose_angles(scene, np.array([frame]))[0], camera, show_skeleton=False, show_grid=False))
        return vp.read()
    finally:
        vp.release()


def _mask(img: np.ndarray) -> np.ndarray:
    bg = (np.array(BACKGROUND) * 255).round()
    return np.abs(img.astype(float) - bg).sum(axis=2) > 12


def _with_channel(scene: Scene, joint: str, axis: int, edit) -> Scene:  # type: ignore[no-untyped-def]
    ref = ChannelRef("joint", scene.rig.index(joint), axis)
    keys = scene.channel(ref).keys.copy()
    edit(keys)
    return scene.with_channel(ref, scene.channel(ref).with_keys(keys))


def test_silhouette_moves_when_a_tangent_changes(gl: Any) -> None:
    scene = waving()
    cam = OrbitCamera(yaw=0.0, pitch=0.1).framed(
        world_matrices(scene, pose_angles(scene, np.linspace(1, 48, 12)))[:, :, :3, 3].reshape(-1, 3)
    )

    def steeper(keys: np.ndarray) -> None:
        keys[0, 2] = 1.2  # the first key of the raise gets a steep tangent: mid-segment poses change
        keys[0, 4] = 0.85 * (keys[1, 0] - keys[0, 0])

    edited = _with_channel(scene, "left_shoulder", 2, steeper)
    a = _mask(_render(gl, scene, 5.0, cam))
    b = _mask(_render(gl, edited, 5.0, cam))
    c = _mask(_render(gl, edited, 1.0, cam))  # at the key itself nothing moves
    assert a.sum() > 500
    iou = (a & b).sum() / (a | b).sum()
    assert iou < 0.9
    np.testing.assert_array_equal(_mask(_render(gl, scene, 1.0, cam)), c)
    # only the left arm moved: the changed pixels lie on the character's left, the image's right
    # (the camera looks down -Z from the front)
    centre = np.median(np.nonzero(a)[1])
    changed_cols = np.nonzero(a ^ b)[1]
    assert np.mean(changed_cols > centre) > 0.9


def test_gpu_skinning_matches_cpu_reference(gl: Any) -> None:
    scene = waving()
    ch = generated_character(scene.rig)
    vp = Viewport(gl, scene, ch, (32, 32))
    try:
        for frame in (1.0, 13.5, 30.0):
            ang = pose_angles(scene, np.array([frame]))[0]
            gpu = vp.skin_gpu(ang)
            cpu = ch.skin_cpu(ch.skin_matrices(world_matrices(scene, ang[None])[0]))
            assert np.abs(gpu - cpu).max() < 1e-5 * scene.rig.size()
    finally:
        vp.release()


def test_golden_image_of_a_fixed_pose(gl: Any) -> None:
    scene = waving()
    cam = OrbitCamera(target=(0.0, 1.2, 0.0), distance=4.2, yaw=0.5, pitch=0.2)
    vp = Viewport(gl, scene, generated_character(scene.rig), (192, 144))
    try:
        vp.draw(Frame(pose_angles(scene, np.array([12.0]))[0], cam))
        img = vp.read()
    finally:
        vp.release()
    if not GOLDEN.exists():  # pragma: no cover - written once, then committed
        write_png(GOLDEN, img)
        pytest.fail(f"golden image written to {GOLDEN}; check it and commit it")
    golden = read_png(GOLDEN)[:, :, :3]
    diff = np.abs(img.astype(int) - golden.astype(int))
    assert diff.mean() < 2.0
    assert np.percentile(diff.max(axis=2), 99) < 60


def test_fox_renders_textured_and_its_tail_moves(gl: Any) -> None:
    path = shared_file("gltf/Fox/glTF-Binary/Fox.glb")
    scene, _ = scene_from_gltf(path)
    assert len(scene.rig.joints) == 24
    character, warnings = character_from_gltf(path, scene.rig)
    assert character.texture is not None and character.texture.shape == (1024, 1024, 4)
    assert not warnings
    cam = OrbitCamera(yaw=np.pi / 2, pitch=0.3)  # from the side, tail visible
    cam = framing_camera(scene, character, np.array([1.0]))
    cam = replace(cam, yaw=np.pi / 2, pitch=0.6)
    img = _render(gl, scene, 1.0, cam, (240, 160), character)
    fox = _mask(img)
    assert fox.sum() > 1500
    rgb = img[fox].astype(float).mean(axis=0)
    assert rgb[0] > rgb[1] > rgb[2]  # the texture's orange fur, not a flat grey
    assert img[fox].std(axis=0).mean() > 8  # and it varies over the body
    plain = _render(gl, scene, 1.0, cam, (240, 160), replace(character, texture=None))
    assert np.abs(plain[fox].astype(float).mean(axis=0) - rgb).max() > 20

    def swing(keys: np.ndarray) -> None:
        keys[:, 1] += 0.8

    tail = scene.rig.index("b_Tail01_012")
    axis = next(a for a in range(3) if scene.rig.joints[tail].channels[a].animated)
    moved = _with_channel(scene, "b_Tail01_012", axis, swing)
    img2 = _render(gl, moved, 1.0, cam, (240, 160), character)
    changed = np.abs(img2.astype(int) - img.astype(int)).sum(axis=2) > 30
    assert changed.sum() > 150
    # only the tail moves: nothing changes in the front half of the fox (the head side)
    _, xs = np.nonzero(changed)
    head_x = np.nonzero(fox)[1]
    assert xs.size and (np.ptp(xs) < 0.8 * np.ptp(head_x))


def test_render_command_writes_a_contact_sheet_and_a_sequence(tmp_path: Path) -> None:
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path), "PYTHONPATH": str(ROOT)}
    sheet = tmp_path / "sheet.png"
    cmd = [
        sys.executable,
        "-m",
        "optimo_rt",
        "render",
        "builtin:fox-tail",
        "--frames",
        "1:36:7",
        "--size",
        "96x64",
    ]
    proc = subprocess.run([*cmd, "-o", str(sheet), "--columns", "3"], capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr
    img = read_png(sheet)
    assert img.shape[:2] == (2 * 64 + 3 * 4, 3 * 96 + 4 * 4)
    seq = tmp_path / "seq"
    proc = subprocess.run(
        [*cmd, "-o", f"{seq}/", "--compare", "--max-evals", "60"], capture_output=True, text=True, env=env
    )
    assert proc.returncode == 0, proc.stderr
    frames = sorted(seq.glob("*.png"))
    assert len(frames) == 6
    assert read_png(frames[0]).shape[:2] == (64, 2 * 96 + 2)


def test_wheel_carries_shaders_and_assets(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "hatchling", "build", "-t", "wheel", "-d", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    names = zipfile.ZipFile(next(tmp_path.glob("*.whl"))).namelist()
    for shader in ("skinned.vert", "skinned.frag", "lines.vert", "lines.frag"):
        assert f"optimo_rt/_data/shaders/{shader}" in names
    assert "optimo_rt/_data/assets/README.md" in names
