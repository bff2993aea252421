from __future__ import annotations

import base64
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from optimo_rt.errors import InputError
from optimo_rt.io.gltf import _local, _quat_matrix, character_from_gltf, open_gltf, scene_from_gltf
from optimo_rt.io.scenes import load_scene
from optimo_rt.model.pose import pose_angles, world_matrices
from tests.conftest import shared_file


def test_fox_skeleton_keys_and_mesh() -> None:
    path = shared_file("gltf/Fox/glTF-Binary/Fox.glb")
    scene, warnings = scene_from_gltf(path)
    names = scene.rig.names
    assert len(names) == 24
    tail = [names.index(n) for n in ("b_Tail01_012", "b_Tail02_013", "b_Tail03_014")]
    assert scene.rig.joints[tail[1]].parent == tail[0] and scene.rig.joints[tail[2]].parent == tail[1]
    assert scene.settings.meters_per_unit == 0.01 and any("centimetres" in w for w in warnings)
    assert scene.name == "Fox (Survey)" and scene.key_count() > 1000
    mesh, mesh_warnings = character_from_gltf(path, scene.rig)
    assert mesh.positions.shape == (1728, 3) and mesh.texture is not None
    np.testing.assert_allclose(mesh.weights.sum(axis=1), 1.0, atol=1e-6)
    assert mesh_warnings == []


def test_fox_keys_reproduce_the_sampled_poses() -> None:
    """At every 10th keyframe the rig's world transforms equal glTF's node transforms (rotations animated)."""
    path = shared_file("gltf/Fox/glTF-Binary/Fox.glb")
    scene, _ = scene_from_gltf(path, animation="Walk")
    g = open_gltf(path)
    doc = g.doc
    anim = next(a for a in doc.animations if a.name == "Walk")
    parent = {c: i for i, n in enumerate(doc.nodes) for c in (n.children or [])}
    samplers = {
        ch.target.node: anim.samplers[ch.sampler] for ch in anim.channels if ch.target.path == "rotation"
    }
    times = g.accessor(next(iter(samplers.values())).input)[:, 0]
    for k in range(0, len(times), 10):
        rot = {n: g.accessor(s.output)[k] for n, s in samplers.items()}

        def local(n: int, rot: dict = rot) -> np.ndarray:  # type: ignore[type-arg]
            m = _local(doc.nodes[n], g, "")
            if n in rot:
                m[:3, :3] = _quat_matrix(np.array(rot[n], dtype=float))
            return m

        def world(n: int) -> np.ndarray:
            m = local(n)
            while n in parent:
                n = parent[n]
                m = local(n) @ m
            return m

        ours = world_matrices(scene, pose_angles(scene, np.array([1.0 + times[k] * scene.fps])))[0]
        for node in doc.skins[0].joints:
            name = doc.nodes[node].name
            np.testing.assert_allclose(ours[scene.rig.index(name)], world(node), atol=1e-3)


def test_glb_is_accepted_wherever_a_scene_is() -> None:
    path = shared_file("gltf/Fox/glTF-Binary/Fox.glb")
    scene = load_scene(path, animation="Run")
    assert scene.name == "Fox (Run)" and scene.character is not None
    with pytest.raises(InputError) as e:
        load_scene(path, animation="Dance")
    assert "'Survey', 'Walk', 'Run'" in e.value.message and e.value.place == "animations"


def _simple_skin(tmp_path: Path) -> dict:  # type: ignore[type-arg]
    return json.loads(shared_file("gltf/SimpleSkin/glTF-Embedded/SimpleSkin.gltf").read_text())


def test_simple_skin_binds_exactly(tmp_path: Path) -> None:
    path = shared_file("gltf/SimpleSkin/glTF-Embedded/SimpleSkin.gltf")
    scene, _ = scene_from_gltf(path)
    mesh, _ = character_from_gltf(path, scene.rig)
    rest = np.array([[[c.value for c in j.channels] for j in scene.rig.joints]])
    rest[0, 1, 2] = 0.0  # joint 1 is animated; its rest rotation is the identity in this file
    skinned = mesh.skin_cpu(mesh.skin_matrices(world_matrices(scene, rest)[0]))
    np.testing.assert_allclose(skinned, mesh.positions, atol=1e-6)


