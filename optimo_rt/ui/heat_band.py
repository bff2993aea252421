"""The heat band's data: the weighted per-sample cost of the motion on screen, on one colour scale.

The band shows the weighted torque cost per sample, w(t) |tau(t)|^2 in N^2 m^2: an absolute quantity
(the optimizer's own densities are relative to the motion each run starts from, so they cannot be
compared across runs). The scale is fixed per document, set by its original motion (the scene's stored
``original`` rig when it has one, else the motion as opened): its deciles of the cost are evenly spaced
colours (its minimum at 10 %, its median at 55 %, its peak white), log-interpolated between them, and
the darkest tenth runs down to a tenth of its minimum; but the ramp is never steeper than
MAX_LEVEL_PER_DOUBLING (deciles closer than that are spread from the median outwards). A motion whose
torque rises and falls (the Fox's walk peaks at 4.6 times its minimum) still shows where it is
highest, one with a sharp peak keeps its quieter stretches visible, a near-uniform load reads
near-uniform (a tiny change of torque, as Reduce keys makes, no longer flips colours), and a cheaper
motion keeps its gradations below the original's. A previewed iterate, the adopted result
and later hand edits are all drawn on that scale: cooler is cheaper.

Results are cached by what is on screen (the very scene object, or a run's iterate index) and the
weights; the MuJoCo model is reused while the rig stays the same. While a run is followed, the band of
each new iterate is evaluated on a thread of its own (``wait=False``: the band on screen stays until
the new one is ready), so the UI thread never evaluates a large rig's motion (the Fox with every
joint: a fifth of a second) every time the curves catch up with the optimizer. The cache's methods
are the UI thread's; no imgui here.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from optimo_rt.model.curves import FloatArray
from optimo_rt.model.scene import Scene, Weights
from optimo_rt.solver import workers
from optimo_rt.solver.cost import Evaluation, Evaluator
from optimo_rt.solver.dynamics import Dynamics
from optimo_rt.solver.problem import Problem, build_problem
from optimo_rt.solver.session import lower_thread_priority, private_dynamics


@dataclass
class HeatBand:
    """Per-sample cost of the scene on screen, for the band over the curve editor."""

    times: FloatArray
    cost: FloatArray  # weighted per-sample torque cost w(t) |tau|^2, N^2 m^2
    weight: FloatArray  # w(t)
    scale: float  # the document's fixed colour scale: its original motion's peak cost density
    joint_torque: FloatArray  # (N, J) each joint's torque relative to its own peak (the viewport's tint)
    knots: FloatArray = field(default_factory=lambda: np.zeros(0))  # the scale's costs (see scale_knots)
    original: tuple[float, float, float] = (0.0, 0.0, 0.0)  # the original motion's min, median, peak cost
    total: float = float("nan")  # the motion's cost as the optimizer counts it (torque and cost terms)

    def levels(self) -> FloatArray:
        """Each sample's colour in [0, 1] on the document's scale."""
        return heat_levels(self.cost, self.knots if len(self.knots) else scale_knots(np.array([self.scale])))


KNOT_LEVELS = np.concatenate([[0.0], np.linspace(0.1, 1.0, 11)])  # colours of the knots below
MEDIAN_KNOT = 6  # KNOT_LEVELS[6] = 0.55: the original's median
MAX_DECADES = 4.0  # the scale spans at most this many decades below the original's peak
MAX_LEVEL_PER_DOUBLING = 0.45  # the ramp's steepest: a cost twice another is at most this much hotter


def scale_knots(original_cost: FloatArray) -> FloatArray:
    """The costs that get the colours KNOT_LEVELS: a tenth of the original's minimum, then its deciles
    (minimum, 10th, ..., 90th percentile, peak), increasing; where deciles lie closer together than
    MAX_LEVEL_PER_DOUBLING allows (a near-uniform load: the Fox's walk, minimum 1.27e4 and median
    1.28e4), the knots are spread from the median outwards until it holds, so a small change of torque
    is a small change of colour and a near-uniform motion reads near-uniform."""
    peak = max(float(np.max(original_cost)), 1e-300)
    floor = peak * 10.0**-MAX_DECADES
    deciles = np.percentile(original_cost, np.linspace(0.0, 100.0, 11))
    logs = np.log(np.maximum(np.concatenate([[deciles[0] / 10.0], deciles]), floor))
    widths = np.diff(KNOT_LEVELS) * np.log(2.0) / MAX_LEVEL_PER_DOUBLING  # each step's least log-span
    for k in range(MEDIAN_KNOT, len(logs) - 1):  # above the median: hotter knots pushed up
        logs[k + 1] = max(logs[k + 1], logs[k] + widths[k])
    for k in range(MEDIAN_KNOT, 0, -1):  # below it: cooler knots pushed down
        logs[k - 1] = min(logs[k - 1], logs[k] - widths[k - 1])
    knots = np.maximum(np.exp(logs), floor)
    # strictly increasing (equal deciles: a motion at rest part of the time), by a hair
    return np.asarray(np.maximum.accumulate(knots) * (1.0 + 1e-9 * np.arange(len(knots))))


def heat_levels(cost: FloatArray, knots: FloatArray) -> FloatArray:
    """Colours in [0, 1]: log(cost) interpolated between the knots' logs (clipped at both ends)."""
    tiny = float(knots[0])
    return np.asarray(np.interp(np.log(np.maximum(cost, tiny)), np.log(knots), KNOT_LEVELS))


