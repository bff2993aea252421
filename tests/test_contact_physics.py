"""A free root's physics in the cost (issue 19, items 3-4): contact forces, residual, derivatives.

Expectations come from elsewhere: hand computations (a figure standing still, its centre of mass
outside its support, a push beyond the friction cone, free fall with g and with 0.8 g), scipy's
Lawson-Hanson ``nnls`` per node for the batched contact solve, central differences of the cost for
its gradient, and the root wrench model (checked against Pinocchio's free flyer in
tests/test_root_wrench.py) for the rows the cost reads.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import nnls

from optimo_rt.io.scenes import load_scene
from optimo_rt.model.contacts import ContactInterval, ContactPoint, Contacts
from optimo_rt.model.curves import Channel, auto_tangents
from optimo_rt.model.rig import Rig, forward_kinematics, free_body
from optimo_rt.model.scene import Scene, translating_joints
from optimo_rt.solver.contact_forces import (
    REGULARIZATION,
    pyramid_edges,
    solve_contact_forces,
    wrench_columns,
)
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.free_physics import ContactPoints
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.root_wrench import RootWrenchModel, scene_root_wrench
from tests.test_root_wrench import _still_waving, _thrown

UP = np.array([0.0, 1.0, 0.0])
ANKLES = (12, 16)  # the waving figure's left and right ankles


def _foot_corners(scene: Scene) -> tuple[list[int], list[tuple[float, float, float]]]:
    """Four points under each ankle of the waving figure, on the ground (y = 0), its foot's corners."""
    corners = [(sx, -0.05, sz) for sx in (-0.04, 0.04) for sz in (-0.03, 0.12)]
    return [ANKLES[0]] * 4 + [ANKLES[1]] * 4, corners * 2


def _with_contacts(scene: Scene, joints: list[int], offsets: list[tuple[float, float, float]]) -> Scene:
    points = tuple(
        ContactPoint(f"p{k}", scene.rig.joints[j].name, o)
        for k, (j, o) in enumerate(zip(joints, offsets, strict=True))
    )
    whole = (ContactInterval(scene.min_frame, scene.max_frame),)
    contacts = Contacts(points, tuple(whole for _ in points))
    return replace(scene, settings=replace(scene.settings, contacts=contacts))


def _residual(e_physics: object, ev: Evaluator) -> np.ndarray:
    assert ev.free is not None
    rows = e_physics.rows  # type: ignore[attr-defined]
    return np.asarray(rows[:, ev.free.physics.groups["residual"]])


# -- the batched contact solve ---------------------------------------------------------------------


@pytest.mark.parametrize("spread", [0.05, 0.4])
def test_the_batched_contact_solve_is_scipys_nnls_node_by_node(spread: float) -> None:
    rng = np.random.default_rng(7)
    n, k = 400, 6
    edges = pyramid_edges(UP, 0.8)
    points = rng.normal(size=(n, k, 3)) * 0.2
    points[:, :, 1] = -0.5
    a = wrench_columns(points, np.zeros((n, 3)), edges, 1.0)
    w = rng.normal(size=(n, 6)) * spread
    w[:, 4] += 1.0  # roughly the weight, as standing
    usable = np.repeat(rng.random((n, k)) < 0.7, len(edges), axis=1)
    b, _ = solve_contact_forces(a, w, usable)
    assert np.all(b >= 0.0) and np.all(b[~usable] == 0.0)
    root = np.sqrt(REGULARIZATION)
    for i in range(n):
        cols = np.flatnonzero(usable[i])
        if not len(cols):
            continue
        stacked = np.concatenate([a[i][:, cols], root * np.eye(len(cols))])
        ref = nnls(stacked, np.concatenate([w[i], np.zeros(len(cols))]), maxiter=5000)[0]
        np.testing.assert_allclose(b[i, cols], ref, atol=1e-7)


