"""The free root (issue 19, item 1): the ``root`` setting, and translation channels below the root as
degrees of freedom in the parent's frame.

References: the glTF file's own node transforms composed by hand at its key times (no optimo_rt code
reads them), the ``bvhio`` BVH parser, a hand-built BVH whose answer is worked out here, and Blender's
importers where ``bpy`` is installed.
"""

from __future__ import annotations

import json
import struct
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from optimo_rt.cli import main
from optimo_rt.errors import InputError
from optimo_rt.io.bvh import dumps_bvh, save_bvh, scene_from_bvh
from optimo_rt.io.gltf import scene_from_gltf
from optimo_rt.io.native import dumps_native, scene_from_native
from optimo_rt.io.scenes import load_scene
from optimo_rt.model.builtin import BUILTIN
from optimo_rt.model.curves import Channel
from optimo_rt.model.pose import pose_angles, world_matrices
from optimo_rt.model.rig import Rig, free_body
from optimo_rt.model.scene import Scene, Settings, check_scene
from tests.conftest import shared_file

FOX = "gltf/Fox/glTF-Binary/Fox.glb"
CMU = "bvh/cmu_via_bvh11/131_01.bvh"

# A root turned 90 degrees about y, its child's position channel (10, 0, 0) in the root's frame: the
# child sits at root + Ry(90) (10, 0, 0) = (0, 0, -10) from the root (not at +10 x: world axes).
HAND_BVH = """HIERARCHY
ROOT hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT spine
  {
    OFFSET 0 5 0
    CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
    JOINT head
    {
      OFFSET 0 4 0
      CHANNELS 3 Zrotation Yrotation Xrotation
      End Site
      {
        OFFSET 0 3 0
      }
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.04
1 2 3  0 90 0   10 0 0  0 0 0   0 0 0
1 2 3  0 90 0   10 0 0  0 0 30  0 0 0
2 2 3  0 45 0   8 1 0   0 0 0   0 0 20
"""


def _hand_scene(tmp_path: Path) -> tuple[Path, Scene]:
    path = tmp_path / "hand.bvh"
    path.write_text(HAND_BVH)
    scene, _ = scene_from_bvh(path)
    return path, scene


def test_a_bvh_position_channel_below_the_root_acts_in_the_parents_frame(tmp_path: Path) -> None:
    _, scene = _hand_scene(tmp_path)
    t = np.array([1.0])
    world = world_matrices(scene, pose_angles(scene, t), t)[0]
    rig = scene.rig
    np.testing.assert_allclose(world[rig.index("hips"), :3, 3], [1.0, 2.0, 3.0], atol=1e-9)
    np.testing.assert_allclose(world[rig.index("spine"), :3, 3], [1.0, 2.0, 3.0 - 10.0], atol=1e-9)
    np.testing.assert_allclose(world[rig.index("head"), :3, 3], [1.0, 6.0, 3.0 - 10.0], atol=1e-9)


def test_the_hand_bvh_matches_the_reference_parser_and_round_trips(tmp_path: Path) -> None:
    bvhio = pytest.importorskip("bvhio", reason="the bvhio BVH parser (test extra) is the reference")
    path, scene = _hand_scene(tmp_path)
    out = tmp_path / "again.bvh"
    for file in (path, out):
        if file is out:
            save_bvh(scene, out)
        root = bvhio.readAsHierarchy(str(file))
        for f in range(3):
            root.loadPose(f)
            t = np.array([1.0 + f])
            ours = world_matrices(scene, pose_angles(scene, t), t)[0]
            for joint, _, _ in root.layout():
                k = scene.rig.index(joint.Name)
                np.testing.assert_allclose(ours[k, :3, 3], np.array(joint.PositionWorld), atol=1e-4)


