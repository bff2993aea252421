"""Broken tangents (separate in and out angles): the curve, edits, the optimizer, the formats, against
expectations computed here by hand or by tools optimo-rt did not write (scipy's Slerp, the glTF spec's
Hermite written out again, the devkit's .anim reading in tests/test_anim_convention.py)."""

from __future__ import annotations

import base64
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from optimo_rt.io.gltf import scene_from_gltf
from optimo_rt.io.maya_anim import dumps_anim, import_anim, read_anim
from optimo_rt.io.native import dumps_native
from optimo_rt.io.scenes import load_scene
from optimo_rt.model.builtin import waving
from optimo_rt.model.curves import BROKEN, THETA, THETA_IN, Channel, full_keys, linear_keys
from optimo_rt.model.edits import drag_handle, handle_points, tangent_preset
from optimo_rt.model.key_reduction import reduce_channel
from optimo_rt.model.pose import pose_angles
from optimo_rt.model.rig import euler_xyz
from optimo_rt.model.sampling import CurveBatch
from optimo_rt.model.scene import ChannelRef, Scene, Weights
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.session import SolverOptions, ThreadSession
from tests.conftest import shared_file
from tests.test_anim_convention import parse, reference_evaluate

FOX = "gltf/Fox/glTF-Binary/Fox.glb"
SIMPLE = "gltf/SimpleSkin/glTF-Embedded/SimpleSkin.gltf"


def _hand_keys() -> np.ndarray:
    """Keys (0, 0), (3, 3), (6, 0), handles a third of each gap; key 1 broken: slope 2 in, -1 out;
    key 0 slope 0, key 2 slope 0."""
    return full_keys(
        [
            [0.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0],
            [3.0, 3.0, math.atan(-1.0), -1.0, 1.0, math.atan(2.0), 1.0],
            [6.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0],
        ]
    )


def test_a_broken_key_evaluates_as_computed_by_hand() -> None:
    # segment 0..3: control points (0,0) (1,0) (2, 3 - 2) (3,3); x = 3s, so at t = 1.5, s = 1/2 and
    # v = (0 + 3*0 + 3*1 + 3) / 8 = 0.75. Segment 3..6: (3,3) (4, 3 - 1) (5,0) (6,0): v(4.5) = (3 + 6) / 8
    c = Channel(0.0, _hand_keys())
    v, d1, _ = c.evaluate(np.array([1.5, 4.5, 3.0 - 1e-7, 3.0 + 1e-7]))
    np.testing.assert_allclose(v[:2], [0.75, 1.125], atol=1e-12)
    np.testing.assert_allclose(d1[2:], [2.0, -1.0], atol=1e-5)  # the slope jumps at the broken key
    t_in, v_in, t_out, v_out = handle_points(c.keys, np.array([1]))
    np.testing.assert_allclose([t_in[0], v_in[0], t_out[0], v_out[0]], [2.0, 1.0, 4.0, 2.0], atol=1e-12)
    # the cost's batched evaluation reads the broken key alike
    batch = CurveBatch(c.keys, np.array([0, 3]), np.array([1.5, 4.5]))
    np.testing.assert_allclose(batch.evaluate(c.keys)[0][0], [0.75, 1.125], atol=1e-12)


def _one_curve_scene(keys: np.ndarray) -> tuple[Scene, ChannelRef]:
    scene = waving()
    ref = next(r for r in scene.channel_refs() if scene.channel(r).animated)
    return scene.with_channel(ref, Channel(0.0, keys)), ref


def test_dragging_one_handle_of_a_broken_key_moves_that_side_only() -> None:
    scene, ref = _one_curve_scene(_hand_keys())
    out = drag_handle(scene, ref, 1, "in", 2.0, 2.0).channel(ref).keys
    assert out[1, THETA_IN] == pytest.approx(math.atan(1.0)) and out[1, THETA] == math.atan(-1.0)
    out = drag_handle(scene, ref, 1, "out", 4.0, 3.5).channel(ref).keys
    assert out[1, THETA] == pytest.approx(math.atan(0.5)) and out[1, THETA_IN] == math.atan(2.0)
    # an aligned key turns both sides
    out = drag_handle(scene, ref, 0, "out", 1.0, 0.5).channel(ref).keys
    assert out[0, THETA] == out[0, THETA_IN] == pytest.approx(math.atan(0.5))