def weighted_cost(result: Evaluation) -> FloatArray:
    """w(t) |tau(t)|^2 at the display samples (each its cell's mean over the quadrature's nodes),
    N^2 m^2: the torque cost as the animator weighted it."""
    return np.asarray(result.quadrature.display(result.weight * result.sample_cost))


def torque_cost(result: Evaluation) -> FloatArray:
    """|tau(t)|^2 at the display samples, unweighted (no kernel): what the colour scale is made of."""
    return np.asarray(result.quadrature.display(result.sample_cost))


def original_motion(scene: Scene) -> Scene:
    """The motion before any optimization: the scene's stored original rig, else the scene itself."""
    return scene if scene.original is None else replace(scene, rig=scene.original)


HEAT_NICE = 10  # the band's thread is as nice as the editor's solver worker
PREPARE_STAGES = ("building the problem", "preparing the physics", "evaluating the torques")


@dataclass(frozen=True)
class PreparedScale:
    """A document's original motion evaluated: the heat band's scale, and the band of the document as
    opened when it is its own original (no stored ``original`` rig). ``result`` None: no keys."""

    document: Scene
    problem: Problem
    evaluator: Evaluator | None
    result: Evaluation | None


def prepare_scale(
    document: Scene, dynamics: Dynamics | None = None, stage: Callable[[int], None] = lambda _: None
) -> PreparedScale:
    """Evaluate ``document``'s original motion (any thread: ``dynamics`` must be the caller's own, as
    :meth:`HeatBandCache.physics_copy` gives). ``stage(k)``: called as stage k of PREPARE_STAGES begins."""
    stage(0)
    problem = build_problem(original_motion(document))
    if not problem.scene.key_count():  # held keys (broken tangents) leave n at 0: still a torque
        return PreparedScale(document, problem, None, None)
    stage(1)
    if dynamics is not None and not dynamics.compatible(problem.scene):
        dynamics = None
    ev = Evaluator(problem, document.settings.weights, dynamics=dynamics)
    stage(2)
    return PreparedScale(document, problem, ev, ev.evaluate(problem.x0))


