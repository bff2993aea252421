from __future__ import annotations

import numpy as np
import pytest

from optimo_rt.model.builtin import conductor, fox_tail, waving
from optimo_rt.model.scene import Kernel, Weights
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.problem import build_problem


def test_terms_at_the_original_motion() -> None:
    for scene in (waving(), fox_tail(), conductor()):
        p = build_problem(scene)
        ev = Evaluator(p, Weights(1.0, {p.owner[0]: 5.0}))
        total, (torque, param, traj, limits) = ev.total(p.x0)
        assert torque == pytest.approx(1.0, abs=1e-6)
        assert param == 0.0
        assert limits == 0.0  # a keyed motion lies inside its limits (widened to it where it breaks one)
        assert traj == pytest.approx(0.0, abs=1e-12)
        assert total == pytest.approx(1.0, abs=1e-6)


def test_regularization_grows_quadratically_and_with_its_weight() -> None:
    p = build_problem(waving())
    rng = np.random.default_rng(0)
    direction = rng.normal(size=p.n) * 0.02
    ev = Evaluator(p, Weights(1.0))

    def terms(scale: float) -> tuple[float, ...]:
        return ev.total(p.from_unit(direction * scale))[1][:3]

    _, param1, traj1 = terms(1.0)
    _, param2, traj2 = terms(2.0)
    assert param1 > 0 and traj1 > 0
    assert param2 == pytest.approx(4.0 * param1, rel=1e-12)
    assert traj2 == pytest.approx(4.0 * traj1, rel=0.05)  # p(x) is nearly linear for small changes
    ev.set_weights(Weights(3.0))
    _, param3, traj3 = terms(1.0)
    assert param3 == pytest.approx(3.0 * param1, rel=1e-12)
    assert traj3 == pytest.approx(3.0 * traj1, rel=1e-12)


def test_per_joint_weight_raises_only_that_joints_dimensions() -> None:
    p = build_problem(waving())
    owners = np.array(p.owner)
    ev = Evaluator(p, Weights(0.0, {"left_elbow": 10.0}))
    u = np.zeros(p.n)
    u[owners == "spine"] = 0.1
    assert ev.total(p.from_unit(u))[1][1] == 0.0
    u[owners == "left_elbow"] = 0.1
    expected = 10.0 * 0.01 * np.count_nonzero(owners == "left_elbow") / p.n
    assert ev.total(p.from_unit(u))[1][1] == pytest.approx(expected)


def test_time_varying_weight() -> None:
    w = Weights(kernels=(Kernel(10.0, 2.0), Kernel(11.0, 1.0)))
    t = np.array([0.0, 10.0, 10.5, 30.0])
    k = np.exp(-((t - 10) ** 2) / 8) + np.exp(-((t - 11) ** 2) / 2)
    np.testing.assert_allclose(w.time_weight(t), np.maximum(1 - k, 0))
    assert w.time_weight(np.array([10.5]))[0] == 0.0  # two kernels overlap: clamped at 0
    assert Weights().time_weight(t).tolist() == [1.0, 1.0, 1.0, 1.0]


def test_kernel_removes_cost_where_it_sits() -> None:
    p = build_problem(waving())
    plain = Evaluator(p).evaluate(p.x0)
    weighted = Evaluator(p, Weights(kernels=(Kernel(18.0, 3.0),))).evaluate(p.x0)
    assert weighted.terms["torque"] < plain.terms["torque"]
    # the weight is Gaussian kernels at the nodes, computed by hand here
    by_hand = np.maximum(1.0 - np.exp(-((plain.times - 18.0) ** 2) / (2.0 * 3.0**2)), 0.0)
    np.testing.assert_allclose(weighted.weight, by_hand, rtol=1e-12)
    expected = np.dot(plain.dt * by_hand, plain.sample_cost)
    assert weighted.torque_integral == pytest.approx(expected)
    np.testing.assert_allclose(weighted.sample_cost, plain.sample_cost)  # per-sample cost is unweighted


def test_evaluation_keeps_per_sample_quantities() -> None:
    p = build_problem(waving())
    ev = Evaluator(p).evaluate(p.x0)
    n, j = len(ev.times), len(p.scene.rig.joints)
    assert ev.joint_torque.shape == (n, j, 3)
    assert ev.sample_cost.shape == (n,)
    np.testing.assert_allclose(ev.sample_cost, (ev.joint_torque**2).sum(axis=(1, 2)))
    hand = p.scene.rig.index("left_hand")
    assert np.all(ev.joint_torque[:, hand] == 0.0)  # a leaf carries no bone
    assert ev.torque_integral > 0


def test_scale_free_normalization() -> None:
    """The same motion in centimetres gives the same terms: the slider means the same trade-off."""
    from dataclasses import replace

    from optimo_rt.model.rig import Joint, Rig

    scene = fox_tail()
    rig_cm = Rig(
        tuple(Joint(j.name, j.parent, tuple(100 * o for o in j.offset), j.channels) for j in scene.rig.joints)
    )  # type: ignore[arg-type]
    scene_cm = replace(scene, rig=rig_cm, settings=replace(scene.settings, meters_per_unit=0.01))
    rng = np.random.default_rng(5)
    pm, pc = build_problem(scene), build_problem(scene_cm)
    u = rng.normal(size=pm.n) * 0.1
    tm = Evaluator(pm, Weights(1.0)).total(pm.from_unit(u))
    tc = Evaluator(pc, Weights(1.0)).total(pc.from_unit(u))
    np.testing.assert_allclose(tm[1], tc[1], rtol=1e-9)
