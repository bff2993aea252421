"""The editor's run of a clip too long for its free root's physics holds the root for the run (as
``optimize`` does, tests/test_cli.py) and says so on the panel's algorithm line; the iterates go onto the
document's scene, which keeps its free root and its translations."""

from __future__ import annotations

import time

import numpy as np
import pytest

from optimo_rt.io.scenes import load_scene
from optimo_rt.solver import free_cost
from optimo_rt.solver.session import SolverOptions
from optimo_rt.ui.run_view import OptimizerRun


def test_an_editor_run_holds_a_free_root_whose_physics_would_take_minutes(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    jump = load_scene("builtin:jump")
    passes, _, _ = free_cost.derivative_passes(free_cost.build_problem(jump))
    monkeypatch.setattr(free_cost, "MAX_DERIVATIVE_PASSES", passes - 1)  # the jump is now "too long"
    run = OptimizerRun(jump, SolverOptions(algorithm="lm", max_evaluations=3), worker="thread")
    try:
        give_up = time.monotonic() + 120  # a guard against a hung test, not a measurement
        while run.best() is None and not run.error and time.monotonic() < give_up:
            time.sleep(0.02)
        assert not run.error, run.error
        assert run.problem is not None and run.problem.scene.settings.root == "fixed"
        assert "root free, held for this run" in run.algorithm_note
        shown = run.scene_of()
        assert shown.settings.root == "free"  # the document's setting stays
        for ref in jump.translation_refs():
            assert np.array_equal(shown.channel(ref).keys, jump.channel(ref).keys)
    finally:
        run.close()