def test_file_without_a_skin(tmp_path: Path) -> None:
    doc = _simple_skin(tmp_path)
    del doc["skins"]
    del doc["nodes"][0]["skin"]
    p = tmp_path / "noskin.gltf"
    p.write_text(json.dumps(doc))
    with pytest.raises(InputError) as e:
        scene_from_gltf(p)
    assert e.value.source == str(p) and e.value.place == "skins" and "no skin" in e.value.message


def test_truncated_files(tmp_path: Path) -> None:
    fox = shared_file("gltf/Fox/glTF-Binary/Fox.glb").read_bytes()
    p = tmp_path / "cut.glb"
    p.write_bytes(fox[: len(fox) * 2 // 3])
    with pytest.raises(InputError) as e:
        scene, _ = scene_from_gltf(p)
        character_from_gltf(p, scene.rig)
    assert e.value.source == str(p)
    # a .gltf whose buffer is shorter than it claims
    doc = _simple_skin(tmp_path)
    uri = doc["buffers"][0]["uri"]
    head, data = uri.split(",", 1)
    doc["buffers"][0]["uri"] = head + "," + base64.b64encode(base64.b64decode(data)[:100]).decode()
    q = tmp_path / "short.gltf"
    q.write_text(json.dumps(doc))
    scene, _ = scene_from_gltf(q)  # the skeleton and animation live in other buffers
    with pytest.raises(InputError) as e:
        character_from_gltf(q, scene.rig)
    assert e.value.place == "buffers[0]" and "truncated" in e.value.message


def test_more_than_four_influences_keeps_the_largest(tmp_path: Path) -> None:
    doc = _simple_skin(tmp_path)
    prim = doc["meshes"][0]["primitives"][0]
    count = doc["accessors"][prim["attributes"]["POSITION"]]["count"]
    # a second set of 4 influences, all on joint 1 with a large weight: after the cut, joint 1 dominates
    joints1 = np.ones((count, 4), dtype=np.uint16)
    weights1 = np.full((count, 4), 0.0, dtype=np.float32)
    weights1[:, 0] = 5.0
    raw = base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1])
    offset = len(raw)
    blob = raw + joints1.tobytes() + weights1.tobytes()
    doc["buffers"][0] = {
        "byteLength": len(blob),
        "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode(),
    }
    views = doc["bufferViews"]
    views.append({"buffer": 0, "byteOffset": offset, "byteLength": joints1.nbytes})
    views.append({"buffer": 0, "byteOffset": offset + joints1.nbytes, "byteLength": weights1.nbytes})
    acc = doc["accessors"]
    acc.append({"bufferView": len(views) - 2, "componentType": 5123, "count": count, "type": "VEC4"})
    acc.append({"bufferView": len(views) - 1, "componentType": 5126, "count": count, "type": "VEC4"})
    prim["attributes"]["JOINTS_1"] = len(acc) - 2
    prim["attributes"]["WEIGHTS_1"] = len(acc) - 1
    p = tmp_path / "eight.gltf"
    p.write_text(json.dumps(doc))
    scene, _ = scene_from_gltf(p)
    mesh, warnings = character_from_gltf(p, scene.rig)
    assert any("8 influences" in w and "largest 4" in w for w in warnings)
    assert mesh.joints.shape == (count, 4)
    np.testing.assert_allclose(mesh.weights.sum(axis=1), 1.0, atol=1e-6)
    assert np.all(mesh.joints[:, 0] == scene.rig.index(scene.rig.names[1]))


def test_missing_texture_falls_back_to_the_base_colour(tmp_path: Path) -> None:
    src = shared_file("gltf/Fox/glTF/Fox.gltf")
    shutil.copy(src, tmp_path / "Fox.gltf")
    shutil.copy(src.parent / "Fox.bin", tmp_path / "Fox.bin")  # Texture.png left behind
    scene, _ = scene_from_gltf(tmp_path / "Fox.gltf")
    mesh, warnings = character_from_gltf(tmp_path / "Fox.gltf", scene.rig)
    assert mesh.texture is None
    assert any("texture unusable" in w and "base colour" in w for w in warnings)
