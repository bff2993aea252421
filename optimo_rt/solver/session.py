"""An optimization session: BOBYQA (or a gradient method) off the caller's thread, steerable while it runs.

The caller (CLI, editor, tests) talks to a :class:`Session`: ``start``, ``stop``, ``set_weights``,
``restart``, ``status``, ``wait``, ``history`` and ``adopt``. Only immutable values cross: weights and
commands go in, status snapshots and iterates come out. The worker is a thread that calls nlopt through
its C API, which releases the GIL for nlopt's own bookkeeping (see :mod:`optimo_rt.solver.nlopt_c`),
so the UI thread keeps its pace; a process worker could stand behind the same interface.

Controls while it runs:
- ``stop``: ends the run within one evaluation, or within a slice of a gradient's samples or a chunk
  of Levenberg-Marquardt's model (see :mod:`optimo_rt.solver.cancellation`); the best so far is kept.
- ``set_weights``: ends the current nlopt run and continues from the current best under the new
  weights (warm restart). On a finished session it starts a new run from the best.
- ``restart``: continues from the original motion under the current weights.
A failure inside the worker comes back from ``wait`` as :class:`SolverError` and in ``status().error``.

When a run ends its best is published at once (``status().state`` "finished", ``ended()`` true) and
the result check (the best re-evaluated at CHECK_REFINE x the quadrature's nodes) follows on a thread
of its own: ``status().checking`` until its figure is in ``checked_cost``; ``finished`` and ``wait``
wait for it too (the CLI reports it), an editor need not. ``skip_check`` gives the checks up (the one
under way between slices of its samples): the CLI does so on a stop signal, and so does the process's
exit, so that a signal ends the process within a slice, with the best written unchecked.
"""

from __future__ import annotations

import copy
import os
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, cast

import numpy as np

from optimo_rt.errors import InputError, SolverError
from optimo_rt.model.curves import FloatArray
from optimo_rt.model.scene import Scene, Weights
from optimo_rt.solver import workers
from optimo_rt.solver.cancellation import EvaluationCancelled, StopAwareDynamics
from optimo_rt.solver.cost import Evaluator, gauss_newton_refusal
from optimo_rt.solver.dynamics import Dynamics, inverse_dynamics
from optimo_rt.solver.gauss_newton import Hessian, scaled
from optimo_rt.solver.history import DEFAULT_BUDGET_BYTES, Iterate, IterateHistory
from optimo_rt.solver.least_squares import SPARSE_AFTER_PARAMETERS, minimize_lm
from optimo_rt.solver.nlopt_c import GRADIENT_ALGORITHMS, Abort, Tolerances, minimize, minimize_with_module
from optimo_rt.solver.problem import Problem, nothing_free
from optimo_rt.solver.scaling import curvature_steps
from optimo_rt.solver.start_check import check_start
from optimo_rt.solver.vocabulary import Pending, SessionState

GRADIENT_WINDOW = 10  # evaluations without progress that end a gradient method's run
CHECK_REFINE = 2  # the result check evaluates the best at this many times the quadrature's nodes
CHECK_WARNING = 0.02  # relative difference between the reported and the checked cost worth a warning
CHECK_SETUP_DELAY = 0.5  # seconds into a session before the check's evaluator is built beside the run


@dataclass(frozen=True)
class SolverOptions:
    """How a run is stopped. ``stall_tolerance`` is relative: the run is converged when the best total
    improved by less than this fraction of itself over the last ``2n+1`` evaluations (one BOBYQA
    model's worth; 10 for a gradient method), counted only after BOBYQA's initial ``2n+1`` probes.
    Levenberg-Marquardt also ends "converged" as soon as its last step gained less than that fraction
    and its Gauss-Newton model promises less than that fraction more (what is left, by the model, is
    within the tolerance; the window would spend ten more models to see it). Scaling the cost changes
    nothing. ``max_evaluations`` applies to each run (a warm restart gets a
    fresh budget).
    """

    algorithm: str = "bobyqa"
    initial_step: float = 0.3  # in units of each parameter's natural scale
    stall_tolerance: float = 1e-3
    ftol_rel: float = 1e-7
    xtol_abs: float = 1e-5
    max_evaluations: int = 3000
    history_budget_bytes: int = DEFAULT_BUDGET_BYTES
    binding: str = "ctypes"  # "ctypes": nlopt's C API, GIL released; "module": nlopt's Python module
    worker_nice: int = 0  # raise the worker thread's niceness (Linux): the editor's UI goes first
    plugins: tuple[str, ...] = ()  # plugin modules a worker process loads before it starts