def _accessor(doc: dict, blob: bytes, index: int) -> np.ndarray:
    """A float accessor read straight from the GLB's binary chunk (no optimo_rt reader)."""
    a = doc["accessors"][index]
    view = doc["bufferViews"][a["bufferView"]]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[a["type"]]
    start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
    stride = view.get("byteStride", 4 * width)
    raw = np.frombuffer(blob, dtype=np.uint8, count=stride * a["count"], offset=start)
    return raw.reshape(a["count"], stride)[:, : 4 * width].copy().view("<f4").reshape(a["count"], width)


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_the_fox_hip_travels_as_the_gltf_file_composes_it() -> None:
    """The Fox's hip translates under its still root: every joint's world position at the Walk's key
    times equals the file's node transforms composed by hand (it was held at rest: centimetres off)."""
    path = shared_file(FOX)
    data = path.read_bytes()
    length = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20 : 20 + length])
    blob = data[20 + length + 8 :]
    anim = next(a for a in doc["animations"] if a["name"] == "Walk")
    nodes = doc["nodes"]
    local: dict[tuple[int, str], np.ndarray] = {}
    times = None
    for ch in anim["channels"]:
        s = anim["samplers"][ch["sampler"]]
        times = _accessor(doc, blob, s["input"])[:, 0]
        local[(ch["target"]["node"], ch["target"]["path"])] = _accessor(doc, blob, s["output"])
    assert times is not None
    parent = {k: i for i, n in enumerate(nodes) for k in n.get("children", [])}
    scene, _ = scene_from_gltf(path, "Walk")
    assert scene.settings.root == "free" and scene.rig.joints[free_body(scene.rig)].name == "b_Hip_01"
    frames = 1.0 + times.astype(np.float64) * scene.fps
    ours = world_matrices(scene, pose_angles(scene, frames), frames)
    name_of = {i: n.get("name") for i, n in enumerate(nodes)}
    hip_node = next(i for i, name in name_of.items() if name == "b_Hip_01")
    moved = float(np.abs(local[(hip_node, "translation")] - scene.rig.joints[2].offset).max())
    worst = 0.0
    for f in range(0, len(times), 5):

        def world(i: int, f: int = f) -> np.ndarray:
            n = nodes[i]
            m = np.eye(4)
            t = local.get((i, "translation"))
            q = local.get((i, "rotation"))
            m[:3, 3] = t[f] if t is not None else n.get("translation", [0, 0, 0])
            m[:3, :3] = _quat_matrix(np.array(q[f] if q is not None else n.get("rotation", [0, 0, 0, 1])))
            return world(parent[i]) @ m if i in parent else m

        for k, j in enumerate(scene.rig.joints):
            node = next(i for i, name in name_of.items() if name == j.name)
            theirs = world(node)[:3, 3]
            worst = max(worst, float(np.abs(ours[f, k, :3, 3] - theirs).max()))
    assert moved > 1.0  # the hip does travel (centimetres), so holding it at rest would show
    assert worst < 2e-3  # centimetres (the file's float32)


def test_the_root_setting_defaults_by_what_the_character_does() -> None:
    for name in BUILTIN:  # the paper's scenes hang from a fixed root; the jump and the walk go free
        expected = "free" if name in ("jump", "walk") else "fixed"
        assert load_scene(f"builtin:{name}").settings.root == expected, name
    assert Settings().root == "fixed"
    cmu, _ = scene_from_bvh(shared_file(CMU))
    assert cmu.settings.root == "free" and cmu.rig.joints[free_body(cmu.rig)].name == "Hips"


def test_the_root_setting_is_saved_read_and_checked(tmp_path: Path) -> None:
    _, scene = _hand_scene(tmp_path)
    assert scene.settings.root == "free"
    text = dumps_native(scene)
    back = scene_from_native(json.loads(text), "s.json")
    assert back.settings.root == "free" and back.rig == scene.rig
    fixed = replace(back, settings=replace(back.settings, root="fixed"))
    assert scene_from_native(json.loads(dumps_native(fixed)), "s.json").settings.root == "fixed"
    doc = json.loads(text)
    del doc["settings"]["root"]
    assert scene_from_native(doc, "old.json").settings.root == "fixed"  # files from before free roots
    doc["settings"]["root"] = "floating"
    with pytest.raises(InputError) as e:
        scene_from_native(doc, "bad.json")
    assert e.value.line() == "bad.json: settings.root: 'floating' is no root mode: fixed or free"
    with pytest.raises(InputError, match="settings: root"):
        check_scene(replace(back, settings=replace(back.settings, root="loose")), "x")


