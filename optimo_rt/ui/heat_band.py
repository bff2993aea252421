"""The heat band's data: the weighted per-sample cost of the motion on screen, on one colour scale.

The band shows the weighted torque cost per sample, w(t) |tau(t)|^2 in N^2 m^2: an absolute quantity
(the optimizer's own densities are relative to the motion each run starts from, so they cannot be
compared across runs). The scale is fixed per document: the peak of that cost for its original
motion (the scene's stored ``original`` rig when it has one, else the motion as opened). A previewed
iterate, the adopted result and later hand edits are all drawn on that scale: cooler is cheaper.

Results are cached by what is on screen (the very scene object, or a run's iterate index) and the
weights; the MuJoCo model is reused while the rig stays the same. UI thread only; no imgui here.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.scene import Scene, Weights
from optimo_rt.solver.cost import Evaluation, Evaluator
from optimo_rt.solver.dynamics import Dynamics
from optimo_rt.solver.problem import Problem, build_problem


@dataclass
class HeatBand:
    """Per-sample cost of the scene on screen, for the band over the curve editor."""

    times: FloatArray
    cost: FloatArray  # weighted per-sample torque cost w(t) |tau|^2, N^2 m^2
    weight: FloatArray  # w(t)
    scale: float  # the document's fixed colour scale: its original motion's peak cost density
    joint_torque: FloatArray  # (N, J) each joint's torque relative to its own peak (the viewport's tint)


def weighted_cost(result: Evaluation) -> FloatArray:
    """w(t) |tau(t)|^2 at the display samples (each its cell's mean over the quadrature's nodes),
    N^2 m^2: the torque cost as the animator weighted it."""
    return np.asarray(result.quadrature.display(result.weight * result.sample_cost))


def original_motion(scene: Scene) -> Scene:
    """The motion before any optimization: the scene's stored original rig, else the scene itself."""
    return scene if scene.original is None else replace(scene, rig=scene.original)


class HeatBandCache:
    """One owner for the band: its fixed scale, the last band and the evaluators that made it."""

    def __init__(self, document: Scene) -> None:
        self._dynamics: Dynamics | None = None  # the last physics model, kept across documents
        self._evaluators: dict[int, tuple[Problem, Evaluator]] = {}  # by problem, held with it
        self.reset(document)

    def reset(self, document: Scene) -> None:
        """A new document (opened or recovered): a new scale, nothing cached."""
        self._origin = document
        self._scale: float | None = None
        self._key: tuple[object, object, Weights] | None = None
        self._band: HeatBand | None = None
        self._evaluators.clear()

    @property
    def scale(self) -> float:
        if self._scale is None:
            problem = build_problem(original_motion(self._origin))
            peak = 0.0
            if problem.scene.key_count():  # held keys (broken tangents) leave n at 0: still a torque
                result = self._evaluator(problem, self._origin.settings.weights).evaluate(problem.x0)
                peak = float(weighted_cost(result).max())
            self._scale = peak if peak > 0 else 1.0
        return self._scale

    def band(
        self, scene: Scene, weights: Weights, iterate: tuple[object, int, Problem, FloatArray] | None = None
    ) -> HeatBand | None:
        """The band of ``scene`` under ``weights``; ``iterate`` = (run, index, problem, x) when the scene
        is a run's iterate (cached by run and index, evaluated from its parameters)."""
        what: object = scene if iterate is None else iterate[0]
        index: object = None if iterate is None else iterate[1]
        k = self._key
        if k is not None and k[0] is what and k[1] == index and k[2] == weights:
            return self._band
        if iterate is not None:
            problem, x = iterate[2], iterate[3]
        else:
            problem = build_problem(scene)
            x = problem.x0
        if problem.scene.key_count() == 0:
            return None
        result = self._evaluator(problem, weights).evaluate(x)
        self._band = self._make(result)
        self._key = (what, index, weights)
        return self._band

    def last(self) -> HeatBand | None:
        """The band drawn last (kept while a drag is in progress)."""
        return self._band

    def _make(self, result: Evaluation) -> HeatBand:
        shown = result.display()
        return HeatBand(
            shown.times, weighted_cost(result), shown.weight, self.scale, shown.relative_joint_torque()
        )

    def _evaluator(self, problem: Problem, weights: Weights) -> Evaluator:
        """An evaluator of ``problem``, reusing a MuJoCo model built for the same rig and samples."""
        held = self._evaluators.get(id(problem))
        if held is not None and held[0] is problem:
            held[1].set_weights(weights)
            return held[1]
        dynamics = self._dynamics
        if dynamics is not None and not dynamics.compatible(problem.scene):
            dynamics = None
        ev = Evaluator(problem, weights, dynamics=dynamics)
        self._dynamics = ev.dynamics
        if len(self._evaluators) >= 4:  # hand edits make a new problem each: keep only the latest few
            self._evaluators.clear()
        self._evaluators[id(problem)] = (problem, ev)
        return ev