@dataclass(frozen=True)
class SessionStatus:
    state: SessionState
    evaluations: int
    generation: int
    best_total: float
    best_terms: tuple[float, ...]
    best_index: int
    elapsed: float  # seconds of optimization so far
    stopped_reason: str  # "", "converged", "no_improvement", "stopped", "max_evaluations", ..., "error"
    weights: Weights
    error: str = ""
    improved: bool = False  # the best is better than the start by more than the stop tolerance
    checked_cost: float | None = None  # the best's total at CHECK_REFINE x the nodes, when a run ended
    check_relative_error: float | None = None  # |reported - checked| / |checked|
    checking: bool = False  # the run ended and its result check is still being evaluated
    check_skipped: bool = False  # the result check was given up (:meth:`ThreadSession.skip_check`)
    # the evaluation in flight (a gradient: two steps a sample, its physics, then its curves' derivatives;
    # a Gauss-Newton model: its nodes): its steps done of all, (0, 0) when none are counted (between
    # evaluations, a derivative-free method's quick ones, the run ended)
    steps_done: int = 0
    steps_total: int = 0


@dataclass(frozen=True)
class SessionResult:
    x: FloatArray
    total: float
    terms: tuple[float, ...]
    evaluations: int
    seconds: float
    stopped_reason: str
    best_index: int
    improved: bool = False
    checked_cost: float | None = None
    check_relative_error: float | None = None
    check_skipped: bool = False


class Session(Protocol):
    """What callers use; a thread or a process can stand behind it."""

    problem: Problem
    history: IterateHistory
    term_names: tuple[str, ...]

    def start(self) -> None: ...
    def stop(self) -> None: ...
    def skip_check(self) -> None: ...
    def ended(self, timeout: float = 0.0) -> bool: ...
    def set_weights(self, weights: Weights) -> None: ...
    def restart(self) -> None: ...
    def status(self) -> SessionStatus: ...
    def finished(self, timeout: float = 0.0) -> bool: ...
    def wait(self, timeout: float | None = None) -> SessionResult: ...
    def adopt(self, index: int | None = None, scene: Scene | None = None) -> Scene: ...
    def close(self) -> None: ...


LEAST_SQUARES = "lm"  # Levenberg-Marquardt on the Gauss-Newton model (solver/least_squares.py)
ALGORITHM_NAMES = ("bobyqa", LEAST_SQUARES, *sorted(GRADIENT_ALGORITHMS))
BOBYQA_MAX_PARAMETERS = 1500  # its model holds (n + 2n+1)^2 numbers and needs 2n+1 probes to begin
CLI_REMEDY = "use --algorithm lbfgs (or select fewer joints)"
EDITOR_REMEDY = "choose L-BFGS in Algorithm (or select fewer joints in the hierarchy)"


AUTO = "auto"  # the fastest algorithm that takes the scene: :func:`default_algorithm`


# Past this many parameters the default is L-BFGS, not Levenberg-Marquardt: one Gauss-Newton model of a
# long clip costs more than L-BFGS's whole run gains (benchmarks/sparse_lm.py, crossover: on cuts of CMU
# 131_01 LM goes deeper up to n = 1,317; on the whole clip, n = 18,327, L-BFGS's 10 evaluations reach
# cost 0.51 in 89 s where LM's first 8 reach 0.87 in 600 s)
LM_DEFAULT_MAX_PARAMETERS = 2000