def test_break_unify_and_the_other_presets() -> None:
    scene, ref = _one_curve_scene(_hand_keys())
    times = np.linspace(0.0, 6.0, 61)
    broken = tangent_preset(scene, {ref: [0, 2]}, "break")
    keys = broken.channel(ref).keys
    assert keys[:, BROKEN].tolist() == [1.0, 1.0, 1.0]
    np.testing.assert_array_equal(
        broken.channel(ref).evaluate(times)[0], scene.channel(ref).evaluate(times)[0]
    )
    unified = tangent_preset(scene, {ref: [1]}, "unify").channel(ref).keys
    assert unified[1, BROKEN] == 0.0 and unified[1, THETA] == unified[1, THETA_IN]
    assert math.tan(unified[1, THETA]) == pytest.approx(0.5)  # the mean of the slopes 2 and -1
    flat = tangent_preset(scene, {ref: [1]}, "flat").channel(ref).keys
    assert flat[1, BROKEN] == 0.0 and flat[1, THETA] == 0.0 and flat[1, THETA_IN] == 0.0


def test_native_files_keep_broken_tangents_exactly(tmp_path: Path) -> None:
    scene, ref = _one_curve_scene(_hand_keys())
    text = dumps_native(scene)
    row = json.loads(text)  # the broken key is stored with 6 numbers, the aligned ones with 5
    rows = [r for j in row["joints"] for c in j["channels"].values() for r in c.get("keys", [])]
    assert sorted({len(r) for r in rows}) == [5, 6]
    p = tmp_path / "broken.json"
    p.write_text(text)
    back = load_scene(p)
    assert back.channel(ref).keys.tobytes() == scene.channel(ref).keys.tobytes()


def test_the_optimizer_holds_broken_keys_bit_for_bit() -> None:
    scene = waving()
    refs = [r for r in scene.channel_refs() if scene.channel(r).animated]
    held = refs[0]
    keys = scene.channel(held).keys.copy()
    keys[1:3, BROKEN] = 1.0  # two broken keys: held whole
    keys[2, THETA_IN] = keys[2, THETA] + 0.1
    scene = scene.with_channel(held, Channel(0.0, keys))
    problem = build_problem(scene)
    c = problem.refs.index(held)
    lo = int(problem.key_offset[c])
    rows = problem.rows - lo
    mine = (problem.rows >= lo) & (problem.rows < problem.key_offset[c + 1])
    assert not np.any(mine & np.isin(rows, [1, 2])) and np.any(mine)
    session = ThreadSession(problem, Weights(), SolverOptions(max_evaluations=150))
    session.start()
    result = session.wait()
    out = problem.apply(result.x).channel(held).keys
    assert out[1:3].tobytes() == keys[1:3].tobytes()
    assert not np.array_equal(result.x, problem.x0)  # the optimizer did move the rest


def test_anim_export_of_broken_keys_reads_in_the_devkit_reference_and_back(tmp_path: Path) -> None:
    scene, ref = _one_curve_scene(_hand_keys())
    text = dumps_anim(scene)
    header, curves = parse(text)
    label = scene.rig.joints[ref.owner].name, ("rotateX", "rotateY", "rotateZ")[ref.axis]
    curve = next(c for c in curves if (c.node, c.attr) == label)
    assert [k[4] for k in curve.keys] == ["1", "0", "1"]  # tanLock: unlocked on the broken key
    frames = np.linspace(0.0, 6.0, 121)
    ref_values = reference_evaluate(header, curve, frames / scene.fps)
    np.testing.assert_allclose(scene.channel(ref).evaluate(frames)[0], ref_values, atol=1e-9)
    p = tmp_path / "broken.anim"
    p.write_text(text)
    back = import_anim(read_anim(p), scene).channel(ref).keys
    assert back[:, BROKEN].tolist() == [0.0, 1.0, 0.0]
    np.testing.assert_allclose(back[:, :BROKEN], scene.channel(ref).keys[:, :BROKEN], atol=1e-12)


