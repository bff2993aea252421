"""The residual root wrench (issue 19, item 2) against references nobody here wrote or worked out by hand:

- Pinocchio's free-flyer model of the same box bones (``computeCentroidalMomentumTimeVariation``:
  [dL_G/dt ; m c'']) per node, on several motions (tests/reference.py, its own Bezier evaluation);
- finite differences in time of MuJoCo's own ``subtree_linvel`` and ``subtree_angmom``;
- hand cases: free fall keyed as a parabola with the scene's gravity (zero), with 0.8 g (0.2 m g up),
  standing still (the weight, no torque about the centre of mass).
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from optimo_rt.io.scenes import load_scene
from optimo_rt.model.curves import Channel, auto_tangents
from optimo_rt.model.rig import Joint, Rig, free_body
from optimo_rt.model.scene import Scene, Settings
from optimo_rt.solver.root_wrench import RootWrenchModel, scene_root_wrench, translating_joints
from tests import reference
from tests.conftest import shared_file

G = 9.81


def _keys(frames: list[float], values: list[float]) -> Channel:
    return Channel(0.0, auto_tangents(np.array(frames), np.array(values), "spline"))


def _parabola(t0: float, t1: float, y0: float, v0: float, accel: float) -> Channel:
    """y = y0 + v0 (t - t0) + accel (t - t0)^2 / 2 (per frame) as one exact Bezier segment: handles a
    third of the gap long (time linear in the curve parameter), slopes the parabola's at both ends."""
    gap = t1 - t0
    y1, v1 = y0 + v0 * gap + 0.5 * accel * gap * gap, v0 + accel * gap
    keys = np.array([[t0, y0, np.arctan(v0), -gap / 3, gap / 3], [t1, y1, np.arctan(v1), -gap / 3, gap / 3]])
    return Channel(0.0, keys)


def _still(c: Channel) -> Channel:
    return Channel(c.value if not c.animated else float(c.keys[0, 1]))


def _still_waving(**settings: object) -> Scene:
    """The waving figure with every channel held: a character of 18 joints standing still."""
    scene = load_scene("builtin:waving")
    joints = tuple(replace(j, channels=tuple(_still(c) for c in j.channels)) for j in scene.rig.joints)
    return replace(scene, rig=Rig(joints), settings=replace(scene.settings, root="free", **settings))


def _thrown(scene: Scene, gravity_fraction: float) -> Scene:
    """``scene`` with its root keyed as a throw: x at constant speed, y a parabola under the given
    fraction of the scene's gravity (scene units = metres here), over frames 1..25."""
    spf = scene.seconds_per_frame
    accel = -gravity_fraction * G * spf * spf  # units per frame^2
    root = scene.rig.joints[0]
    x = _parabola(1.0, 25.0, root.offset[0], 0.02, 0.0)
    y = _parabola(1.0, 25.0, root.offset[1], 0.15, accel)
    moved = replace(root, translation=(x, y, Channel(root.offset[2])))
    return replace(scene, rig=Rig((moved, *scene.rig.joints[1:])), min_frame=1.0, max_frame=25.0)


@pytest.mark.parametrize("build", ["box", "figure"])
def test_free_fall_keyed_with_the_scenes_gravity_has_no_residual(build: str) -> None:
    if build == "box":
        c = Channel
        rig = Rig(
            (
                Joint("body", -1, (0.0, 1.0, 0.0), (c(), c(), c())),
                Joint("tip", 0, (0.3, 0.4, 0.0), (c(), c(), c())),
            )
        )
        scene = Scene(rig, 1.0, 25.0, 24.0, Settings(root="free"))
    else:
        scene = _still_waving()
    w = scene_root_wrench(_thrown(scene, 1.0))
    assert len(w.times) > 20
    weight = w.weight
    assert np.abs(w.force).max() < 1e-9 * weight
    assert np.abs(w.torque).max() < 1e-9 * weight
    # the same body keyed with 0.8 g: exactly 0.2 m g of residual, upward, and still no torque
    w = scene_root_wrench(_thrown(scene, 0.8))
    np.testing.assert_allclose(
        w.force, np.tile([0.0, 0.2 * weight, 0.0], (len(w.times), 1)), atol=1e-9 * weight
    )
    assert np.abs(w.torque).max() < 1e-9 * weight