def test_a_push_beyond_the_friction_cone_returns_the_excess() -> None:
    """One point at the centre of mass (no lever), pushed sideways by 1.5 times the weight while
    the weight presses it down: the friction cone (0.8) holds the force's projection on its edge,
    the rest, (1.5 - 0.8) / sqrt(1 + 0.8^2) of the weight across the edge, comes back."""
    mu = 0.8
    edges = pyramid_edges(UP, mu)
    a = wrench_columns(np.zeros((1, 1, 3)), np.zeros((1, 3)), edges, 1.0)
    w = np.array([[0.0, 0.0, 0.0, 1.5, 1.0, 0.0]])  # tangent_axes(UP)[0] is world x: an edge's plane
    b, _ = solve_contact_forces(a, w, np.ones((1, 8), dtype=bool))
    residual = w[0] - a[0] @ b[0]
    edge = np.array([mu, 1.0]) / np.hypot(mu, 1.0)
    force = np.array([1.5, 1.0])
    expected = force - (force @ edge) * edge
    np.testing.assert_allclose(residual[3:5], expected, atol=1e-5)
    assert np.linalg.norm(expected) == pytest.approx((1.5 - mu) / np.hypot(mu, 1.0))
    np.testing.assert_allclose(residual[[0, 1, 2, 5]], 0.0, atol=1e-9)
    # inside the cone nothing is left
    b, _ = solve_contact_forces(a, np.array([[0.0, 0.0, 0.0, 0.5, 1.0, 0.0]]), np.ones((1, 8), dtype=bool))
    np.testing.assert_allclose(a[0] @ b[0], [0.0, 0.0, 0.0, 0.5, 1.0, 0.0], atol=1e-5)


# -- through the cost --------------------------------------------------------------------------------


def test_standing_still_over_the_feet_no_residual_and_the_forces_carry_the_weight() -> None:
    scene = _still_waving()
    scene = _with_contacts(scene, *_foot_corners(scene))
    p = build_problem(scene)
    ev = Evaluator(p)
    e = ev.evaluate(p.x0)
    assert e.physics is not None and ev.free is not None
    weight = ev.free.physics.weight
    mass = sum(1000.0 * 0.01 * float(np.linalg.norm(j.offset)) for j in scene.rig.joints if j.parent >= 0)
    assert weight == pytest.approx(mass * 9.81, rel=1e-9)
    np.testing.assert_allclose(_residual(e.physics, ev), 0.0, atol=1e-5)
    total = e.physics.forces.sum(axis=1)
    np.testing.assert_allclose(total, np.tile([0.0, weight, 0.0], (len(total), 1)), atol=1e-4 * weight)
    assert e.terms["sliding"] < 1e-20 and e.terms["ground"] < 1e-20  # still, on the ground (rounding)


def test_the_centre_of_mass_outside_the_support_returns_its_moment() -> None:
    """Two points D = 0.3 m in front of the standing figure's centre of mass (x), H below it, 0.1 m
    to either side: with lever delta = D / h and eta = H / h (h: the character's height, the moment's
    unit), the least squares over the pair's vertical Y and sideways X forces (units of the weight)
    of (delta Y + eta X)^2 + (Y - 1)^2 + X^2 (the pair's moment about z is delta Y + eta X) gives
    Y = 1 / (1 + delta^2 / (1 + eta^2)), X = -eta delta Y / (1 + eta^2), and a residual moment
    -(delta Y + eta X) = -delta Y / (1 + eta^2) about z."""
    scene = _still_waving()
    com = scene_root_wrench(scene).com[0]
    rig = scene.rig
    angles = np.array([[[c.evaluate(np.array([1.0]))[0][0] for c in j.channels] for j in rig.joints]])
    rot, pos = forward_kinematics(rig, angles)
    d, side = 0.3, 0.1
    joints, offsets = [], []
    for z in (-side, side):
        target = np.array([com[0] + d, 0.0, com[2] + z])
        j = ANKLES[0]
        local = rot[0, j].T @ (target - pos[0, j])
        joints.append(j)
        offsets.append((float(local[0]), float(local[1]), float(local[2])))
    scene = _with_contacts(scene, joints, offsets)
    p = build_problem(scene)
    ev = Evaluator(p)
    e = ev.evaluate(p.x0)
    assert e.physics is not None and ev.free is not None
    h = ev.free.physics.height
    delta, eta = d / h, com[1] / h
    y = 1.0 / (1.0 + delta * delta / (1.0 + eta * eta))
    x = -eta * delta * y / (1.0 + eta * eta)
    # residual = what the world must apply less what the pair does: [0 ; 0, 1, 0] - [moment ; X, Y, 0]
    expected = [0.0, 0.0, -delta * y / (1.0 + eta * eta), -x, 1.0 - y, 0.0]
    residual = _residual(e.physics, ev)
    np.testing.assert_allclose(residual, np.tile(expected, (len(residual), 1)), atol=1e-5)
    assert abs(expected[2]) > 0.05  # a real moment, not a rounding