def test_maya_linear_tangents_import_exactly_linear(tmp_path: Path) -> None:
    p = tmp_path / "lin.anim"
    p.write_text(
        "animVersion 1.1;\ntimeUnit film;\nangularUnit deg;\nlinearUnit cm;\n"
        "anim rotate.rotateZ rotateZ arm 0 0 0;\nanimData {\n  output angular;\n  weighted 0;\n  keys {\n"
        "    1 0 linear linear 1 0 0;\n    11 90 linear linear 1 0 0;\n    21 30 linear linear 1 0 0;\n  }\n}\n"
    )
    scene, ref = _one_curve_scene(_hand_keys())
    name = scene.rig.joints[ref.owner].name
    p.write_text(
        p.read_text()
        .replace(" arm ", f" {name} ")
        .replace("rotateZ", ("rotateX", "rotateY", "rotateZ")[ref.axis])
    )
    c = import_anim(read_anim(p), scene).channel(ref)
    t = np.linspace(1.0, 21.0, 81)
    np.testing.assert_allclose(
        c.evaluate(t)[0], np.radians(np.interp(t, [1, 11, 21], [0, 90, 30])), atol=1e-12
    )
    assert c.keys[1, BROKEN] == 1.0


# -- glTF ---------------------------------------------------------------------------------------------
def _quaternions(path: Path, animation: str | None) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """(node, times, quaternions) of every LINEAR rotation channel, read straight from the file's
    bytes here (not through optimo-rt's accessor reader)."""
    import pygltflib

    doc = pygltflib.GLTF2().load(str(path))
    blob = doc.binary_blob()

    def data(buffer: int) -> bytes:
        uri = doc.buffers[buffer].uri
        return bytes(blob) if uri is None else base64.b64decode(uri.split(",", 1)[1])

    def floats(index: int, width: int) -> np.ndarray:
        a = doc.accessors[index]
        view = doc.bufferViews[a.bufferView]
        start = (view.byteOffset or 0) + (a.byteOffset or 0)
        stride = view.byteStride or 4 * width
        raw = data(view.buffer)
        rows = [np.frombuffer(raw, "<f4", width, start + i * stride) for i in range(a.count)]
        return np.array(rows, dtype=np.float64)

    anim = doc.animations[0] if animation is None else next(a for a in doc.animations if a.name == animation)
    out = []
    for ch in anim.channels:
        s = anim.samplers[ch.sampler]
        if ch.target.path == "rotation" and (s.interpolation or "LINEAR") == "LINEAR":
            out.append((ch.target.node, floats(s.input, 1)[:, 0], floats(s.output, 4)))
    return out