def test_info_says_which_body_a_free_root_frees(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path, _ = _hand_scene(tmp_path)
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "root free: hips goes where its curves take it" in out
    spine = next(line for line in out.splitlines() if line.strip().startswith("spine"))
    assert "pos_x: 3 keys, pos_y: 3 keys" in spine  # its translation channels are listed
    assert main(["info", "builtin:waving"]) == 0
    assert "root fixed: root is held at its offset" in capsys.readouterr().out


def test_a_translating_joint_below_the_root_round_trips_through_bvh_text(tmp_path: Path) -> None:
    _, scene = _hand_scene(tmp_path)
    text = dumps_bvh(scene)
    assert text.count("CHANNELS 6") == 2  # the root and the translating spine
    out = tmp_path / "b.bvh"
    out.write_text(text)
    back, _ = scene_from_bvh(out)
    t = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(
        world_matrices(back, pose_angles(back, t), t),
        world_matrices(scene, pose_angles(scene, t), t),
        atol=1e-9,
    )


@pytest.mark.parametrize("case", ["hand BVH", "Fox walk"])
def test_blender_reads_the_translating_joint_as_we_do(case: str, tmp_path: Path) -> None:
    """Blender's importers as a second reference: the distances between joints (free of its axis
    conversion and units) agree with ours at several frames; the hand BVH's spine and the Fox's hip
    translate below their roots (before: 1.7 and 3.6 units off). Blender's glTF frame 0 is our frame 1."""
    from tests.blender import run_blender

    if case == "hand BVH":
        path, scene = _hand_scene(tmp_path)
        frames, shift, action = [1, 2, 3], 0, ""
    else:
        path = shared_file(FOX)
        scene, _ = scene_from_gltf(path, "Walk")
        frames, shift, action = [0, 5, 10, 17], 1, "Walk"
    script = (
        "arm = read(args['path'])\n"
        "if args['action']:\n"
        "    arm.animation_data.action = next(a for a in bpy.data.actions if a.name.startswith(args['action']))\n"
        "reply(heads(arm, args['frames']))"
    )
    options = {"global_scale": 1.0, "frame_start": 1, "use_fps_scale": False}
    heads = run_blender(script, path=str(path), frames=frames, action=action, bvh_options=options)
    for k, f in enumerate(frames):
        names = [n for n in heads if n in scene.rig.names]
        assert len(names) == {"hand BVH": 3, "Fox walk": 24}[case]  # every bone Blender made
        theirs = np.array([heads[n][k] for n in names])
        t = np.array([float(f + shift)])
        world = world_matrices(scene, pose_angles(scene, t), t)[0]
        ours = np.array([world[scene.rig.index(n), :3, 3] for n in names])
        d_theirs = np.linalg.norm(theirs[:, None] - theirs[None], axis=-1)
        d_ours = np.linalg.norm(ours[:, None] - ours[None], axis=-1)
        np.testing.assert_allclose(d_theirs, d_ours, atol=1e-4 * scene.rig.size())


def test_a_translating_joint_below_the_root_comes_back_from_maya_anim(tmp_path: Path) -> None:
    """The .anim's translate curves of a joint the scene moves (the spine here, the Fox's hip) land
    on its translation channels, as a root's do."""
    from optimo_rt.io.maya_anim import dumps_anim, import_anim, read_anim

    _, scene = _hand_scene(tmp_path)
    out = tmp_path / "shot.anim"
    out.write_text(dumps_anim(scene))
    spine = scene.rig.index("spine")
    joints = list(scene.rig.joints)
    held = joints[spine].translation
    assert held is not None
    joints[spine] = replace(joints[spine], translation=tuple(Channel(c.value) for c in held))  # type: ignore[arg-type]
    still = replace(scene, rig=Rig(tuple(joints)))
    back = import_anim(read_anim(out), still)
    t = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(
        world_matrices(back, pose_angles(back, t), t),
        world_matrices(scene, pose_angles(scene, t), t),
        atol=1e-6,
    )
