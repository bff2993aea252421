from __future__ import annotations

import threading
import time
from dataclasses import replace

import numpy as np
import pytest

from optimo_rt.errors import SolverError
from optimo_rt.model.builtin import conductor, fox_tail, waving
from optimo_rt.model.scene import Kernel, Weights
from optimo_rt.solver import cost
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.history import Iterate, IterateHistory
from optimo_rt.solver.nlopt_c import Tolerances, minimize
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.session import SolverOptions, ThreadSession
from tests.conftest import paper_world


def _rms_change(problem, x, owner: str) -> float:  # type: ignore[no-untyped-def]
    u = problem.to_unit(x)[np.array(problem.owner) == owner]
    return float(np.sqrt(np.mean(u * u)))


@pytest.fixture(scope="module")
def waving_runs() -> dict[str, object]:
    """The paper's waving scenario: naive, elbow-regularized, with a kernel (run once for several tests)."""
    p = build_problem(paper_world(waving()))
    out: dict[str, object] = {"problem": p}
    for name, w in {
        "naive": Weights(0.0),
        "elbow": Weights(0.0, {"left_elbow": 10.0}),
        "kernel": Weights(0.0, {}, (Kernel(18.0, 3.0),)),
    }.items():
        s = ThreadSession(p, w, SolverOptions(max_evaluations=2500))
        s.start()
        out[name] = s.wait()
    return out


def _checked_torque(p, x) -> float:  # type: ignore[no-untyped-def]
    """The torque term at twice the quadrature's nodes (the result check's density)."""
    return Evaluator(p, Weights(0.0), refine=2).total(x)[1][0]


def test_naive_optimization_lowers_torque_and_bends_the_elbow(waving_runs) -> None:  # type: ignore[no-untyped-def]
    p, naive = waving_runs["problem"], waving_runs["naive"]
    assert naive.improved and naive.checked_cost is not None
    assert naive.check_relative_error < 0.02
    assert _checked_torque(p, naive.x) < 0.4  # the torque integral down by more than 60 %
    assert _rms_change(p, naive.x, "left_elbow") > 0.3  # in units of the handles' natural scale


def test_elbow_regularization_keeps_the_elbow(waving_runs) -> None:  # type: ignore[no-untyped-def]
    p, naive, elbow = waving_runs["problem"], waving_runs["naive"], waving_runs["elbow"]
    assert _rms_change(p, elbow.x, "left_elbow") < 0.3 * _rms_change(p, naive.x, "left_elbow")
    assert _checked_torque(p, elbow.x) < 0.6  # the rest still improves
    assert _rms_change(p, elbow.x, "spine") > 0.3


def test_kernel_leaves_larger_torques_in_its_window(waving_runs) -> None:  # type: ignore[no-untyped-def]
    p, naive, kernel = waving_runs["problem"], waving_runs["naive"], waving_runs["kernel"]
    ev = Evaluator(p, refine=2)
    a, b = ev.evaluate(naive.x), ev.evaluate(kernel.x)
    window = (a.times >= 15) & (a.times <= 21)
    inside = [float(np.dot(e.dt[window], e.sample_cost[window])) for e in (a, b)]
    assert inside[1] > 1.3 * inside[0]


def _lag(scene, parent: int, child: int) -> float:  # type: ignore[no-untyped-def]
    """Frames by which joint ``child``'s rot_y velocity follows ``parent``'s: the peak of their
    cross-correlation (sampled every 0.05 frame, lags within +-12 frames)."""
    step = 0.05
    t = np.arange(scene.min_frame, scene.max_frame, step)
    a = scene.rig.joints[child].channels[1].evaluate(t)[1]
    b = scene.rig.joints[parent].channels[1].evaluate(t)[1]
    cc = np.correlate(a - a.mean(), b - b.mean(), mode="full")
    lags = (np.arange(len(cc)) - (len(t) - 1)) * step
    near = np.abs(lags) <= 12.0
    return float(lags[near][np.argmax(cc[near])])


@pytest.mark.parametrize("world", ["naive", "defaults"])
def test_fox_tail_follows_through_under_optimos_physics(world: str) -> None:
    """Without gravity (OptiMo's physics) optimizing delays the tail's middle joint behind its root: the
    paper's follow-through, in its naive setting and still with the defaults (regularization 0.1, joint
    limits and keyed extents; measured 0.75 -> 8.05 frames naive, -> 7.25 with the defaults)."""
    scene = paper_world(fox_tail()) if world == "naive" else fox_tail()
    scene = replace(scene, settings=replace(scene.settings, gravity=(0.0, 0.0, 0.0)))
    p = build_problem(scene)
    s = ThreadSession(p, options=SolverOptions(max_evaluations=3000))
    s.start()
    r = s.wait()
    assert r.improved and r.check_relative_error is not None and r.check_relative_error < 0.02
    before = _lag(scene, 0, 1)
    after = _lag(p.apply(r.x), 0, 1)
    assert after >= before + (3.0 if world == "naive" else 2.0)


