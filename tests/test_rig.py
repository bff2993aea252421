from __future__ import annotations

import numpy as np
import pytest

from optimo_rt.model.builtin import waving
from optimo_rt.model.curves import Channel
from optimo_rt.model.rig import Joint, Rig, bones, euler_xyz, forward_kinematics


def _axis_rot(axis: int, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def test_euler_xyz_is_rz_ry_rx() -> None:
    rng = np.random.default_rng(3)
    for a in rng.normal(size=(20, 3)):
        expected = _axis_rot(2, a[2]) @ _axis_rot(1, a[1]) @ _axis_rot(0, a[0])
        np.testing.assert_allclose(euler_xyz(a), expected, atol=1e-14)


def _chain() -> Rig:
    z = (Channel(), Channel(), Channel())
    return Rig(
        (
            Joint("a", -1, (0.0, 1.0, 0.0), z),
            Joint("b", 0, (1.0, 0.0, 0.0), z),
            Joint("c", 1, (0.5, 0.0, 0.0), z),
        )
    )


def test_forward_kinematics_by_hand() -> None:
    rig = _chain()
    angles = np.zeros((1, 3, 3))
    angles[0, 0, 2] = np.pi / 2  # a: rot_z 90 degrees turns +x into +y
    angles[0, 1, 1] = np.pi / 2  # b: rot_y 90 degrees turns +x into -z (in b's frame)
    _, pos = forward_kinematics(rig, angles)
    np.testing.assert_allclose(pos[0, 0], [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(pos[0, 1], [0.0, 2.0, 0.0], atol=1e-12)
    # c = b + Rz(90) Ry(90) (0.5, 0, 0) = b + Rz(90) (0, 0, -0.5) = b + (0, 0, -0.5)
    np.testing.assert_allclose(pos[0, 2], [0.0, 2.0, -0.5], atol=1e-12)


def test_bone_mass_is_a_box_of_water() -> None:
    rig = _chain()
    b = bones(rig)
    assert [(x.joint, x.child) for x in b] == [(0, 1), (1, 2)]
    assert b[0].mass == pytest.approx(10.0)
    assert b[1].mass == pytest.approx(5.0)
    assert bones(rig, meters_per_unit=0.01)[0].mass == pytest.approx(0.1)


def test_rig_chain_and_size() -> None:
    rig = waving().rig
    assert rig.size() > 1.0
    assert rig.parents()[rig.index("left_elbow")] == rig.index("left_shoulder")
