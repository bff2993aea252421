"""Files that travel (issue 23's interchange items), each checked against a reader optimo-rt did not
write: the ``bvhio`` BVH parser, a glTF forward kinematics of the file's own nodes (pygltflib + scipy),
the Maya devkit's tangent rules written out here, and Blender (``bpy``, in :mod:`tests.blender`) where
the machine has it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from optimo_rt.cli import main
from optimo_rt.io.bvh import scene_from_bvh
from optimo_rt.io.gltf import scene_from_gltf
from optimo_rt.model.curves import Channel, auto_tangents
from optimo_rt.model.pose import pose_angles, world_matrices
from optimo_rt.model.rig import Joint, Rig
from optimo_rt.model.scene import Scene
from tests.conftest import shared_file

FOX = "gltf/Fox/glTF-Binary/Fox.glb"

# a hip below the root that travels (as Blender's BVH exporter writes every unconnected bone), under
# a root turned 90 deg about y: its position channels are in the root's frame, not the world's
MOVING_HIP = """HIERARCHY
ROOT root
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT hip
  {
    OFFSET 0 10 0
    CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
    JOINT knee
    {
      OFFSET 0 -5 0
      CHANNELS 3 Zrotation Yrotation Xrotation
      End Site
      {
        OFFSET 0 -5 0
      }
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.04
0 0 0 0 90 0 0 10 0 0 0 0 0 0 0
1 0 0 0 90 0 3 10 1 0 0 30 0 0 45
2 0 0 10 90 0 -2 11 4 0 20 0 30 0 0
"""



def _blender_and_ours(scene: Scene, out: Path, fmt: str) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Blender's bone heads of the export ``out`` at its samples (a BVH's first frame is Blender's frame
    1, a glTF's time 0 its frame 0) and ours at the same frames (F, J, 3)."""
    from optimo_rt.io.bvh import sample_frames
    from optimo_rt.io.timing import exact_frames
    from tests.blender import bone_heads

    if fmt == "bvh":
        frames = sample_frames(scene)
        heads = bone_heads(out, frames=[float(f) for f in 1.0 + np.arange(len(frames))])
    else:
        frames = exact_frames(scene)
        heads = bone_heads(out, seconds=[float(s) for s in (frames - 1.0) / scene.fps])
    return heads, world_matrices(scene, pose_angles(scene, frames), frames)[:, :, :3, 3]

def _world_by_bvhio(path: Path, frame: int) -> dict[str, np.ndarray]:
    bvhio = pytest.importorskip("bvhio", reason="the bvhio BVH parser (test extra) is the reference")
    root = bvhio.readAsHierarchy(str(path))
    root.loadPose(frame)
    return {joint.Name: np.array(joint.PositionWorld, dtype=np.float64) for joint, _, _ in root.layout()}


def test_translation_below_the_root_moves_in_its_parents_frame(tmp_path: Path) -> None:
    """A joint's position channels replace its offset in its parent's frame (they were added in world
    axes: 5 % of the character's size off on the Fox's hip): every joint where bvhio puts it."""
    src = tmp_path / "hip.bvh"
    src.write_text(MOVING_HIP)
    scene, _ = scene_from_bvh(src)
    assert scene.rig.joints[scene.rig.index("hip")].translation is not None
    for f in range(3):
        t = np.array([1.0 + f])
        ours = world_matrices(scene, pose_angles(scene, t), t)[0]
        for name, where in _world_by_bvhio(src, f).items():
            np.testing.assert_allclose(ours[scene.rig.index(name), :3, 3], where, atol=1e-5, err_msg=name)


@pytest.mark.parametrize("fmt", ["bvh", "glb", "anim", "json"])
def test_translation_below_the_root_survives_export(
    fmt: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """BVH export wrote position channels on the root only, silently (while claiming BVH holds
    translation); every format that holds translation now carries the hip's, and reads it back."""
    src = tmp_path / "hip.bvh"
    src.write_text(MOVING_HIP)
    scene, _ = scene_from_bvh(src)
    out = tmp_path / f"again.{fmt}"
    if fmt == "anim":
        base = tmp_path / "base.json"
        assert main(["convert", str(src), str(base)]) == 0
        assert main(["convert", str(base), str(out)]) == 0
        argv_back = ["convert", str(out), str(tmp_path / "back.json"), "--onto", str(base)]
    else:
        assert main(["convert", str(src), str(out)]) == 0
        argv_back = ["convert", str(out), str(tmp_path / "back.json")]
    err = capsys.readouterr().err
    assert "translation" not in err, err
    if fmt == "bvh":
        assert out.read_text().count("CHANNELS 6") == 2
        frames = [0, 1, 2]
        for f in frames:
            assert set(_world_by_bvhio(out, f)) >= {"root", "hip", "knee"}
            for name, where in _world_by_bvhio(out, f).items():
                np.testing.assert_allclose(where, _world_by_bvhio(src, f)[name], atol=1e-5, err_msg=name)
    assert main(argv_back) == 0, capsys.readouterr().err
    from optimo_rt.io.scenes import load_scene

    back = load_scene(tmp_path / "back.json")
    t = np.array([1.0, 2.0, 3.0])
    before = world_matrices(scene, pose_angles(scene, t), t)[:, :, :3, 3]
    tb = 1.0 + (t - 1.0) * back.fps / scene.fps  # the same seconds (a glTF has no frame rate: 24 fps)
    after = world_matrices(back, pose_angles(back, tb), tb)[:, :, :3, 3]
    if fmt == "glb":  # written in metres, read back in them
        after = after * back.settings.meters_per_unit / scene.settings.meters_per_unit
    order = [back.rig.index(n) for n in scene.rig.names]
    np.testing.assert_allclose(after[:, order], before, atol=1e-4)


def _gltf_world(path: Path, time: float) -> dict[str, np.ndarray]:
    """Every node's world position at ``time`` by the glTF rules (T R S of each node, parents first),
    sampling the file's own LINEAR channels (slerp for rotations) at a key time."""
    import pygltflib
    from scipy.spatial.transform import Rotation

    g = pygltflib.GLTF2().load(str(path))
    blob = g.binary_blob()

    def read(index: int) -> np.ndarray:
        a = g.accessors[index]
        v = g.bufferViews[a.bufferView]
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[a.type]
        start = (v.byteOffset or 0) + (a.byteOffset or 0)
        return np.frombuffer(blob, "<f4", a.count * width, start).reshape(a.count, width).astype(np.float64)

    local_t = {i: np.array(n.translation or [0.0, 0.0, 0.0]) for i, n in enumerate(g.nodes)}
    local_r = {i: np.array(n.rotation or [0.0, 0.0, 0.0, 1.0]) for i, n in enumerate(g.nodes)}
    anim = g.animations[0]
    for ch in anim.channels:
        s = anim.samplers[ch.sampler]
        times, values = read(s.input)[:, 0], read(s.output)
        k = int(np.argmin(np.abs(times - time)))
        assert abs(times[k] - time) < 1e-6  # a key time: no interpolation rule needed
        if ch.target.path == "translation":
            local_t[ch.target.node] = values[k]
        elif ch.target.path == "rotation":
            local_r[ch.target.node] = values[k]
    parent = {c: i for i, n in enumerate(g.nodes) for c in n.children or []}
    world: dict[int, np.ndarray] = {}

    def of(i: int) -> np.ndarray:
        if i not in world:
            m = np.eye(4)
            m[:3, :3] = Rotation.from_quat(local_r[i]).as_matrix()
            m[:3, 3] = local_t[i]
            world[i] = of(parent[i]) @ m if i in parent else m
        return world[i]

    return {g.nodes[i].name: of(i)[:3, 3] for i in g.skins[0].joints}


def test_the_fox_hip_travels_as_the_gltf_says() -> None:
    """The Fox's b_Hip_01 (below the root) has translation keys: it was held at rest (a warning); now
    every joint is where the file's own node hierarchy puts it, at key times of the first animation."""
    path = shared_file(FOX)
    scene, warnings = scene_from_gltf(path)
    assert not any("held at rest" in w for w in warnings), warnings
    key_times = [0.0, 0.5, 1.0]
    size = scene.rig.size()
    for time in key_times:
        frame = np.array([1.0 + time * scene.fps])
        ours = world_matrices(scene, pose_angles(scene, frame), frame)[0]
        theirs = _gltf_world(path, time)
        worst = max(float(np.abs(ours[scene.rig.index(n), :3, 3] - p).max()) for n, p in theirs.items())
        assert worst < 1e-4 * size, (time, worst / size)


@pytest.mark.parametrize("fmt", ["bvh", "glb", "gltf"])
def test_blender_reads_every_export_at_its_samples(fmt: str, tmp_path: Path) -> None:
    """Blender imports the moving-hip scene's BVH and glTF exports with every bone head where
    optimo-rt puts the joint, at every sample (the hip's translation below a turned root included)."""

    src = tmp_path / "hip.bvh"
    src.write_text(MOVING_HIP)
    scene, _ = scene_from_bvh(src)
    out = tmp_path / f"export.{fmt}"
    assert main(["convert", str(src), str(out)]) == 0
    heads, ours = _blender_and_ours(scene, out, fmt)
    assert {"root", "hip", "knee"} <= set(heads)
    size = scene.rig.size()
    for name, where in heads.items():
        np.testing.assert_allclose(where, ours[:, scene.rig.index(name)], atol=1e-6 * size, err_msg=name)


# -- Maya .anim: the devkit's tangent rules, warnings that mean something, units ---------------------
def _anim_file(tmp_path: Path, keys: str, weighted: int = 0) -> Path:
    path = tmp_path / "curve.anim"
    path.write_text(
        "animVersion 1.1;\ntimeUnit film;\nlinearUnit cm;\nangularUnit deg;\nstartTime 1;\nendTime 13;\n"
        "anim rotate.rotateX rotateX hip 0 0 0;\nanimData {\n  input time;\n  output angular;\n"
        f"  weighted {weighted};\n  preInfinity constant;\n  postInfinity constant;\n  keys {{\n{keys}  }}\n}}\n"
    )
    return path


def _onto() -> Scene:
    z = (Channel(), Channel(), Channel())
    return Scene(Rig((Joint("hip", -1, (0.0, 0.0, 0.0), z),)), 1.0, 13.0, 24.0)


def _slope_deg(channel: Channel, frame: float, side: float) -> float:
    """The curve's slope (deg per frame) just after (side +1) or before (-1) ``frame``."""
    h = 1e-6
    a, b = (frame, frame + h) if side > 0 else (frame - h, frame)
    return float(
        np.degrees(channel.evaluate(np.array([b]))[0][0] - channel.evaluate(np.array([a]))[0][0]) / h
    )


def test_a_maya_spline_tangent_on_an_end_key_points_at_its_neighbour(tmp_path: Path) -> None:
    """The devkit's spline tangent at the first and last key is the slope to the one neighbour (it was
    read flat, silently: 4.4 deg off on a 4-key curve); inside, the slope through both neighbours."""
    from optimo_rt.io.maya_anim import import_anim, read_anim

    keys = "".join(f"    {t} {v} spline spline 1 0 0;\n" for t, v in ((1, 0), (5, 20), (9, 10), (13, 40)))
    notes: list[str] = []
    scene = import_anim(read_anim(_anim_file(tmp_path, keys)), _onto(), notes)
    rx = scene.rig.joints[0].channels[0]
    assert abs(_slope_deg(rx, 1.0, +1) - 20 / 4) < 1e-3  # towards key 2
    assert abs(_slope_deg(rx, 13.0, -1) - 30 / 4) < 1e-3  # from key 3
    assert abs(_slope_deg(rx, 5.0, +1) - 10 / 8) < 1e-3  # (10 - 0) / (9 - 1): through both neighbours
    assert notes == []  # a spline is read exactly: nothing to warn about


def test_a_weighted_handle_past_its_neighbour_warns_once_with_a_count(tmp_path: Path) -> None:
    """A weighted tangent whose handle reaches beyond the next key was accepted silently."""
    from optimo_rt.io.maya_anim import import_anim, read_anim

    # keys 4 frames (1/6 s) apart; out handles of 0.5 s (12 frames) on keys 1 and 2
    keys = (
        "    1 0 fixed fixed 1 0 0 0 0.05 10 0.5;\n    5 20 fixed fixed 1 0 0 0 0.05 0 0.5;\n"
        "    9 10 fixed fixed 1 0 0 0 0.05 0 0.05;\n"
    )
    notes: list[str] = []
    import_anim(read_anim(_anim_file(tmp_path, keys, weighted=1)), _onto(), notes)
    past = [n for n in notes if "past the neighbouring key" in n]
    assert len(past) == 1 and "2 key(s) on 1 curve(s)" in past[0] and "line 15" in past[0], notes


def test_example_anim_warns_once_per_kind_and_only_where_something_is_lost() -> None:
    """example.anim gave 40 warnings for 60 keys (one per key line, and its scale curves, constant at 1,
    'skipped'); now one line per kind of approximation, with its count."""
    from optimo_rt.io.maya_anim import import_anim, read_anim
    from tests.test_interchange import _joints_rig

    anim = read_anim(shared_file("maya_anim/ssbh_editor_fork/example.anim"))
    notes: list[str] = []
    import_anim(anim, _joints_rig(["joint1", "joint2", "joint3", "joint4", "joint5"]), notes)
    assert len(notes) == 1, notes
    assert "auto tangents approximated" in notes[0] and "36 key(s) on 12 curve(s)" in notes[0]


def test_anim_export_writes_centimetres_and_says_nothing_false_about_units(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The .anim export warned 'lengths are written in scene units' while writing (rightly) cm; a user
    who believed it rescaled by the unit factor. The hip's translateX keys are the BVH's x in cm."""
    src = tmp_path / "hip.bvh"
    src.write_text(MOVING_HIP.replace("OFFSET 0 10 0", "OFFSET 0 60 0"))  # 60 units tall: inches
    scene, warnings = scene_from_bvh(src)
    mpu = scene.settings.meters_per_unit
    assert mpu != 1.0 and warnings
    out = tmp_path / "hip.anim"
    assert main(["convert", str(src), str(out)]) == 0
    err = capsys.readouterr().err
    assert "length unit" not in err and "scene units" not in err, err
    text = out.read_text()
    assert "linearUnit cm;" in text
    block = text[text.index("anim translate.translateX translateX hip") :]
    block = block[block.index("keys {") : block.index("}")]
    values = [float(line.split()[1]) for line in block.splitlines()[1:] if line.strip()]
    bvh_x = [float(row.split()[6]) for row in MOVING_HIP.split("Frame Time: 0.04\n")[1].splitlines()]
    np.testing.assert_allclose(values, np.array(bvh_x) * mpu / 0.01, rtol=1e-9)


# -- glTF: every animation, and warnings only where something is lost ------------------------------
def test_a_multi_animation_gltf_says_what_it_converts_and_all_writes_every_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Fox.glb holds Survey, Walk and Run: a convert kept the first, silently; now it says so, and
    ``--animation all`` writes the three (read back with pygltflib: names, lengths, first poses)."""
    import pygltflib
    from scipy.spatial.transform import Rotation

    src = shared_file(FOX)
    one = tmp_path / "one.glb"
    assert main(["convert", str(src), str(one)]) == 0
    err = capsys.readouterr().err
    assert "holds 3 animations (Survey, Walk, Run)" in err and "--animation all" in err, err
    assert len(pygltflib.GLTF2().load(str(one)).animations) == 1
    every = tmp_path / "every.glb"
    assert main(["convert", str(src), str(every), "--animation", "all"]) == 0, capsys.readouterr().err
    source, out = pygltflib.GLTF2().load(str(src)), pygltflib.GLTF2().load(str(every))
    assert [a.name.split("(")[-1].rstrip(")") for a in out.animations] == [a.name for a in source.animations]

    def first_rotations(g: pygltflib.GLTF2, anim: pygltflib.Animation) -> tuple[float, dict[int, np.ndarray]]:
        blob, out_q, end = g.binary_blob(), {}, 0.0
        for ch in anim.channels:
            s = anim.samplers[ch.sampler]
            a, t = g.accessors[s.output], g.accessors[s.input]
            end = max(end, t.max[0])
            if ch.target.path == "rotation":
                v = g.bufferViews[a.bufferView]
                at = (v.byteOffset or 0) + (a.byteOffset or 0)
                out_q[ch.target.node] = np.frombuffer(blob, "<f4", 4, at).astype(np.float64)
        return end, out_q

    for a_src, a_out in zip(source.animations, out.animations, strict=True):
        end_src, q_src = first_rotations(source, a_src)
        end_out, q_out = first_rotations(out, a_out)
        assert abs(end_src - end_out) < 1.0 / 24 + 1e-6
        for node, q in q_src.items():
            angle = (Rotation.from_quat(q_out[node]) * Rotation.from_quat(q).inv()).magnitude()
            assert np.degrees(angle) < 1e-3, (a_src.name, node)
    assert main(["convert", str(src), str(tmp_path / "x.bvh"), "--animation", "all"]) == 2
    line = [ln for ln in capsys.readouterr().err.splitlines() if "error" in ln]
    assert len(line) == 1 and "--animation" in line[0] and "glTF output only" in line[0]


@pytest.mark.parametrize(("scale", "warns"), [(1.0, False), (2.0, True)])
def test_a_gltf_scale_channel_warns_only_where_it_moves(scale: float, warns: bool, tmp_path: Path) -> None:
    """A Blender re-import always warned about channels 'held at rest' that are constant at rest (its
    exporter writes a scale channel per bone); a scale that does move still warns, with a count."""
    from tests.test_fuzz import glb_parts, write_glb

    doc, blob = glb_parts()
    anim = doc["animations"][0]
    times = anim["samplers"][0]["input"]
    count = doc["accessors"][times]["count"]
    values = np.full((count, 3), scale, dtype="<f4")
    while len(blob) % 4:
        blob.append(0)
    doc["bufferViews"].append({"buffer": 0, "byteOffset": len(blob), "byteLength": values.nbytes})
    blob += values.tobytes()
    doc["buffers"][0]["byteLength"] = len(blob)
    doc["accessors"].append(
        {"bufferView": len(doc["bufferViews"]) - 1, "componentType": 5126, "count": count, "type": "VEC3"}
    )
    for node in (0, 1):
        anim["samplers"].append({"input": times, "output": len(doc["accessors"]) - 1})
        anim["channels"].append(
            {"sampler": len(anim["samplers"]) - 1, "target": {"node": node, "path": "scale"}}
        )
    path = write_glb(tmp_path / "scaled.glb", doc, blob)
    _, warnings = scene_from_gltf(path)
    moved = [w for w in warnings if "held at rest" in w]
    assert (moved != []) == warns, warnings
    if warns:
        assert "2 scale channel(s) that move" in moved[0]


# -- sampled exports and what moves between samples ----------------------------------------------------
def _spike_scene() -> Scene:
    """One joint that swings 30 deg and back within one frame (keys at 1, 1.5, 2: flat tangents)."""
    keys = auto_tangents(np.array([1.0, 1.5, 2.0, 3.0]), np.radians([0.0, 30.0, 0.0, 0.0]), "flat")
    rx = Channel(0.0, keys)
    return Scene(Rig((Joint("bone", -1, (0.0, 0.0, 0.0), (rx, Channel(), Channel())),)), 1.0, 3.0, 24.0)


def _dense_loss(scene: Scene, rate: float) -> float:
    """Degrees between the curve and straight lines through its samples every 1/rate s, on a dense grid
    (the channel evaluated directly: no sampling code of the export)."""
    rx = scene.rig.joints[0].channels[0]
    step = scene.fps / rate
    samples = 1.0 + step * np.arange(int(np.ceil(2.0 / step - 1e-9)) + 1)
    dense = np.linspace(1.0, samples[-1], 4001)
    truth = rx.evaluate(dense)[0]
    line = np.interp(dense, samples, rx.evaluate(samples)[0])
    return float(np.degrees(np.abs(truth - line).max()))


def test_a_sampled_export_warns_what_moves_between_samples_and_fps_auto_keeps_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A 30 deg swing between two samples was lost silently; now the warning gives the figure, and
    ``--fps auto`` writes the lowest rate (of the fps's multiples) that keeps within 0.5 deg."""
    import re

    from optimo_rt.io.native import dumps_native

    src = tmp_path / "spike.json"
    src.write_text(dumps_native(_spike_scene()))
    out = tmp_path / "spike.bvh"
    assert main(["convert", str(src), str(out)]) == 0
    err = capsys.readouterr().err
    figure = re.search(r"miss up to ([0-9.]+) deg", err)
    assert figure is not None and "--fps auto" in err, err
    assert abs(float(figure.group(1)) - _dense_loss(_spike_scene(), 24.0)) < 0.05 * 30
    assert main(["convert", str(src), str(out), "--fps", "auto"]) == 0
    said = capsys.readouterr()
    assert "miss up to" not in said.err, said.err
    rate = 1.0 / float(re.search(r"Frame Time: (\S+)", out.read_text()).group(1))  # type: ignore[union-attr]
    assert _dense_loss(_spike_scene(), rate) <= 0.5 * 1.05
    lower = {48.0: 24.0, 72.0: 48.0, 96.0: 72.0, 144.0: 96.0, 192.0: 144.0, 288.0: 192.0, 384.0: 288.0}
    assert round(rate) in lower and _dense_loss(_spike_scene(), lower[round(rate)]) > 0.5


@pytest.mark.parametrize("value", ["5e-324", "1e-4", "-1", "nan", "1e300", "fast"])
def test_a_bad_fps_option_is_a_one_line_error(
    value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--fps 5e-324`` was an OverflowError traceback (a grid of 10^300 samples)."""
    out = tmp_path / "x.bvh"
    if value == "fast":
        with pytest.raises(SystemExit) as stop:
            main(["convert", "builtin:fox-tail", str(out), "--fps", value])
        assert stop.value.code == 2 and "--fps" in capsys.readouterr().err
    else:
        assert main(["convert", "builtin:fox-tail", str(out), "--fps", value]) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("optimo-rt: error: --fps"), lines
    assert not out.exists()


# -- rest pose and bind pose --------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["waving", "conductor", "fox-tail", "skirt"])
def test_a_generated_characters_rest_is_its_bind_pose(name: str, tmp_path: Path) -> None:
    """Each joint's inverse bind matrix is the inverse of its node's world rest transform (the glTF
    rule, computed here from the nodes with scipy): the node rest was the constant channel values while
    the matrices were at zero angles, so Blender's rest view was off by up to 0.21 of the size."""
    import pygltflib
    from scipy.spatial.transform import Rotation

    out = tmp_path / f"{name}.glb"
    assert main(["convert", f"builtin:{name}", str(out)]) == 0
    g = pygltflib.GLTF2().load(str(out))
    parent = {c: i for i, n in enumerate(g.nodes) for c in n.children or []}

    def world(i: int) -> np.ndarray:
        n = g.nodes[i]
        m = np.eye(4)
        m[:3, :3] = Rotation.from_quat(n.rotation or [0, 0, 0, 1]).as_matrix()
        m[:3, 3] = n.translation or [0, 0, 0]
        return world(parent[i]) @ m if i in parent else m

    skin = g.skins[0]
    a = g.accessors[skin.inverseBindMatrices]
    v = g.bufferViews[a.bufferView]
    ibm = np.frombuffer(g.binary_blob(), "<f4", 16 * a.count, (v.byteOffset or 0) + (a.byteOffset or 0))
    ibm = ibm.reshape(-1, 4, 4).transpose(0, 2, 1).astype(np.float64)  # column-major
    for k, node in enumerate(skin.joints):
        np.testing.assert_allclose(ibm[k] @ world(node), np.eye(4), atol=1e-5, err_msg=g.nodes[node].name)


@pytest.mark.parametrize("from_matrices", [True, False])
def test_blenders_rest_view_of_a_generated_character_is_its_bind_pose(
    from_matrices: bool, tmp_path: Path
) -> None:
    """Blender's rest bones stand where the rig's joints stand at zero angles (the generated mesh's
    bind pose), whether its importer takes them from the inverse bind matrices or from the nodes."""
    from optimo_rt.model.builtin import BUILTIN
    from optimo_rt.model.rig import forward_kinematics
    from tests.blender import run_blender

    out = tmp_path / "conductor.glb"
    assert main(["convert", "builtin:conductor", str(out)]) == 0
    script = (
        "arm = read(args['path'])\n"
        "reply({b.name: [b.head_local[0], b.head_local[2], -b.head_local[1]] for b in arm.data.bones})"
    )
    heads = run_blender(script, path=str(out), gltf_options={"guess_original_bind_pose": from_matrices})
    scene = BUILTIN["conductor"]()
    _, pos = forward_kinematics(scene.rig, np.zeros((1, len(scene.rig.joints), 3)))
    pos = pos[0] * scene.settings.meters_per_unit
    for name, head in heads.items():
        np.testing.assert_allclose(
            head, pos[scene.rig.index(name)], atol=1e-5 * scene.rig.size(), err_msg=name
        )


# -- Blender's own files ------------------------------------------------------------------------------
_BLENDER_BVH_EXPORT = """
arm = read(args['src'])
bpy.context.view_layer.objects.active = arm
arm.select_set(True)
first, last = arm.animation_data.action.frame_range
bpy.ops.export_anim.bvh(filepath=args['out'], frame_start=int(first), frame_end=int(last))
reply([first, last])
"""


def test_a_bvh_written_by_blender_stands_up(tmp_path: Path) -> None:
    """Blender's BVH exporter writes its Z-up world (the figure re-imported lying on its back, no
    warning): it is turned to Y up, with a warning, and every joint is where the scene Blender read
    puts it, frame for frame (a BVH's first frame is Blender's frame 1 and optimo-rt's frame 1)."""
    from optimo_rt.model.builtin import BUILTIN
    from tests.blender import run_blender

    ours = tmp_path / "waving.bvh"
    assert main(["convert", "builtin:waving", str(ours)]) == 0
    theirs = tmp_path / "from_blender.bvh"
    first, last = run_blender(_BLENDER_BVH_EXPORT, src=str(ours), out=str(theirs))
    assert first == 1.0
    scene, warnings = scene_from_bvh(theirs)
    assert any("stands along Z" in w and "turned to Y up" in w for w in warnings), warnings
    original = BUILTIN["waving"]()
    frames = np.arange(1.0, last + 1.0)
    want = world_matrices(original, pose_angles(original, frames), frames)[:, :, :3, 3]
    got = world_matrices(scene, pose_angles(scene, frames), frames)[:, :, :3, 3]
    for j, name in enumerate(original.rig.names):
        np.testing.assert_allclose(got[:, scene.rig.index(name)], want[:, j], atol=1e-5, err_msg=name)
    assert not any(j.translation is not None for j in scene.rig.joints)  # Blender's offsets repeated


@pytest.mark.parametrize("name", ["fox-tail", "waving", "skirt"])
def test_our_own_bvh_is_never_turned(name: str, tmp_path: Path) -> None:
    """A chain lying along z (the fox tail) or a figure standing along y comes back as it left."""
    out = tmp_path / f"{name}.bvh"
    assert main(["convert", f"builtin:{name}", str(out)]) == 0
    _, warnings = scene_from_bvh(out)
    assert not any("stands along Z" in w for w in warnings)


@pytest.mark.parametrize("fmt", ["glb", "bvh"])
def test_blender_reads_the_fox_exports_bone_for_bone(fmt: str, tmp_path: Path) -> None:
    """The Fox's Survey (its hip travels below the root; non-joint ancestors folded into the root) as
    .glb and BVH: Blender's bone heads where optimo-rt puts the joints at every sample, to 1e-5 of the
    Fox's size (Blender computes in float32)."""

    src = shared_file(FOX)
    scene, _ = scene_from_gltf(src)
    out = tmp_path / f"fox.{fmt}"
    assert main(["convert", str(src), str(out)]) == 0
    heads, ours = _blender_and_ours(scene, out, fmt)
    shared = [n for n in heads if n in scene.rig.names]
    assert len(shared) >= len(scene.rig.names) - 1  # every joint (a BVH End Site is no bone)
    worst = max(float(np.abs(heads[n] - ours[:, scene.rig.index(n)]).max()) for n in shared)
    assert worst < 1e-5 * scene.rig.size(), worst / scene.rig.size()


def test_a_gltf_blender_wrote_from_ours_reads_back_without_false_warnings(tmp_path: Path) -> None:
    """Blender re-exports the Fox we wrote (its own sampling, scale and STEP channels that hold still):
    the import warns of nothing that is lost, and every joint is where it was, at every frame."""
    from tests.blender import run_blender

    ours = tmp_path / "fox.glb"
    assert main(["convert", str(shared_file(FOX)), str(ours)]) == 0
    theirs = tmp_path / "from_blender.glb"
    run_blender(
        "read(args['src'])\nbpy.ops.export_scene.gltf(filepath=args['out'], export_format='GLB')\nreply(0)",
        src=str(ours), out=str(theirs),
    )  # fmt: skip
    before, _ = scene_from_gltf(ours)
    after, warnings = scene_from_gltf(theirs)
    assert [w for w in warnings if "centimetres" not in w] == [], warnings
    t = np.arange(before.min_frame, before.max_frame + 1e-9)
    a = world_matrices(before, pose_angles(before, t), t)[:, :, :3, 3]
    b = world_matrices(after, pose_angles(after, t), t)[:, :, :3, 3]
    order = [after.rig.index(n) for n in before.rig.names]
    assert np.abs(a - b[:, order]).max() < 1e-5 * before.rig.size()


_BLENDER_SKINNED = """
read(args['path'])
scene = bpy.context.scene
frame = args['seconds'] * scene.render.fps / scene.render.fps_base
scene.frame_set(int(frame // 1), subframe=frame - int(frame // 1))
body = next(o for o in bpy.data.objects if o.type == 'MESH')
evaluated = body.evaluated_get(bpy.context.evaluated_depsgraph_get())
mesh = evaluated.to_mesh()
out = []
for v in mesh.vertices:
    x, y, z = evaluated.matrix_world @ v.co
    out.append([x, z, -y])
reply(out)
"""


def test_blenders_skinned_fox_is_optimo_rts(tmp_path: Path) -> None:
    """Blender deforms the exported Fox's mesh (its own linear blend skinning of the file's weights
    and inverse bind matrices) onto the vertices optimo-rt's skinning gives, at a frame mid-motion
    (compared point to nearest point: Blender's importer may reorder vertices)."""
    from scipy.spatial import cKDTree

    from optimo_rt.io.gltf import character_from_gltf
    from tests.blender import run_blender

    src = shared_file(FOX)
    scene, _ = scene_from_gltf(src)
    out = tmp_path / "fox.glb"
    assert main(["convert", str(src), str(out)]) == 0
    frame = 1.0 + 30.0  # on the sample grid: the file holds this pose exactly
    theirs = np.array(run_blender(_BLENDER_SKINNED, path=str(out), seconds=(frame - 1.0) / scene.fps))
    mesh, _ = character_from_gltf(src, scene.rig)
    t = np.array([frame])
    world = world_matrices(scene, pose_angles(scene, t), t)[0]
    ours = mesh.skin_cpu(mesh.skin_matrices(world))
    size = scene.rig.size()
    there = cKDTree(ours).query(theirs)[0].max()
    back = cKDTree(theirs).query(ours)[0].max()
    assert max(there, back) < 1e-5 * size, (there / size, back / size)