@pytest.mark.parametrize(
    ("source", "animation", "limit_deg"),
    [(SIMPLE, None, 1e-6), (FOX, "Run", 2.1), (FOX, "Walk", 0.16), (FOX, "Survey", 0.014)],
)
def test_gltf_linear_round_trip_against_scipy_slerp(
    source: str, animation: str | None, limit_deg: float
) -> None:
    """Between keys the curves are exactly linear in Euler angles; against the file's slerp they are
    off only by Euler-linear not being slerp (0 on SimpleSkin's one-axis turns; the Fox's Run turns a
    joint 82 deg in one key, 2.09 deg off)."""
    transform = pytest.importorskip(
        "scipy.spatial.transform", reason="scipy (test extra) is the slerp reference"
    )
    path = shared_file(source)
    scene, _ = scene_from_gltf(path, animation)
    import pygltflib

    nodes = pygltflib.GLTF2().load(str(path))
    skin_nodes = nodes.skins[0].joints
    parents = {c: i for i, n in enumerate(nodes.nodes) for c in (n.children or [])}
    worst = 0.0
    for node, t, q in _quaternions(path, animation):
        name = nodes.nodes[node].name or f"joint_{node}"
        if node not in skin_nodes or parents.get(node) not in skin_nodes:
            continue  # a root's rotation carries its folded ancestors
        k = scene.rig.index(name)
        fine = np.linspace(t[0], t[-1], 20 * len(t))
        ref = transform.Slerp(t, transform.Rotation.from_quat(q))(fine)
        angles = pose_angles(scene, 1.0 + fine * scene.fps)[:, k]
        ours = transform.Rotation.from_matrix(euler_xyz(angles))
        worst = max(worst, float(np.degrees((ref.inv() * ours).magnitude()).max()))
        at_keys = pose_angles(scene, 1.0 + t * scene.fps)[:, k]
        for a in range(3):  # exactly linear between the keys, in the channel's values
            np.testing.assert_allclose(angles[:, a], np.interp(fine, t, at_keys[:, a]), atol=1e-9)
    assert worst < limit_deg
    keys = next(c.keys for j in scene.rig.joints for c in j.channels if c.animated)
    assert np.all(keys[:, BROKEN] == 1.0)  # held by the optimizer
    reduced, _ = reduce_channel(Channel(0.0, keys), 1e-3)
    assert np.all(reduced.keys[:, BROKEN] == 0.0)  # key reduction gives the optimizer aligned keys


def _spec_hermite(
    t: np.ndarray, times: np.ndarray, a: np.ndarray, v: np.ndarray, b: np.ndarray
) -> np.ndarray:
    """glTF 2.0 Appendix C, cubic spline: written out again here."""
    out = []
    for x in t:
        k = min(int(np.searchsorted(times, x, side="right")) - 1, len(times) - 2)
        d = times[k + 1] - times[k]
        u = (x - times[k]) / d
        out.append(
            (2 * u**3 - 3 * u**2 + 1) * v[k] + d * (u**3 - 2 * u**2 + u) * b[k]
            + (-2 * u**3 + 3 * u**2) * v[k + 1] + d * (u**3 - u**2) * a[k + 1]
        )  # fmt: skip
    return np.array(out)


