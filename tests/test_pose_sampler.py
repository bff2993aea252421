"""Every joint channel evaluated in one pass (model/pose.JointSampler) gives the very numbers that
Channel.evaluate gives channel by channel: at random times, exactly on keys, before and after them."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from optimo_rt.model.builtin import BUILTIN
from optimo_rt.model.pose import JointSampler, pose_angles
from optimo_rt.model.scene import Scene
from tests.conftest import shared_file


def _scenes() -> list[Scene]:
    return [make() for make in BUILTIN.values()]


def _channel_by_channel(scene: Scene, t: np.ndarray) -> np.ndarray:  # type: ignore[type-arg]
    out = np.zeros((len(t), len(scene.rig.joints), 3))
    for i, j in enumerate(scene.rig.joints):
        for axis in range(3):
            out[:, i, axis] = j.channels[axis].evaluate(t)[0]
    return out


def _times(scene: Scene) -> np.ndarray:  # type: ignore[type-arg]
    keyed = [c.keys[:, 0] for j in scene.rig.joints for c in j.channels if c.animated]
    on_keys = np.unique(np.concatenate(keyed)) if keyed else np.zeros(0)
    rng = np.random.default_rng(7)
    around = rng.uniform(scene.min_frame - 5.0, scene.max_frame + 5.0, 40)
    return np.concatenate([around, on_keys, [scene.min_frame - 100.0, scene.max_frame + 100.0]])


@pytest.mark.parametrize("scene", _scenes(), ids=lambda s: s.name)
def test_one_pass_equals_channel_by_channel(scene: Scene) -> None:
    t = _times(scene)
    assert np.array_equal(JointSampler(scene).angles(t), _channel_by_channel(scene, t))


def test_one_pass_equals_channel_by_channel_on_the_fox() -> None:
    from optimo_rt.io.scenes import load_scene

    fox = load_scene(shared_file("gltf/Fox/glTF-Binary/Fox.glb"))
    t = _times(fox)
    sampler = JointSampler(fox)
    assert np.array_equal(sampler.angles(t), _channel_by_channel(fox, t))
    for one in t[:5]:  # one time a call, as the viewport asks
        assert np.array_equal(sampler.angles(np.array([one])), _channel_by_channel(fox, np.array([one])))


def test_single_key_and_unkeyed_channels_are_their_constant() -> None:
    scene = _scenes()[0]
    joints = list(scene.rig.joints)
    j0 = joints[0]
    one_key = np.array([[5.0, 0.3, 0.0, -1.0, 1.0, 0.0, 0.0]])
    unkeyed = replace(j0.channels[1], value=0.25, keys=np.zeros((0, 7)))
    joints[0] = replace(j0, channels=(j0.channels[0].with_keys(one_key), unkeyed, j0.channels[2]))
    edited = replace(scene, rig=replace(scene.rig, joints=tuple(joints)))
    t = np.array([-3.0, 5.0, 40.0])
    got = JointSampler(edited).angles(t)
    assert np.all(got[:, 0, 0] == 0.3) and np.all(got[:, 0, 1] == 0.25)
    assert np.array_equal(got, _channel_by_channel(edited, t))
    assert np.array_equal(pose_angles(edited, t, JointSampler(edited)), pose_angles(edited, t))