def test_keys_never_move(waving_runs) -> None:  # type: ignore[no-untyped-def]
    p, naive = waving_runs["problem"], waving_runs["naive"]
    out = p.apply(naive.x)
    changed = 0
    for ref in p.refs:
        before, after = p.scene.channel(ref).keys, out.channel(ref).keys
        assert np.array_equal(before[:, :2], after[:, :2])  # t and v bit-identical
        assert before[:, :2].tobytes() == after[:, :2].tobytes()
        changed += int(np.any(before[:, 2:] != after[:, 2:]))
    assert changed == len(p.refs)
    # and tangents inside the bounds that keep every curve a function of time
    assert np.all(naive.x >= p.lower) and np.all(naive.x <= p.upper)


def _generation(history: IterateHistory, generation: int, best_only: bool = False) -> list[Iterate]:
    its = [history.get(int(i)) for i in history.indices(best_only=best_only)]
    return [it for it in its if it.generation == generation]


def _wait_for(cond, timeout: float = 60.0) -> None:  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            raise AssertionError("condition not reached")
        time.sleep(0.002)


def test_stop_from_another_thread_ends_within_one_evaluation() -> None:
    p = build_problem(waving())
    for stop_after in (1, 40, 400):
        s = ThreadSession(p)
        s.start()
        _wait_for(lambda s=s, k=stop_after: s.status().evaluations >= k)
        at_stop: list[int] = []

        def stop(s: ThreadSession = s, at_stop: list[int] = at_stop) -> None:
            s.stop()
            at_stop.append(s.status().evaluations)

        stopper = threading.Thread(target=stop)
        stopper.start()
        result = s.wait()
        stopper.join()
        assert result.stopped_reason == "stopped"
        assert s.status().evaluations <= at_stop[0] + 1  # at most the evaluation in flight
        best = min(s.history.get(int(i)).total for i in s.history.indices(best_only=False))
        assert result.total == best  # the best so far is kept
        adopted = s.adopt()  # the scene with the best tangents
        np.testing.assert_array_equal(build_problem(adopted).x0, result.x)


def test_weights_changed_mid_run_continue_from_the_best() -> None:
    p = build_problem(waving())
    s = ThreadSession(p, Weights(), SolverOptions(max_evaluations=600))
    s.start()
    _wait_for(lambda: s.status().evaluations >= 300)
    best_before = s.status()
    s.set_weights(Weights(2.0))
    result = s.wait()
    st = s.status()
    assert st.generation == 1 and st.weights == Weights(2.0)
    first_new = _generation(s.history, 1)[0]
    assert best_before.best_index > 0
    # the new generation starts at the best x of the old one (progress kept)...
    assert first_new.x.tolist() != p.x0.tolist()
    old_best_x = _generation(s.history, 0, best_only=True)[-1].x
    np.testing.assert_array_equal(first_new.x, old_best_x)
    # ... and is costed with the new weights
    assert first_new.total == pytest.approx(Evaluator(p, Weights(2.0)).total(old_best_x)[0])
    assert result.total <= first_new.total


def test_restart_and_reweight_after_the_end() -> None:
    p = build_problem(fox_tail())
    s = ThreadSession(p, Weights(), SolverOptions(max_evaluations=150))
    s.start()
    first = s.wait()
    s.set_weights(Weights(1.0))  # a finished session re-optimizes from its best
    second = s.wait()
    assert s.status().generation == 1
    assert second.evaluations > first.evaluations
    s.restart()
    s.wait()
    np.testing.assert_array_equal(_generation(s.history, 2)[0].x, p.x0)  # restart: from the original motion


def test_worker_error_comes_back_as_an_error(monkeypatch: pytest.MonkeyPatch) -> None:
    p = build_problem(fox_tail())
    s = ThreadSession(p)
    calls = {"n": 0}
    real = cost.Evaluator.total

    def failing(self, x):  # type: ignore[no-untyped-def]
        calls["n"] += 1
        if calls["n"] > 20:
            raise FloatingPointError("torque blew up")
        return real(self, x)

    monkeypatch.setattr(cost.Evaluator, "total", failing)
    s.start()
    with pytest.raises(SolverError, match="torque blew up"):
        s.wait(timeout=60)
    assert s.status().state == "failed"
    assert s.adopt().rig == p.apply(s.history.best().x).rig  # type: ignore[union-attr]


def test_history_ring_keeps_original_and_bests() -> None:
    n = 4
    h = IterateHistory(n, budget_bytes=64 * IterateHistory.bytes_per_record(n))  # 48 probes, 16 bests
    assert h.capacity == 48
    for i in range(200):
        h.append(Iterate(i, np.full(n, float(i)), 100.0 - i * (i % 10 == 0), (0.0, 0.0, 0.0), i % 10 == 0, 0))
    assert len(h) == 200
    assert h.get(0).index == 0 and h.original is not None
    assert h.get(199).x[0] == 199.0
    with pytest.raises(KeyError):
        h.get(5)
    assert h.get(150).is_best  # evicted from the probe ring (152..199 remain), kept among the bests
    with pytest.raises(KeyError):
        h.get(10)  # evicted from both rings (16 bests: 40..190)
    best = h.indices(best_only=True)
    assert best[0] == 0 and list(best[-3:]) == [170, 180, 190]
    probes = h.indices(best_only=False)
    assert probes[0] == 0 and probes[-1] == 199 and len(probes) == 49