def test_standing_still_the_residual_is_the_weight() -> None:
    scene = _still_waving()
    w = scene_root_wrench(scene)
    mass = sum(1000.0 * 0.01 * float(np.linalg.norm(j.offset)) for j in scene.rig.joints if j.parent >= 0)
    assert w.mass == pytest.approx(mass, rel=1e-6)  # every bone of the figure, 10 cm x 10 cm of water
    np.testing.assert_allclose(w.force, np.tile([0.0, mass * G, 0.0], (len(w.times), 1)), rtol=1e-6)
    assert np.abs(w.torque).max() < 1e-9 * w.weight
    w = scene_root_wrench(_still_waving(gravity=(0.0, 0.0, -3.0)))
    np.testing.assert_allclose(w.force[0], [0.0, 0.0, 3.0 * mass], rtol=1e-6)


def _wild_figure() -> Scene:
    """The waving figure's own arm motion, with its root thrown, turning on three axes."""
    scene = _thrown(load_scene("builtin:waving"), 0.5)
    root = scene.rig.joints[0]
    turning = (
        _keys([1, 9, 25], [0.0, 0.4, -0.3]),
        _keys([1, 13, 25], [0.1, -0.5, 0.2]),
        _keys([1, 25], [0.0, 1.2]),
    )
    joints = (replace(root, channels=turning), *scene.rig.joints[1:])
    return replace(scene, rig=Rig(joints), settings=replace(scene.settings, root="free"))


def _fox_like() -> Scene:
    """A still, tilted root with one child, the hip, that travels and turns (as the Fox's b_Hip_01
    under b_Root_00), and a spine below it that translates in the hip's frame."""
    c = Channel
    frames = [1.0, 7.0, 15.0, 25.0]
    hip_t = (
        _keys(frames, [0.0, 0.1, 0.25, 0.3]),
        _keys(frames, [1.0, 1.08, 0.95, 1.0]),
        _keys(frames, [0.0, 0.02, -0.03, 0.0]),
    )
    hip_r = (
        _keys(frames, [0.0, 0.2, -0.1, 0.0]),
        _keys(frames, [0.0, 0.3, 0.5, 0.2]),
        _keys(frames, [0.1, -0.2, 0.0, 0.3]),
    )
    spine_t = (_keys(frames, [0.0, 0.05, 0.0, -0.04]), _keys(frames, [0.5, 0.55, 0.45, 0.5]), c(0.0))
    joints = (
        Joint("stand", -1, (0.0, 0.0, 0.0), (c(0.3), c(0.0), c(-0.2))),
        Joint("hip", 0, (0.0, 1.0, 0.0), hip_r, translation=hip_t),
        Joint(
            "spine", 1, (0.0, 0.5, 0.0), (_keys(frames, [0.0, 0.3, 0.1, -0.2]), c(), c()), translation=spine_t
        ),
        Joint("head", 2, (0.0, 0.3, 0.0), (c(), c(), c())),
        Joint("leg", 1, (0.2, -0.5, 0.0), (c(), _keys(frames, [0.0, 0.6, -0.4, 0.0]), c())),
        Joint("foot", 4, (0.0, -0.45, 0.1), (c(), c(), c())),
    )
    return Scene(Rig(joints), 1.0, 25.0, 24.0, Settings(root="free"))