def default_algorithm(problem: Problem) -> tuple[str, str]:
    """The algorithm a run uses unless one is chosen, and why, in the animator's words:
    Levenberg-Marquardt where the cost is a sum of squares (the fastest and deepest: tens of
    evaluations) and the clip is not long, else BOBYQA (the paper's, derivative-free), else L-BFGS for
    long clips and for more parameters than BOBYQA takes."""
    why = gauss_newton_refusal(problem)
    if not why and problem.n <= LM_DEFAULT_MAX_PARAMETERS:
        return LEAST_SQUARES, (
            "Levenberg-Marquardt, the fastest for a cost that is a sum of squares (this scene's is)"
        )
    if not why:
        return "lbfgs", (
            f"L-BFGS: {problem.n} tangent parameters (a long clip) are more than Levenberg-Marquardt's "
            f"model pays for (past {LM_DEFAULT_MAX_PARAMETERS}, L-BFGS gains more per second)"
        )
    if problem.n <= BOBYQA_MAX_PARAMETERS:
        return "bobyqa", f"BOBYQA (the paper's, derivative-free): Levenberg-Marquardt cannot run, as {why}"
    return "lbfgs", (
        f"L-BFGS: Levenberg-Marquardt cannot run, as {why}, and {problem.n} tangent parameters are more "
        f"than BOBYQA takes ({BOBYQA_MAX_PARAMETERS})"
    )


def check_problem_size(problem: Problem, options: SolverOptions, remedy: str = CLI_REMEDY) -> None:
    """Refuse a derivative-free run that could not finish (memory and time grow with n squared);
    ``remedy``: what the animator can do, worded for where they are (the CLI's options, the editor's).
    A problem with nothing to optimize (every selected key held, or none) is refused with the reason."""
    why = nothing_free(problem)
    if why:
        raise InputError(problem.scene.name, "", why)
    if options.algorithm == LEAST_SQUARES:
        why = gauss_newton_refusal(problem)
        if why:
            raise InputError(
                "--algorithm", options.algorithm,
                f"Levenberg-Marquardt needs a least-squares cost, and {why}: {remedy}",
            )  # fmt: skip
        return
    if options.algorithm not in GRADIENT_ALGORITHMS and problem.n > BOBYQA_MAX_PARAMETERS:
        raise InputError(
            "--algorithm", options.algorithm,
            f"{problem.n} tangent parameters are too many for BOBYQA (at most {BOBYQA_MAX_PARAMETERS}): "
            f"{remedy}",
        )  # fmt: skip


def private_dynamics(dynamics: Dynamics | None) -> Dynamics | None:
    """A copy of ``dynamics`` (its compiled MuJoCo model and its own data) for another thread to use,
    in milliseconds where compiling takes a tenth of a second and more; None where it cannot be copied."""
    if dynamics is None:
        return None
    try:
        return copy.deepcopy(dynamics)
    except Exception:  # a model that does not copy is compiled again by whoever needs one
        return None


def lower_thread_priority(nice: int) -> None:
    """Make the calling thread nicer by ``nice`` where the OS allows per-thread priorities (Linux)."""
    if nice <= 0 or not hasattr(os, "setpriority"):
        return
    try:
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, min(os.getpriority(os.PRIO_PROCESS, tid) + nice, 19))
    except OSError:
        pass


class _Interrupt(Abort):
    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class _Converged(Abort):
    pass