class HeatBandCache:
    """One owner for the band: its fixed scale, the last band and the evaluators that made it."""

    def __init__(self, document: Scene) -> None:
        self._dynamics: Dynamics | None = None  # the last physics model, kept across documents
        self._evaluators: dict[int, tuple[Problem, Evaluator]] = {}  # by problem, held with it
        self._lock = threading.RLock()  # held while an evaluator (and its MuJoCo data) is in use
        self._slot = threading.Lock()  # guards the wish and the result below (never held for long)
        self._wanted: tuple[tuple[object, object, Weights], Problem, FloatArray, Weights] | None = None
        self._ready: tuple[tuple[object, object, Weights], HeatBand] | None = None
        self._worker: threading.Thread | None = None
        self.reset(document)

    def reset(self, document: Scene, prepared: PreparedScale | None = None) -> None:
        """A new document (opened or recovered): a new scale, nothing cached; ``prepared``: its original
        motion already evaluated (:func:`prepare_scale`, on another thread)."""
        self._origin = document
        self._prepared = prepared if prepared is not None and prepared.document is document else None
        self._scale: float | None = None
        self._knots = scale_knots(np.array([1.0]))
        self._original: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._key: tuple[object, object, Weights] | None = None
        self._band: HeatBand | None = None
        with self._lock, self._slot:
            self._evaluators.clear()
            self._wanted = self._ready = None

    @property
    def scale(self) -> float:
        """The colour scale's top: the original motion's peak cost, unweighted: one scale per motion,
        whatever kernels or weights the document was opened with (the steering)."""
        if self._scale is None:
            with self._lock:
                prepared = self._prepared
                if prepared is None:
                    prepared = self._prepared = prepare_scale(self._origin, self._dynamics)
                if prepared.evaluator is not None:
                    self._dynamics = prepared.evaluator.dynamics
                    self._evaluators[id(prepared.problem)] = (prepared.problem, prepared.evaluator)
            # unweighted: one scale per motion, whatever kernels the document was opened with
            cost = torque_cost(prepared.result) if prepared.result is not None else np.zeros(1)
            peak = float(cost.max())
            self._scale = peak if peak > 0 else 1.0
            self._knots = scale_knots(cost if peak > 0 else np.array([1.0]))
            self._original = (float(cost.min()), float(np.median(cost)), peak)
        return self._scale

    @property
    def knots(self) -> FloatArray:
        """The colour scale: the costs at KNOT_LEVELS, from the original motion (see scale_knots)."""
        _ = self.scale
        return self._knots

    def band(
        self,
        scene: Scene,
        weights: Weights,
        iterate: tuple[object, int, Problem, FloatArray] | None = None,
        wait: bool = True,
    ) -> HeatBand | None:
        """The band of ``scene`` under ``weights``; ``iterate`` = (run, index, problem, x) when the scene
        is a run's iterate (cached by run and index, evaluated from its parameters). ``wait=False``:
        an iterate's band is evaluated on the cache's thread; the last band is returned until then."""
        what: object = scene if iterate is None else iterate[0]
        index: object = None if iterate is None else iterate[1]
        key = (what, index, weights)
        k = self._key
        if k is not None and k[0] is what and k[1] == index and k[2] == weights:
            return self._band
        ready = self._ready
        if ready is not None and ready[0][0] is what and ready[0][1:] == key[1:]:
            self._band, self._key, self._ready = ready[1], key, None
            return self._band
        as_opened = iterate is None and scene is self._origin and scene.original is None
        if as_opened:  # the document as opened is its own original: the scale's evaluation serves
            _ = self.scale
        prepared = self._prepared
        if iterate is not None:
            problem, x = iterate[2], iterate[3]
        else:
            problem = prepared.problem if as_opened and prepared is not None else build_problem(scene)
            x = problem.x0
        if problem.scene.key_count() == 0:
            return None
        if not wait and iterate is not None:
            _ = self.scale  # the scale first, here: the thread then only evaluates iterates
            self._want(key, problem, x, weights)
            return self._band
        if (
            as_opened
            and prepared is not None
            and prepared.result is not None
            and weights == scene.settings.weights
        ):
            result = prepared.result
        else:
            with self._lock:
                result = self._evaluator(problem, weights).evaluate(x)
        self._band = self._make(result)
        self._key = key
        return self._band

    def _want(
        self, key: tuple[object, object, Weights], problem: Problem, x: FloatArray, weights: Weights
    ) -> None:
        """Have the band of ``x`` evaluated on the cache's thread (the latest wish replaces older ones)."""
        with self._slot:
            self._wanted = (key, problem, x, weights)
            if self._worker is None or not self._worker.is_alive():
                self._worker = workers.spawn("optimo-heat", self._evaluate_wanted, self._drop_wishes)

    def _drop_wishes(self) -> None:
        """The thread ends after the evaluation in hand (at exit)."""
        with self._slot:
            self._wanted = None

    def _evaluate_wanted(self) -> None:
        lower_thread_priority(HEAT_NICE)  # background work, as the solver's: the UI thread goes first
        while True:
            with self._slot:
                wanted, self._wanted = self._wanted, None
                if wanted is None:
                    self._worker = None
                    return
            key, problem, x, weights = wanted
            with self._lock:
                result = self._evaluator(problem, weights).evaluate(x)
                band = self._make(result)
            with self._slot:
                if self._wanted is None:
                    self._ready = (key, band)

    def physics_copy(self, scene: Scene) -> Dynamics | None:
        """A copy of the band's physics model for ``scene``'s rig, another thread's to keep (an
        optimization then compiles none); None when the band has none for that rig."""
        with self._lock:
            dynamics = self._dynamics
            if dynamics is None or not dynamics.compatible(scene):
                return None
            return private_dynamics(dynamics)

    def pending(self) -> bool:
        """Whether a band is being evaluated on the cache's thread, or is ready and not yet drawn."""
        return self._worker is not None or self._ready is not None

    def last(self) -> HeatBand | None:
        """The band drawn last (kept while a drag is in progress)."""
        return self._band

    def _make(self, result: Evaluation) -> HeatBand:
        shown = result.display()
        return HeatBand(
            shown.times, weighted_cost(result), shown.weight, self.scale, shown.relative_joint_torque(),
            self.knots, self._original, result.total,
        )  # fmt: skip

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