def test_gltf_cubicspline_follows_the_spec_hermite(tmp_path: Path) -> None:
    transform = pytest.importorskip(
        "scipy.spatial.transform", reason="scipy (test extra) is the rotation reference"
    )
    doc = json.loads(shared_file(SIMPLE).read_text())
    times = np.array([0.0, 0.5, 1.25, 2.0], dtype=np.float32)
    angle = np.array([0.0, 0.6, 0.2, 0.9])
    axis = np.array([0.3, 0.2, 0.93]) / np.linalg.norm([0.3, 0.2, 0.93])
    q = np.concatenate([np.sin(angle / 2)[:, None] * axis, np.cos(angle / 2)[:, None]], axis=1)
    rng = np.random.default_rng(7)
    q_in, q_out = rng.normal(0.0, 0.3, (4, 4)), rng.normal(0.0, 0.3, (4, 4))
    q_out[1] = q_in[1]  # one smooth key, the others with differing sides
    pos = np.array([[0.0, 0.0, 0.0], [0.1, 0.3, 0.0], [0.2, 0.1, -0.1], [0.0, 0.2, 0.1]])
    p_in, p_out = rng.normal(0.0, 0.5, (4, 3)), rng.normal(0.0, 0.5, (4, 3))
    rot_out = np.stack([q_in, q, q_out], axis=1).reshape(-1, 4).astype(np.float32)
    pos_out = np.stack([p_in, pos, p_out], axis=1).reshape(-1, 3).astype(np.float32)
    blob = times.tobytes() + rot_out.tobytes() + pos_out.tobytes()
    doc["buffers"].append(
        {
            "byteLength": len(blob),
            "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode(),
        }
    )
    b = len(doc["buffers"]) - 1
    views, acc = doc["bufferViews"], doc["accessors"]
    for offset, size, count, kind in (
        (0, 16, 4, "SCALAR"),
        (16, rot_out.nbytes, 12, "VEC4"),
        (16 + rot_out.nbytes, pos_out.nbytes, 12, "VEC3"),
    ):
        views.append({"buffer": b, "byteOffset": offset, "byteLength": size})
        acc.append({"bufferView": len(views) - 1, "componentType": 5126, "count": count, "type": kind})
    acc[-3].update({"min": [0.0], "max": [2.0]})
    root, child = doc["skins"][0]["joints"]
    doc["animations"] = [{
        "samplers": [{"input": len(acc) - 3, "output": len(acc) - 2, "interpolation": "CUBICSPLINE"},
                     {"input": len(acc) - 3, "output": len(acc) - 1, "interpolation": "CUBICSPLINE"}],
        "channels": [{"sampler": 0, "target": {"node": child, "path": "rotation"}},
                     {"sampler": 1, "target": {"node": root, "path": "translation"}}],
    }]  # fmt: skip
    p = tmp_path / "cubic.gltf"
    p.write_text(json.dumps(doc))
    scene, warnings = scene_from_gltf(p)
    t32 = times.astype(np.float64)
    fine = np.linspace(0.0, 2.0, 161)
    frames = 1.0 + fine * scene.fps
    # translation: the spec's Hermite exactly (the root has no ancestors to fold in)
    root_joint = scene.rig.joints[scene.rig.index(doc["nodes"][root].get("name") or f"joint_{root}")]
    assert root_joint.translation is not None
    f32 = pos_out.reshape(4, 3, 3).astype(np.float64)
    expect = _spec_hermite(fine, t32, f32[:, 0], f32[:, 1], f32[:, 2])
    ours = np.stack([c.evaluate(frames)[0] for c in root_joint.translation], axis=1)
    np.testing.assert_allclose(ours, expect, atol=1e-9)
    # rotation: the spec's Hermite on quaternion components, normalized, within a small fit error
    k = scene.rig.index(doc["nodes"][child].get("name") or f"joint_{child}")
    r32 = rot_out.reshape(4, 3, 4).astype(np.float64)
    spline = _spec_hermite(fine, t32, r32[:, 0], r32[:, 1], r32[:, 2])
    ref = transform.Rotation.from_quat(spline / np.linalg.norm(spline, axis=1, keepdims=True))
    got = transform.Rotation.from_matrix(euler_xyz(pose_angles(scene, frames)[:, k]))
    worst = float(np.degrees((ref.inv() * got).magnitude()).max())
    assert worst < 0.06  # FIT_DEG (0.05), measured inside the segments, here on another grid
    at_keys = transform.Rotation.from_matrix(euler_xyz(pose_angles(scene, 1.0 + t32 * scene.fps)[:, k]))
    key_q = r32[:, 1] / np.linalg.norm(r32[:, 1], axis=1, keepdims=True)
    assert np.degrees((transform.Rotation.from_quat(key_q).inv() * at_keys).magnitude()).max() < 1e-6
    keys = next(c.keys for c in scene.rig.joints[k].channels if c.animated)
    at = np.searchsorted(keys[:, 0], 1.0 + t32 * scene.fps - 1e-9)  # the file's keys among those added
    assert keys[at[1], BROKEN] == 0.0 and keys[at[2], BROKEN] == 1.0  # smooth where the file's sides agree
    assert any("CUBICSPLINE" in w and "deg of the file's" in w for w in warnings)
    assert not any("smooth tangents" in w for w in warnings)