class ThreadSession:
    """The solver worker as a background thread of this process."""

    def __init__(
        self,
        problem: Problem,
        weights: Weights | None = None,
        options: SolverOptions | None = None,
        dynamics: Dynamics | None = None,
        signalled: Callable[[], bool] | None = None,
    ) -> None:
        """``dynamics``: a physics model built for the scene's rig already, this session's to use (the
        editor hands over a private copy of its own, so a run does not compile MuJoCo again).
        ``signalled``: whether a stop signal came (:func:`optimo_rt.stopping.requested`, the CLI's):
        asked at every checkpoint, it stops the run there and skips the result checks, with no
        wait for a caller's next look."""
        self.problem = problem
        self._signalled = signalled or _never
        self._setting_up = True  # the start's evaluation is never given up: it is the best so far
        self.options = options or SolverOptions()
        self._weights = weights if weights is not None else problem.scene.settings.weights
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._pending: Pending = ""
        self._thread: threading.Thread | None = None
        self._evaluations = 0
        self._generation = 0
        self._best: Iterate | None = None
        self._state = SessionState.IDLE
        self._reason = ""
        self._error = ""
        self._elapsed = 0.0
        self._started_at = 0.0
        self._done = threading.Event()
        self._done.set()
        self._improved = False
        self._checked: tuple[float, float] | None = None  # checked cost, relative error
        self._checking = False  # the run ended, its check is under way
        self._check_error = ""
        self._ended = threading.Event()  # the run's optimization is over (its check may still run)
        self._ended.set()
        self._run = 0  # counts the runs begun: a check reports only to the run it checks
        self._checks: list[threading.Thread] = []
        self._check_lock = threading.Lock()  # one check at a time uses the check's evaluator
        self._skip_check = threading.Event()  # the checks are given up (a stop signal: the process ends)
        self._samples = (0, 0)  # the evaluation in flight: samples done, of all (0, 0: none counted)
        # Built here (model compilation is setup, not optimization) but used only by the worker thread,
        # one run at a time.
        t0 = time.perf_counter()
        scene = problem.scene
        if dynamics is None or not dynamics.compatible(scene):
            dynamics = inverse_dynamics(scene.rig, scene.settings.gravity, scene.settings.meters_per_unit)
        # a gradient method's evaluations give up a gradient in flight once the run is stopped or
        # re-steered (BOBYQA's take one cost each; Levenberg-Marquardt's model needs MuJoCo's own)
        model = dynamics
        if self.options.algorithm in GRADIENT_ALGORITHMS:
            model = cast(Dynamics, StopAwareDynamics(dynamics, self._interrupted))
        self._evaluator = Evaluator(problem, self._weights, dynamics=model)
        # a non-finite start is an input error; a finite one is the run's first iterate (not evaluated twice)
        self._start: tuple[Weights, tuple[float, tuple[float, ...]]] = (
            self._weights, check_start(self._evaluator, problem.x0, scene.name)
        )  # fmt: skip
        self._setting_up = False
        self.setup_seconds = time.perf_counter() - t0
        self.term_names = self._evaluator.term_names
        # the result check's evaluator, built beside the run on a model of its own (the check runs
        # beside the next run when one begins before it is done)
        self._check_evaluator: Evaluator | None = None
        self._check_model = private_dynamics(dynamics)  # None: the check compiles its own
        self.history = IterateHistory(problem.n, self.options.history_budget_bytes, len(self.term_names))
        self._check_setup = workers.spawn("optimo-check-setup", self._build_check, self.stop)

    def _build_check(self) -> None:
        lower_thread_priority(self.options.worker_nice)
        if self._stop.wait(CHECK_SETUP_DELAY) or self._checks_skipped():  # the run's first iterates first
            return  # stopped before: the check builds it (and no thread outlives a closed session)
        with self._check_lock:
            try:
                self._check_evaluator = self._check_evaluator or self._new_check_evaluator()
            except Exception:  # built again where it is needed, and fails there for all to see
                self._check_evaluator = None

    def _new_check_evaluator(self) -> Evaluator:
        scene = self.problem.scene
        model = self._check_model or inverse_dynamics(
            scene.rig, scene.settings.gravity, scene.settings.meters_per_unit
        )
        # the check gives up its evaluation between slices of samples once the checks are skipped
        stoppable = cast(Dynamics, StopAwareDynamics(model, self._checks_skipped))
        return Evaluator(
            self.problem, self._weights, stoppable, refine=CHECK_REFINE, checkpoint=self._check_goes_on
        )

    def _check_goes_on(self) -> None:
        """Between the steps of building the check's evaluator: given up once the checks are skipped."""
        if self._checks_skipped():
            raise EvaluationCancelled()

    # -- controls (any thread) ----------------------------------------------------------------------
    def start(self) -> None:
        with self._lock:
            if self._state is SessionState.RUNNING:
                return
            self._begin(from_best=self._best is not None)

    def _begin(self, from_best: bool) -> None:
        self._stop.clear()
        self._pending = ""
        self._state = SessionState.RUNNING
        self._reason = ""
        self._error = ""
        self._improved = False
        self._checked = None
        self._checking = False
        self._check_error = ""
        self._run += 1
        self._started_at = time.perf_counter()  # the elapsed time counts from here (the thread resets it)
        self._ended.clear()
        self._done.clear()
        start = self._best.x if (from_best and self._best is not None) else self.problem.x0
        begin = np.array(start)
        self._thread = workers.spawn("optimo-solver", lambda: self._work(begin), self.stop)

    def stop(self) -> None:
        self._stop.set()

    def skip_check(self) -> None:
        """Give up the result checks, the one under way too (between slices of its samples): the run's
        best stands unchecked (``check_skipped``). A stop signal does this: the process is ending."""
        self._skip_check.set()
        with self._lock:
            if self._checking:
                self._checking = False
                self._done.set()
    def _samples_done(self, done: int, total: int) -> None:
        """The evaluation in flight has done ``done`` of its ``total`` steps (the status shows them)."""
        with self._lock:
            self._samples = (done, total)

    def _interrupted(self) -> bool:
        """Whether the evaluation in flight may be given up: the run was stopped or re-steered."""
        if self._setting_up:
            return False
        self._heed_signal()
        return self._stop.is_set() or bool(self._pending)

    def _heed_signal(self) -> None:
        if self._signalled() and not self._skip_check.is_set():
            self._stop.set()
            self.skip_check()

    def _checks_skipped(self) -> bool:
        self._heed_signal()
        return self._skip_check.is_set()

    def _start_values(self, weights: Weights) -> tuple[float, tuple[float, ...]] | None:
        """The start's total and terms under ``weights`` when they are known already."""
        known, values = self._start
        return values if known == weights else None

    def set_weights(self, weights: Weights) -> None:
        with self._lock:
            if weights == self._weights:
                return
            self._weights = weights
            if self._state is SessionState.RUNNING:
                self._pending = self._pending or "reweight"
            elif self._state in (SessionState.FINISHED, SessionState.IDLE) and self._best is not None:
                self._generation += 1
                self._begin(from_best=True)

    def restart(self) -> None:
        with self._lock:
            if self._state is SessionState.RUNNING:
                self._pending = "restart"
            else:
                self._generation += 1
                self._best = None
                self._begin(from_best=False)

    def status(self) -> SessionStatus:
        with self._lock:
            best = self._best
            samples = self._samples if self._state is SessionState.RUNNING else (0, 0)
            elapsed = self._elapsed + (
                time.perf_counter() - self._started_at if self._state is SessionState.RUNNING else 0.0
            )
            return SessionStatus(
                state=self._state,
                evaluations=self._evaluations,
                # the generation of the numbers shown: a re-steered run's new generation shows with the
                # first best of its objective, never beside the last one's
                generation=best.generation if best is not None else self._generation,
                best_total=best.total if best else float("nan"),
                best_terms=best.terms if best else (float("nan"),) * len(self.term_names),
                best_index=best.index if best else -1,
                elapsed=elapsed,
                stopped_reason=self._reason,
                weights=self._weights,
                error=self._error or self._check_error,
                improved=self._improved,
                checked_cost=self._checked[0] if self._checked else None,
                check_relative_error=self._checked[1] if self._checked else None,
                checking=self._checking,
                check_skipped=self._skip_check.is_set() and self._checked is None,
                steps_done=samples[0],
                steps_total=samples[1],
            )

    def finished(self, timeout: float = 0.0) -> bool:
        """Whether the run and its result check have ended, waiting up to ``timeout`` seconds."""
        return self._done.wait(timeout)

    def ended(self, timeout: float = 0.0) -> bool:
        """Whether the run's optimization has ended with every iterate in ``history`` (its result check
        may still run), waiting up to ``timeout`` seconds for it."""
        return self._ended.wait(timeout)

    def wait(self, timeout: float | None = None) -> SessionResult:
        """Block until the run ends; raise :class:`SolverError` if the worker failed."""
        if not self._done.wait(timeout):
            raise TimeoutError("the optimization is still running")
        with self._lock:
            if self._state is SessionState.FAILED:
                raise SolverError(self._error)
            best = self._best
            if best is None:
                raise SolverError("the optimization made no finite evaluation")
            checked = self._checked
            return SessionResult(
                best.x, best.total, best.terms, self._evaluations, self._elapsed, self._reason, best.index,
                self._improved, checked[0] if checked else None, checked[1] if checked else None,
                self._skip_check.is_set() and checked is None,
            )  # fmt: skip

    def adopt(self, index: int | None = None, scene: Scene | None = None) -> Scene:
        """The scene with the tangents of iterate ``index`` (default: the best). Keys are untouched."""
        it = self.history.get(index) if index is not None else (self._best or self.history.original)
        if it is None:
            raise SolverError("nothing to adopt: the optimization has not evaluated anything yet")
        return self.problem.apply(it.x, scene)

    def close(self) -> None:
        self.stop()
        if self._thread is not None:
            self._thread.join()  # first: a run that ends starts its check
        for t in (self._check_setup, *self._checks):
            t.join()

    # -- worker -------------------------------------------------------------------------------------
    def _work(self, start: FloatArray) -> None:
        lower_thread_priority(self.options.worker_nice)
        t0 = time.perf_counter()
        with self._lock:
            self._started_at = t0
            run = self._run
        best: Iterate | None = None
        try:
            self._optimize(start)
            best = self._conclude()
        except BaseException as e:
            with self._lock:
                self._state = SessionState.FAILED
                self._reason = "error"
                self._error = f"{type(e).__name__}: {e}\n{traceback.format_exc()}"
        else:
            with self._lock:
                self._state = SessionState.FINISHED
                self._checking = best is not None and not self._checks_skipped()
        finally:
            with self._lock:
                self._elapsed += time.perf_counter() - t0
                weights = self._weights
            self._ended.set()  # the best is out: the editor takes it now, the check's figure later
            if best is None or self._checks_skipped():  # no check (a stop signal: the process ends)
                with self._lock:
                    self._checking = False
                self._done.set()
            else:
                self._checks = [t for t in self._checks if t.is_alive()]
                self._checks.append(workers.spawn(
                    "optimo-check", lambda: self._check(run, best, weights), self.skip_check
                ))  # fmt: skip

    def _optimize(self, start: FloatArray) -> None:
        opts = self.options
        problem = self.problem
        with self._lock:
            weights = self._weights
        evaluator = self._evaluator
        evaluator.set_weights(weights)
        lower, upper = problem.to_unit(problem.lower), problem.to_unit(problem.upper)
        gradient = opts.algorithm in GRADIENT_ALGORITHMS or opts.algorithm == LEAST_SQUARES
        if gradient:
            step = np.minimum(opts.initial_step, 0.45 * (upper - lower))
        else:  # BOBYQA: a step per parameter from the cost's curvature where it starts
            step = curvature_steps(evaluator, start, opts.initial_step, upper - lower)
        # BOBYQA: one full model's worth of evaluations, after the 2n+1 probes of its first model;
        # a gradient method: a handful of iterations
        window = GRADIENT_WINDOW if gradient else 2 * problem.n + 1
        probes = 0 if gradient else 2 * problem.n + 1
        u_start = problem.to_unit(start)
        if self.history.original is None:
            self._record(evaluator, problem.x0, new_generation=False, values=self._start_values(weights))
        elif self._best is None or self._best.generation != self._generation:
            # a new generation (restart or new weights after the end) begins where it starts, costed
            # with its weights (BOBYQA may move its first probe off a start too near a bound)
            self._record(evaluator, start, new_generation=True)
        while True:
            run_best: list[float] = []  # best total after each evaluation of this run

            def objective(u: FloatArray, grad: FloatArray | None, run_best: list[float] = run_best) -> float:
                x = self._steered_point(u)
                try:
                    if grad is not None:  # gradient algorithms: the cost and its gradient in one pass
                        total, terms, g = evaluator.gradient(
                            x, progress=self._samples_done, checkpoint=self._go_on
                        )
                        grad[:] = g * problem.scale
                        it = self._record(evaluator, x, new_generation=False, values=(total, terms))
                    else:
                        it = self._record(evaluator, x, new_generation=False)
                except EvaluationCancelled:  # stopped or re-steered while it ran: given up, not recorded
                    raise self._interruption() from None
                best = self._best
                run_best.append(best.total if best is not None else float("inf"))
                if stalled(run_best, window, probes, opts.stall_tolerance):
                    raise _Converged()
                if len(run_best) >= opts.max_evaluations:
                    raise _Interrupt("max_evaluations")
                return it.total

            tol = Tolerances(
                ftol_rel=opts.ftol_rel, xtol_abs=opts.xtol_abs, max_evaluations=opts.max_evaluations + 1
            )
            if opts.algorithm == LEAST_SQUARES:
                sparse = problem.n > SPARSE_AFTER_PARAMETERS

                def gauss_newton(u: FloatArray, sparse: bool = sparse) -> tuple[float, FloatArray, Hessian]:
                    # its model (MuJoCo's own, not wrapped) asks between chunks whether the run goes on
                    x = self._steered_point(u)
                    total, _, g, h = evaluator.gauss_newton(
                        x, self._go_on, sparse=sparse, progress=self._samples_done
                    )
                    self._samples_done(0, 0)
                    self._go_on()  # not into the model's solve (SuperLU: seconds on a long clip) once stopped
                    return total, g * problem.scale, scaled(h, problem.scale)

                result, raised = minimize_lm(
                    lambda u: objective(u, None),
                    gauss_newton,
                    u_start,
                    lower,
                    upper,
                    opts.ftol_rel,
                    gain_tol=opts.stall_tolerance,
                )
            else:
                run = minimize if opts.binding == "ctypes" else minimize_with_module
                result, raised = run(opts.algorithm, objective, u_start, lower, upper, step, tol)
            if isinstance(raised, _Converged):
                reason = "converged"
            elif isinstance(raised, _Interrupt):
                reason = raised.reason
            elif raised is not None:
                raise raised
            else:
                reason = {"maxeval_reached": "max_evaluations"}.get(result, result)
            if reason in ("reweight", "restart"):
                with self._lock:
                    weights = self._weights
                    self._pending = ""
                    self._generation += 1
                    if reason == "restart":
                        self._best = None
                evaluator.set_weights(weights)
                start_x = problem.x0 if reason == "restart" or self._best is None else self._best.x
                u_start = problem.to_unit(start_x)
                self._record(evaluator, start_x, new_generation=True)
                continue
            with self._lock:
                self._reason = reason
            return

    def _go_on(self) -> None:
        """Between chunks of an evaluation: ends it (and the run, or the generation) once interrupted."""
        if self._interrupted():
            raise self._interruption()

    def _interruption(self) -> _Interrupt:
        return _Interrupt("stopped" if self._stop.is_set() else self._pending)

    def _steered_point(self, u: FloatArray) -> FloatArray:
        """x for the optimizer's point u, unless the run was stopped or re-steered (then it ends here)."""
        self._go_on()
        # inside the bounds in x too: rounding in x0 + u * scale may step an ulp past one
        return np.clip(self.problem.from_unit(u), self.problem.lower, self.problem.upper)

    def _conclude(self) -> Iterate | None:
        """After a run: whether it improved on the original motion (under the final weights); the best,
        for the check (None when there is none)."""
        with self._lock:
            best = self._best
            weights = self._weights
            reason = self._reason
        if best is None:
            return None
        known = self._start_values(weights)
        start = known[0] if known is not None else self._evaluator.total(self.problem.x0)[0]
        improved = improved_on(start, best.total, self.options.stall_tolerance) and not np.array_equal(
            best.x, self.problem.x0
        )
        with self._lock:
            self._improved = improved
            if not improved and reason in ("converged", "success", "ftol_reached", "xtol_reached"):
                self._reason = "no_improvement"
        return best

    def _check(self, run: int, best: Iterate, weights: Weights) -> None:
        """The result check of run ``run``: ``best`` re-evaluated at CHECK_REFINE times the quadrature's
        nodes (on the check's own thread and model); reported unless a later run has begun."""
        lower_thread_priority(self.options.worker_nice)
        checked: tuple[float, float] | None = None
        failure = ""
        try:
            self._check_setup.join()
            with self._check_lock:
                if self._checks_skipped():
                    raise EvaluationCancelled()
                check = self._check_evaluator = self._check_evaluator or self._new_check_evaluator()
                check.set_weights(weights)
                total = check.total(best.x)[0]
            checked = (total, abs(total - best.total) / max(abs(total), 1e-300))
        except EvaluationCancelled:  # skipped: the result stands unchecked
            pass
        except Exception as e:  # the result stands; the check's failure is shown beside it
            failure = f"the result check failed: {type(e).__name__}: {e}"
        with self._lock:
            current = run == self._run
            if current:
                self._checked, self._check_error, self._checking = checked, failure, False
        if current:
            self._done.set()

    def _record(
        self,
        evaluator: Evaluator,
        x: FloatArray,
        new_generation: bool,
        values: tuple[float, tuple[float, ...]] | None = None,
    ) -> Iterate:
        total, terms = values if values is not None else evaluator.total(x)
        with self._lock:
            index = self._evaluations
            self._evaluations += 1
            self._samples = (0, 0)  # the evaluation in flight is done
            best = self._best
            is_best = bool(np.isfinite(total)) and (
                new_generation or best is None or best.generation != self._generation or total < best.total
            )
            it = Iterate(index, x.copy(), total, terms, is_best, self._generation)
            if is_best:
                self._best = it
        self.history.append(it)
        return it


def _never() -> bool:
    return False


def stalled(run_best: list[float], window: int, probes: int, tolerance: float) -> bool:
    """Whether the best total (after each evaluation of a run) gained less than ``tolerance`` of itself
    over the last ``window`` evaluations, all of them after the first ``probes``."""
    if len(run_best) <= probes + window:
        return False
    now, then = run_best[-1], run_best[-1 - window]
    if not np.isfinite(then):
        return False
    return bool(then - now <= tolerance * abs(now))


def improved_on(start: float, best: float, tolerance: float) -> bool:
    """Whether ``best`` is better than ``start`` by more than ``tolerance`` of the start (relative)."""
    return bool(np.isfinite(best) and np.isfinite(start) and start - best > tolerance * abs(start))


def optimize_scene(
    scene: Scene, weights: Weights | None = None, options: SolverOptions | None = None
) -> tuple[Scene, SessionResult, ThreadSession]:
    """Run one optimization to its end on a worker thread; the scene with the best tangents."""
    from optimo_rt.solver.problem import build_problem

    problem = build_problem(scene)
    session = ThreadSession(problem, weights, options)
    session.start()
    result = session.wait()
    out = problem.apply(result.x)
    if weights is not None:
        out = out.with_weights(weights)
    return out, result, session