@pytest.mark.parametrize("case", ["wild figure", "fox-like", "fox-like fixed", "skirt", "Fox walk"])
def test_the_residual_agrees_with_pinocchios_free_flyer_per_node(case: str) -> None:
    pytest.importorskip("pinocchio", reason="Pinocchio (test extra) is the independent reference")
    if case == "wild figure":
        scene = _wild_figure()
    elif case == "Fox walk":
        scene = load_scene(str(shared_file("gltf/Fox/glTF-Binary/Fox.glb")), "Walk")
        assert scene.settings.root == "free"
    elif case == "skirt":
        skirt = load_scene("builtin:skirt")
        scene = replace(skirt, settings=replace(skirt.settings, root="free"))
    else:
        scene = _fox_like()
        if case.endswith("fixed"):
            scene = replace(scene, settings=replace(scene.settings, root="fixed"))
    w = scene_root_wrench(scene)
    body = free_body(scene.rig)
    assert scene.rig.joints[body].name == {
        "wild figure": "root",
        "skirt": "hips",
        "Fox walk": "b_Hip_01",
    }.get(case, "hip")
    below = frozenset({scene.rig.index("spine")}) if case.startswith("fox") else frozenset()
    assert translating_joints(scene) == below | {body}  # the spine's translation is a degree of freedom
    ref = reference.PinocchioFreeFlyer(scene, body, below)
    torque, force, com = ref.wrench(w.times)
    assert w.mass == pytest.approx(ref.mass, rel=1e-12)
    scale = w.weight
    assert np.abs(force - w.force).max() < 1e-7 * scale
    assert np.abs(torque - w.torque).max() < 1e-7 * scale
    np.testing.assert_allclose(w.com, com, atol=1e-9)
    assert np.abs(w.force - [0.0, scale, 0.0]).max() > 0.05 * scale  # the motion is not standing still


def test_the_fixed_root_stays_at_its_offset_and_the_free_one_travels() -> None:
    pytest.importorskip("pinocchio", reason="Pinocchio (test extra) is the independent reference")
    scene = _wild_figure()
    fixed = replace(scene, settings=replace(scene.settings, root="fixed"))
    w = scene_root_wrench(fixed)
    ref = reference.PinocchioFreeFlyer(fixed, 0, frozenset(), held=True)
    torque, force, _ = ref.wrench(w.times)
    assert (
        np.abs(force - w.force).max() < 1e-7 * w.weight and np.abs(torque - w.torque).max() < 1e-7 * w.weight
    )
    assert np.abs(scene_root_wrench(scene).force - w.force).max() > 0.1 * w.weight


def test_the_residual_is_the_rate_of_mujocos_own_momenta() -> None:
    """[dL_G/dt ; m c'' - m g] from central differences of ``subtree_angmom`` and ``subtree_linvel``
    (MuJoCo's momenta at the keyed state a moment before and after each node), to 4 decimals."""
    scene = _fox_like()
    w = scene_root_wrench(scene)
    model = RootWrenchModel(scene, copies=1)
    m, d = model.model, model.data
    body = model.model.body(f"c0_{free_body(scene.rig)}").id
    h = 1e-3  # frames
    spf = scene.seconds_per_frame
    nodes = w.times[::7]

    def momenta(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q, qd, _ = model.state(t, *reference.motion(scene, t))
        lin, ang = np.empty((len(t), 3)), np.empty((len(t), 3))
        for s in range(len(t)):
            d.qpos[:], d.qvel[:] = q[s], qd[s]
            mujoco.mj_forward(m, d)
            mujoco.mj_subtreeVel(m, d)
            lin[s], ang[s] = d.subtree_linvel[body] * model.mass, d.subtree_angmom[body]
        return lin, ang

    lin_p, ang_p = momenta(nodes + h)
    lin_m, ang_m = momenta(nodes - h)
    force = (lin_p - lin_m) / (2 * h * spf) - model.mass * np.array(scene.settings.gravity)
    torque = (ang_p - ang_m) / (2 * h * spf)
    picked = np.searchsorted(w.times, nodes)
    np.testing.assert_allclose(force, w.force[picked], atol=1e-4)
    np.testing.assert_allclose(torque, w.torque[picked], atol=1e-4)


def test_the_lowest_joint_is_the_poses_lowest() -> None:
    """The flights' ground reads the lowest joint per node: the Fox-like figure's foot, a leaf (a joint
    without a body in MuJoCo's model), as the scene's own poses place it."""
    from optimo_rt.model.pose import pose_angles, world_matrices

    scene = _fox_like()
    w = scene_root_wrench(scene)
    t = w.times[::5]
    heights = world_matrices(scene, pose_angles(scene, t), t)[:, :, 1, 3]
    np.testing.assert_allclose(w.lowest[::5], heights.min(axis=1), atol=1e-9)
    assert np.any(heights.argmin(axis=1) == scene.rig.index("foot"))  # the leaf is lowest at times