def test_ctypes_bobyqa_finds_a_bounded_minimum() -> None:
    target = np.array([0.3, -0.2, 5.0])
    seen = []

    def f(x: np.ndarray, grad: np.ndarray | None) -> float:
        seen.append(x.copy())
        return float(np.sum((x - target) ** 2))

    lo, hi = np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0])
    result, raised = minimize("bobyqa", f, np.zeros(3), lo, hi, 0.2, Tolerances(1e-12, 0, 1e-10, 2000))
    assert raised is None and result in ("ftol_reached", "xtol_reached", "success", "roundoff_limited")
    best = min(seen, key=lambda x: float(np.sum((x - target) ** 2)))
    np.testing.assert_allclose(best, [0.3, -0.2, 1.0], atol=1e-5)
    assert all(np.all(x >= lo) and np.all(x <= hi) for x in seen)


def test_process_worker_gives_the_thread_workers_result() -> None:
    from optimo_rt.solver.process import ProcessSession

    p = build_problem(fox_tail())
    thread = ThreadSession(p)
    thread.start()
    expected = thread.wait()
    proc = ProcessSession(p)
    try:
        proc.start()
        result = proc.wait(timeout=120)
        assert result.evaluations == expected.evaluations and result.total == expected.total
        np.testing.assert_array_equal(result.x, expected.x)
        assert len(proc.history) == result.evaluations  # every iterate crossed the pipe
        assert proc.history.get(0).total == pytest.approx(1.0)
        assert proc.term_names == thread.term_names
    finally:
        proc.close()


def test_process_worker_stops_and_reports_failures() -> None:
    from dataclasses import replace as _replace

    from optimo_rt.model.terms import TermSpec
    from optimo_rt.solver.process import ProcessSession

    proc = ProcessSession(build_problem(waving()))
    try:
        proc.start()
        _wait_for(lambda: proc.status().evaluations >= 50, timeout=120)
        proc.stop()
        result = proc.wait(timeout=60)
        assert result.stopped_reason == "stopped" and result.total < 1.0
    finally:
        proc.close()
    scene = waving()
    scene = _replace(
        scene, settings=_replace(scene.settings, terms=(TermSpec("plugin", 1.0, name="absent"),))
    )
    bad = ProcessSession(build_problem(scene))  # the child has no such plugin: its evaluator cannot be built
    try:
        bad.start()
        with pytest.raises(SolverError, match="absent"):
            bad.wait(timeout=120)
        assert bad.status().state == "failed"
    finally:
        bad.close()


def test_process_worker_loads_the_plugins_it_is_given(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from dataclasses import replace as _replace

    from optimo_rt.model.terms import TermSpec
    from optimo_rt.plugins import load_plugin
    from optimo_rt.solver.process import ProcessSession

    plugin = tmp_path / "bent.py"
    plugin.write_text(
        "import numpy as np\nfrom optimo_rt.plugins import register_term\n"
        "register_term('bent', lambda ctx: np.maximum(ctx.angles[:, ctx.joint('left_elbow'), 2] - 0.5, 0.0) ** 2)\n"
    )
    load_plugin(plugin)
    scene = waving()
    scene = _replace(scene, settings=_replace(scene.settings, terms=(TermSpec("plugin", 5.0, name="bent"),)))
    proc = ProcessSession(
        build_problem(scene), options=SolverOptions(max_evaluations=150, plugins=(str(plugin),))
    )
    try:
        proc.start()
        result = proc.wait(timeout=120)
        original = proc.history.get(0)
        bent = proc.term_names.index("plugin(bent)")
        assert original.terms[bent] > 0  # the child ran the plugin
        assert result.total < original.total
    finally:
        proc.close()


def test_the_default_algorithm_is_the_fastest_that_takes_the_scene(monkeypatch: pytest.MonkeyPatch) -> None:
    from optimo_rt.solver import session

    assert session.default_algorithm(build_problem(waving()))[0] == "lm"
    algorithm, why = session.default_algorithm(build_problem(conductor()))
    assert algorithm == "bobyqa" and "IK handles" in why  # no Gauss-Newton model through the IK solve
    monkeypatch.setattr(session, "LM_DEFAULT_MAX_PARAMETERS", 20)  # waving's 66 parameters: a "long clip"
    algorithm, why = session.default_algorithm(build_problem(waving()))
    assert algorithm == "lbfgs" and "66 tangent parameters" in why
    monkeypatch.setattr(session, "BOBYQA_MAX_PARAMETERS", 20)
    assert session.default_algorithm(build_problem(conductor()))[0] == "lbfgs"