def test_key_rows_in_optimo_files_are_aligned() -> None:
    from optimo_rt.io.export_notes import export_losses

    scene, _ = _one_curve_scene(linear_keys([1.0, 5.0, 9.0], [0.0, 1.0, 0.0]))
    assert any("broken tangents (3 keys)" in line for line in export_losses(scene, "optimo"))
    assert not any("broken" in line for line in export_losses(replace(scene), "native"))


def test_gltf_round_trip_keeps_a_travelling_root(tmp_path: Path) -> None:
    """A root's translation goes out as glTF translation and comes back as translation channels (it
    was held at rest before): every joint's world path within a millimetre (export samples each frame,
    import is linear between the samples)."""
    from optimo_rt.io.bvh import scene_from_bvh
    from optimo_rt.io.gltf_export import save_gltf
    from optimo_rt.model.pose import world_matrices

    scene, _ = scene_from_bvh(shared_file("bvh/cmu_via_bvh11/131_03.bvh"))
    scene = replace(scene, max_frame=min(scene.max_frame, 60.0))
    save_gltf(scene, tmp_path / "walk.glb")
    back, _ = scene_from_gltf(tmp_path / "walk.glb", fps=scene.fps)
    t = np.linspace(scene.min_frame, scene.max_frame, 177)
    before = world_matrices(scene, pose_angles(scene, t), t)[:, :, :3, 3] * scene.settings.meters_per_unit
    after = world_matrices(back, pose_angles(back, t), t)[:, :, :3, 3] * back.settings.meters_per_unit
    order = [back.rig.index(j.name) for j in scene.rig.joints]
    assert np.ptp(before[:, 0], axis=0).max() > 0.01  # the root does travel
    assert np.abs(before - after[:, order]).max() < 1e-3


def test_optimizing_a_scene_whose_keys_are_all_held_says_why(capsys: pytest.CaptureFixture[str]) -> None:
    from optimo_rt.cli import main

    path = shared_file(SIMPLE)
    assert main(["optimize", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and "broken tangents" in err[0] and "unify" in err[0]
    assert main(["info", str(path)]) == 0
    # the file: 12 keyframes turning one joint about one axis (the other two channels stand still)
    assert "12 keys, 0 parameters (12 keys held: broken tangents)" in capsys.readouterr().out


def test_break_tangents_from_the_menu_then_drag_one_side_in_the_curve_editor() -> None:
    """As the animator does it: select a key, right-click, Break tangents, drag its out handle: the
    curve's slope changes after the key only (finite differences of the curve on both sides)."""
    from tests.ui.headless import HeadlessImGui
    from tests.ui.test_curve_editor import ELBOW, Editor, _slope

    gui = HeadlessImGui()
    try:
        ed = Editor(gui, waving(), {"left_elbow"}, heat=False)
        gui.click(ed.draw, ed.px(ELBOW, 1))
        gui.click(ed.draw, ed.px(ELBOW, 1), button=1)
        assert "Break tangents" in ed.view.menu_items and "Unify tangents" in ed.view.menu_items
        gui.click(ed.draw, ed.view.menu_items["Break tangents"])
        assert ed.st.document.undo_label() == "tangents: break"
        scene = ed.st.document.scene
        t = float(ed.keys(ELBOW)[1, 0])
        before = _slope(scene, ed.ref(ELBOW), t)
        ed.frames(2)
        hx, hy = ed.px(ELBOW, 1, "out")
        ed.drag((hx, hy), (hx, hy - 40))  # up: a steeper out tangent
        after = _slope(ed.st.document.scene, ed.ref(ELBOW), t)
        assert after[0] == pytest.approx(before[0], abs=1e-6)  # the in side stayed
        assert after[1] > before[1] + 1e-3  # the out side turned up
        gui.click(ed.draw, ed.px(ELBOW, 1), button=1)
        gui.click(ed.draw, ed.view.menu_items["Unify tangents"])
        left, right = _slope(ed.st.document.scene, ed.ref(ELBOW), t)
        assert left == pytest.approx(right, abs=1e-3)  # one tangent again
    finally:
        gui.close()