@pytest.mark.parametrize("fraction", [1.0, 0.8])
def test_free_fall_in_the_cost_zero_with_g_and_a_fifth_of_the_weight_with_0_8_g(fraction: float) -> None:
    scene = _thrown(_still_waving(), fraction)
    p = build_problem(scene)
    assert any(r.kind == "translation" for r in p.refs)  # the root's curves are parameters
    ev = Evaluator(p)
    e = ev.evaluate(p.x0)
    assert e.physics is not None
    residual = _residual(e.physics, ev)
    expected = np.zeros(6)
    expected[4] = 1.0 - fraction  # 0.2 m g up with 0.8 g: in units of the weight
    np.testing.assert_allclose(residual, np.tile(expected, (len(residual), 1)), atol=1e-9)
    # node by node the rows are the root wrench model's (Pinocchio's, tests/test_root_wrench.py)
    motion = ev.motion(p.x0)
    w = RootWrenchModel(scene).evaluate(ev.times, motion.angles, motion.velocities, motion.accelerations)
    assert ev.free is not None
    np.testing.assert_allclose(residual[:, 3:] * ev.free.physics.weight, w.force, atol=1e-9 * w.weight)


def _bobbing(contacts: bool) -> tuple[Evaluator, np.ndarray]:
    scene = load_scene("builtin:waving")
    rig = scene.rig
    root = rig.joints[0]
    frames = np.linspace(scene.min_frame, scene.max_frame, 5)
    y = Channel(0.0, auto_tangents(frames, 1.0 + 0.03 * np.sin(frames), "spline"))
    x = Channel(0.0, auto_tangents(frames, 0.02 * np.cos(frames), "spline"))
    moved = replace(root, translation=(x, y, Channel(0.0)))
    scene = replace(scene, rig=Rig((moved, *rig.joints[1:])), settings=replace(scene.settings, root="free"))
    scene = replace(scene, max_frame=24.0)
    if contacts:
        scene = _with_contacts(scene, *_foot_corners(scene))
    p = build_problem(scene)
    rng = np.random.default_rng(1)
    x1 = np.clip(p.x0 + 0.3 * rng.uniform(-1, 1, p.n) * p.scale, p.lower, p.upper)
    return Evaluator(p), x1


@pytest.mark.parametrize("contacts", [True, False])
def test_the_gradient_is_the_costs_central_differences(contacts: bool) -> None:
    ev, x = _bobbing(contacts)
    p = ev.problem
    total, _, grad = ev.gradient(x)
    assert total == pytest.approx(ev.total(x)[0], rel=1e-12)
    channel = np.searchsorted(p.key_offset, p.rows, side="right") - 1
    translations = [i for i in range(p.n) if p.refs[channel[i]].kind == "translation"]
    assert translations  # the root's translation channels are among the parameters
    picked = sorted(
        set(translations[:4]) | set(np.random.default_rng(3).choice(p.n, 8, replace=False).tolist())
    )
    scale = float(np.abs(grad).max())
    for i in picked:
        h = 1e-6 * p.scale[i]
        up, down = x.copy(), x.copy()
        up[i] += h
        down[i] -= h
        fd = (ev.total(up)[0] - ev.total(down)[0]) / (2.0 * h)
        assert grad[i] == pytest.approx(fd, rel=2e-3, abs=2e-4 * scale), (i, p.owner[i])
    # the Gauss-Newton model carries the same rows: its gradient is the same
    gn_total, _, gn_grad, hess = ev.gauss_newton(x)
    assert gn_total == pytest.approx(total, rel=1e-12)
    np.testing.assert_allclose(gn_grad, grad, atol=1e-9 * scale)
    assert np.all(np.linalg.eigvalsh(hess) > -1e-9 * np.abs(hess).max())


def test_the_residuals_kernels_lower_its_weight_where_a_cheat_is_allowed() -> None:
    from optimo_rt.model.scene import Kernel, PhysicsWeights

    scene = _thrown(_still_waving(), 0.8)  # a residual of 0.2 of the weight at every node
    p = build_problem(scene)
    whole = Evaluator(p).evaluate(p.x0).terms["residual"]
    allowed = replace(scene.settings, physics=PhysicsWeights(residual_kernels=(Kernel(13.0, 3.0),)))
    p2 = build_problem(replace(scene, settings=allowed))
    ev = Evaluator(p2)
    e = ev.evaluate(p2.x0)
    w = np.maximum(1.0 - np.exp(-((ev.times - 13.0) ** 2) / 18.0), 0.0)
    assert whole == pytest.approx(1.0)
    assert e.terms["residual"] == pytest.approx(float(np.dot(ev.dt, w)) / float(ev.dt.sum()), rel=1e-9)


def test_a_contact_point_below_the_ground_and_one_sliding_count() -> None:
    scene = _still_waving()
    joints, offsets = _foot_corners(scene)
    offsets = [(o[0], o[1] - 0.02, o[2]) for o in offsets]  # 2 cm into the ground
    scene = _with_contacts(scene, joints, offsets)
    p = build_problem(scene)
    ev = Evaluator(p)
    e = ev.evaluate(p.x0)
    assert e.physics is not None and ev.free is not None
    rows = e.physics.rows[:, ev.free.physics.groups["ground"]]
    np.testing.assert_allclose(rows, -0.02 / ev.free.physics.height, rtol=1e-9)
    # a point carried by the root's travel slides at the root's speed while its contact holds
    ev2, _ = _bobbing(True)
    e2 = ev2.evaluate(ev2.problem.x0)
    assert e2.terms["sliding"] == pytest.approx(1.0)  # normalized by its own original value
    assert ev2.free is not None and ev2.free.norms["sliding"] > float(ev2.dt.sum()) * 1e-4


def test_contact_points_of_arrays_are_active_inside_their_intervals() -> None:
    c = ContactPoints.scheduled(
        [1, 2], [(0, 0, 0), (0, 0, 0)], [[(2.0, 4.0)], []], np.array([1.0, 2.0, 3.0, 5.0])
    )
    np.testing.assert_array_equal(c.active, [[False, False], [True, False], [True, False], [False, False]])


@pytest.mark.parametrize("case", ["wild figure", "fox-like"])
def test_free_torques_are_pinocchios_free_flyer_joint_torques(case: str) -> None:
    """Without contacts, the torque rows of a free root are the free-floating body's joint torques:
    Pinocchio's ``rnea`` on its free-flyer model of the same box bones (tests/reference.py, its own
    sampling of the curves), the spine's translation a degree of freedom in both."""
    pytest.importorskip("pinocchio", reason="Pinocchio (test extra) is the independent reference")
    from tests import reference
    from tests.test_root_wrench import _fox_like, _wild_figure

    scene = _wild_figure() if case == "wild figure" else _fox_like()
    p = build_problem(scene)
    ev = Evaluator(p)
    e = ev.evaluate(p.x0)
    body = free_body(scene.rig)
    slides = translating_joints(scene) - {body}
    ref = reference.PinocchioFreeFlyer(scene, body, slides)
    pick = np.random.default_rng(5).choice(len(ev.times), size=30, replace=False)
    expected = ref.joint_torques(ev.times[pick])
    ours = np.array([[e.joint_torque[s, i, a] for _, _, i, a in ref.revolute] for s in pick])
    scale = float(np.abs(expected).max())
    assert scale > 1.0
    np.testing.assert_allclose(ours, expected, atol=1e-7 * scale)
