"""The optimizer run as the editor sees it: the run itself, what is on screen, and when its result
becomes the document.

- ``OptimizerRun``: one solver session of the document's scene. Its problem, MuJoCo models and the
  worker (thread or process) are built on a thread of their own; the UI asks, never waits.
- ``RunView``: which iterate is on screen (the run's best while it runs, or the one scrubbed to),
  and the run's lifecycle against the document (one :class:`~optimo_rt.ui.run_lifecycle.RunLifecycle`,
  owned here: its phases and events are named there, in one table): a finished run that improved the
  cost is one undo step, taken as soon as the optimization ends (its result check fills in later); a
  run that changed nothing adds none; Adopt right after adjusts that step (Optimize + Adopt is one undo
  step, as Blender's "adjust last operation"); Revert and hand edits take over from it. Every document
  the run made is remembered, so the panel names it again after undo and redo. Steering a running run
  from a drag is throttled: one quick drag is one new generation.

UI thread only (the run's own worker writes only the session's state); nothing here calls imgui.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from optimo_rt.errors import InputError
from optimo_rt.model.scene import Scene, Weights
from optimo_rt.solver import workers
from optimo_rt.solver.dynamics import Dynamics
from optimo_rt.solver.free_cost import run_problem
from optimo_rt.solver.history import Iterate, IterateHistory
from optimo_rt.solver.problem import Problem
from optimo_rt.solver.process import ProcessSession
from optimo_rt.solver.session import (
    CHECK_WARNING,
    EDITOR_REMEDY,
    Session,
    SessionStatus,
    SolverOptions,
    ThreadSession,
    check_problem_size,
)
from optimo_rt.solver.vocabulary import DEFAULT_WORKER, SessionState, Worker
from optimo_rt.ui.algorithm_choice import resolve as resolve_algorithm
from optimo_rt.ui.document_controller import DocumentController
from optimo_rt.ui.revert import RevertPlan, plan_revert
from optimo_rt.ui.run_lifecycle import RunEvent, RunLifecycle, RunPhase

FOLLOW_SECONDS = 1.0 / 12.0  # how often the view catches up with a running optimization
STEER_SECONDS = 0.5  # a drag steers a running run at most this often (and on release)


class OptimizerRun:
    """One optimization of ``scene`` (its settings' weights), steerable while it runs."""

    def __init__(
        self,
        scene: Scene,
        options: SolverOptions,
        worker: Worker = DEFAULT_WORKER,
        dynamics: Dynamics | None = None,
    ) -> None:
        """``worker``: "thread" (nlopt's C API on a thread of this process) or "process" (a child process);
        ``dynamics``: a physics model of the scene's rig, the run's own (it then compiles none)."""
        self.base = scene
        self._dynamics = dynamics
        self.options = options
        self.worker = worker
        self.problem: Problem | None = None
        self.session: Session | None = None
        self.error = ""
        self.algorithm_note = ""  # the algorithm the run uses and why (the panel's line)
        self.fell_back_from = ""  # the algorithm chosen, where it could not run the scene and Auto ran
        self._lock = threading.Lock()
        self._stop = False
        self._weights: Weights | None = None  # asked for before the session existed
        self._created = time.monotonic()
        self._thread = workers.spawn("optimo-run-setup", self._prepare, self.stop)

    def _prepare(self) -> None:
        """Build the problem, the MuJoCo models and the worker; then start it (unless stopped already)."""
        try:
            problem, held = run_problem(self.base)  # a clip too long for its free root: the root held
            chosen = self.options.algorithm
            self.options, self.algorithm_note, fell_back = resolve_algorithm(problem, self.options)
            if held:
                self.algorithm_note = f"{self.algorithm_note}; {held}" if self.algorithm_note else held
            self.fell_back_from = chosen if fell_back else ""  # the choice could not run it: Auto did
            check_problem_size(problem, self.options, EDITOR_REMEDY)
            weights = self.base.settings.weights
            dynamics, self._dynamics = self._dynamics, None
            session: Session = (
                ProcessSession(problem, weights, self.options, dynamics)
                if self.worker == "process"
                else ThreadSession(problem, weights, self.options, dynamics)
            )
        except InputError as e:
            self.error = e.message
            return
        except Exception as e:  # a failure to set up is the run's failure, shown to the animator
            self.error = f"{type(e).__name__}: {e}"
            return
        with self._lock:
            self.problem, self.session = problem, session
            if self._weights is not None:
                session.set_weights(self._weights)
            if not self._stop:
                session.start()

    @property
    def ready(self) -> bool:
        return self.session is not None

    @property
    def stopped(self) -> bool:
        """Whether the animator stopped the run (steering no longer restarts it)."""
        return self._stop

    def status(self) -> SessionStatus:
        session = self.session
        if session is not None:
            st = session.status()
            if st.state is SessionState.IDLE and self._stop:  # stopped while it was being set up
                return replace(st, state=SessionState.FINISHED, stopped_reason="stopped")
            return st
        weights = self._weights or self.base.settings.weights
        state, reason = (
            (SessionState.FAILED, "error")
            if self.error
            else ((SessionState.FINISHED, "stopped") if self._stop else (SessionState.RUNNING, ""))
        )
        return SessionStatus(state, 0, 0, float("nan"), (), -1, 0.0, reason, weights, self.error)

    def stop(self) -> None:
        """Ask the run to stop (it keeps its best); returns at once."""
        with self._lock:
            self._stop = True
            if self.session is not None:
                self.session.stop()

    def restart(self) -> None:
        with self._lock:
            if self.session is not None:
                self.session.restart()

    def set_weights(self, weights: Weights) -> None:
        with self._lock:
            self._weights = weights
            if self.session is not None:
                self._stop = False
                self.session.set_weights(weights)

    def finished(self, timeout: float = 0.0) -> bool:
        """Whether the run has ended (set up, run and reported), waiting up to ``timeout`` seconds for
        it: for scripts and tests; the editor itself only asks (``timeout`` 0)."""
        end = time.monotonic() + timeout
        self._thread.join(timeout)
        if self.error:
            return True
        session = self.session
        if session is None:
            return self._stop and not self._thread.is_alive()
        return session.finished(max(end - time.monotonic(), 0.0))

    def ended(self) -> bool:
        """Whether the worker has ended and sent its last iterates (its result check may follow); asks,
        never waits."""
        if self.error:
            return True
        session = self.session
        if session is None:
            return self._stop and not self._thread.is_alive()
        return session.ended(0.0)

    @property
    def history(self) -> IterateHistory | None:
        return self.session.history if self.session is not None else None

    def iterate_indices(self, all_probes: bool) -> np.ndarray:
        h = self.history
        return h.indices(best_only=not all_probes) if h is not None else np.zeros(0, dtype=np.int64)

    def iterate(self, index: int) -> Iterate:
        h = self.history
        if h is None:
            raise KeyError(index)
        return h.get(index)

    def best(self) -> Iterate | None:
        h = self.history
        return h.best() if h is not None else None

    def latest(self) -> Iterate | None:
        h = self.history
        return h.latest() if h is not None else None

    def following(self) -> Iterate | None:
        """The iterate a live view shows: the best so far; while that is still the motion the run
        started from, the optimizer's latest probe (BOBYQA's first probes, a gradient method's first
        step), so the animator sees the run at work from its first evaluation on."""
        best = self.best()
        if best is None or self.problem is None or not np.array_equal(best.x, self.problem.x0):
            return best
        return self.latest() or best

    def scene_of(self, index: int | None = None, weights: Weights | None = None) -> Scene:
        """The base scene with an iterate's tangents (default: the best so far) under ``weights``
        (default: the run's own), the motion before the run kept as the scene's original."""
        it = self.best() if index is None else self.iterate(index)
        if it is None or self.problem is None:
            return self.base
        scene = self.problem.apply(it.x, self.base).with_weights(weights or self.status().weights)
        return replace(scene, original=self.base.original or self.base.rig)

    def close(self) -> None:
        """End the run (waits for its worker: call it off the UI thread, see :func:`dispose`)."""
        self.stop()
        self._thread.join()
        if self.session is not None:
            self.session.close()


def dispose(run: OptimizerRun) -> None:
    """Close ``run`` on a thread of its own: the UI never waits for a worker to end."""
    workers.spawn("optimo-run-close", run.close, run.stop)


@dataclass(frozen=True)
class Taken:
    """A document the run made: the scene, what the panel says of it, the run's iterate it holds
    (None: the motion before the run, as a Revert or a run that changed nothing left it)."""

    scene: Scene
    line: str
    index: int | None = None


@dataclass(frozen=True)
class Against:
    """The document's motion against the run: ``taken``, the run's document whose motion it has (None:
    none of them); ``before``, whether it is the motion the run began from; ``steered``, whether only
    its steering settings (weights, kernels, cost terms) differ from that document's."""

    taken: Taken | None
    before: bool
    steered: bool


@dataclass
class Shown:
    """What the view shows of a run: the iterate on screen and its scene (cached per weights)."""

    run: OptimizerRun
    index: int
    weights: Weights
    scene: Scene
    at: float


@dataclass
class RunRecord:
    """What the view remembers of one run against the document (a new run, a close: a new record)."""

    started_from: Scene | None = None  # the document the run began from
    taken: list[Taken] = field(
        default_factory=list
    )  # the documents the run made (results, adoptions, reverts)
    made: Scene | None = None  # the document as the run's result made it (Revert's reference)
    pending_revert: RevertPlan | None = None  # a Revert waiting for the animator's answer
    awaiting_check: bool = False  # its result landed; the check's figure is to come
    landed_line: str = ""  # what the status bar said when the result landed


@dataclass
class Steering:
    """Steering settings on their way to a running run: a drag's changes are sent at most every
    ``STEER_SECONDS`` and on release, so one quick drag is one new generation, not one per mouse step."""

    pending: Weights | None = None  # the latest settings not yet sent
    since: float = 0.0  # when the drag began, or the last settings were sent during it
    dragging: bool = False


class RunView:
    """The run and the document: what is on screen, and which of the run's results the document takes.
    The run's lifecycle (:class:`RunLifecycle`) is owned here and changed only by the methods below."""

    def __init__(
        self,
        doc: DocumentController,
        say: Callable[[str], None],
        said: Callable[[], str] = lambda: "",
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """``say``: shows a line to the animator (the status bar); ``said``: the line shown now;
        ``clock``: seconds, for the steering throttle."""
        self.doc = doc
        self.say = say
        self.said = said
        self.clock = clock
        self.lifecycle = RunLifecycle()
        self.run: OptimizerRun | None = None
        self.scrub: int | None = None  # position in the iterate list being previewed; None = follow
        self.all_probes = False
        self.failure = ""  # why the last run failed (the panel shows it until the next run)
        self._shown: Shown | None = None
        self._record = RunRecord()
        self._steering = Steering()

    @property
    def phase(self) -> RunPhase:
        return self.lifecycle.phase

    @property
    def started_from(self) -> Scene | None:
        return self._record.started_from

    @property
    def pending_revert(self) -> RevertPlan | None:
        return self._record.pending_revert

    def following(self) -> bool:
        """Whether the view follows the run (its result still to land, no iterate previewed)."""
        return self.lifecycle.undecided and self.scrub is None

    def _took(self, line: str, index: int | None = None) -> None:
        """The document as it is now is the run's doing (``line``: what the panel says of it; ``index``:
        the run's iterate it holds, whose tangents Revert takes back)."""
        self._record.taken.append(Taken(self.doc.scene, line, index))
        if index is not None:
            self._record.made = self.doc.scene

    def _held(self) -> Taken | None:
        """What the run made of the document, when the document is (again, after undo or redo) one of
        the run's own results; None once it holds anything else."""
        scene = self.doc.scene
        return next((t for t in reversed(self._record.taken) if t.scene is scene), None)

    def _against(self) -> Against:
        """The document against the run. Settings are compared by value, so a kernel added and removed
        again is no change; a steering change keeps the rig (the motion), so motions are compared by
        identity."""
        scene = self.doc.scene
        held = self._held()
        if held is not None:
            return Against(held, False, False)
        start = self._record.started_from
        if scene is start:
            return Against(None, True, False)
        held = next((t for t in reversed(self._record.taken) if t.scene.rig is scene.rig), None)
        if held is not None:  # steered unless the settings came back to that document's
            return Against(held, False, scene.settings != held.scene.settings)
        before = start is not None and scene.rig is start.rig
        return Against(None, before, not before or start is None or scene.settings != start.settings)

    def document_note(self) -> str | None:
        """What the panel says of the document against the run; None while the view follows a running
        run or previews an iterate (the panel then describes the iterate on screen)."""
        if self.run is None or self.scrub is not None or (self.following() and self.running()):
            return None
        a = self._against()
        since = "; its steering settings changed since" if a.steered else ""
        if a.taken is not None:
            return a.taken.line + since
        if a.before:
            return "the document is the motion before the run" + since
        return "edited since the run"

    # -- what is on screen -------------------------------------------------------------------------
    def scrubbed_index(self) -> int | None:
        """The iterate index the scrub position points at (None: not scrubbing, or nothing yet)."""
        run = self.run
        if run is None or self.scrub is None:
            return None
        indices = run.iterate_indices(self.all_probes)
        if not len(indices):
            return None
        return int(indices[int(np.clip(self.scrub, 0, len(indices) - 1))])

    def shown_index(self) -> int | None:
        """The iterate the panel points at: the one previewed, else the one the document holds (iterate
        0 where it holds the motion the run began from, as after Revert)."""
        index = self.scrubbed_index()
        run = self.run
        if index is None and run is not None and not (self.following() and self.running()):
            a = self._against()
            start = run.history is not None and len(run.history) > 0
            if a.taken is not None:
                index = a.taken.index if a.taken.index is not None or not start else 0
            elif a.before and start:
                index = 0
        return index

    def landed(self) -> Iterate | None:
        """The run's iterate the document holds (its landed or adopted result, untouched since)."""
        run, held = self.run, self._held()
        if run is None or held is None or held.index is None:
            return None
        try:
            return run.iterate(held.index)
        except KeyError:
            return None

    def holds_result(self) -> bool:
        """Whether the document is one of the run's iterates under that iterate's own settings (its
        cost is then the run's figure); False after hand edits, a steering change, or a result refused."""
        a = self._against()
        return a.taken is not None and a.taken.index is not None and not a.steered

    def slider_position(self, indices: np.ndarray) -> int:
        """Where the scrub slider stands: the previewed iterate, the adopted one, else the latest."""
        if self.scrub is not None:
            return int(np.clip(self.scrub, 0, len(indices) - 1))
        index = self.shown_index()
        if index is not None:
            k = int(np.searchsorted(indices, index))
            if k < len(indices) and indices[k] == index:
                return k
        return len(indices) - 1

    def drawn(self) -> tuple[Scene, Iterate | None]:
        """What the views drew last, read only (no catching up, nothing cached): the iterate on screen
        while one is previewed or the run is followed, else the document."""
        run, cached, document = self.run, self._shown, self.doc.scene
        index = self.scrubbed_index()
        if run is None or cached is None or cached.run is not run or (index is None and not self.following()):
            return document, None
        if index is not None and cached.index != index:
            return document, None
        try:
            return cached.scene, run.iterate(cached.index)
        except KeyError:
            return document, None

    def shown(self, refresh: bool = True) -> tuple[Scene, Iterate | None]:
        """The document, or the iterate on screen: the one scrubbed to, or the run's best while its
        result is still to land (``refresh``: catching up with the run when it is time to; else exactly
        what was drawn last).

        Scrubbing previews without touching the document.
        """
        run = self.run
        document = self.doc.scene
        if run is None:
            return document, None
        it: Iterate | None = None
        index = self.scrubbed_index()
        weights = self.doc.weights
        cached = self._shown
        if index is not None:
            try:
                it = run.iterate(index)
            except KeyError:
                it = None
        elif self.following() and self.running():
            # the curves and the character follow the optimizer, refreshed at a pace the eye can follow
            # (every new best would mean re-sampling curves and re-costing the motion every frame)
            now = time.monotonic()
            if (
                cached is not None
                and cached.run is run
                and cached.weights is weights
                and cached.index > 0  # the start on screen waits for nothing: the first move shows at once
                and (not refresh or now - cached.at < FOLLOW_SECONDS)
            ):
                return cached.scene, run.iterate(cached.index)
            it = run.following()
        elif self.following() and run.ready:
            it = run.best()  # ended, its result about to land: its best stays on screen meanwhile
        if it is None or run.problem is None:
            return document, None
        if (
            cached is None
            or cached.run is not run
            or cached.index != it.index
            or cached.weights is not weights
        ):
            scene = run.problem.apply(it.x, run.base).with_weights(weights)
            cached = Shown(run, it.index, weights, scene, time.monotonic())
            self._shown = cached
        return cached.scene, it

    # -- the run's lifecycle -----------------------------------------------------------------------
    def start(
        self, scene: Scene, options: SolverOptions, worker: Worker, dynamics: Dynamics | None = None
    ) -> None:
        """A run of ``scene`` (``dynamics``: a physics model of its rig for the run to keep)."""
        self.cancel()
        if not self.lifecycle.fire(RunEvent.START):
            return
        if self.run is not None:
            dispose(self.run)
        self.run = OptimizerRun(scene, options, worker, dynamics)
        self._record = RunRecord(started_from=self.doc.scene)
        self._steering = Steering()
        self.failure = ""
        self.scrub = None
        self.say("optimizing...")

    def running(self) -> bool:
        """Whether the run's optimizer is at work (setting up included)."""
        return self.run is not None and self.run.status().state is SessionState.RUNNING

    def can_stop(self) -> bool:
        return self.lifecycle.allows(RunEvent.STOP) and self.running()

    def stop(self) -> None:
        """Stop the run; it keeps its best, which becomes the document when the worker reports the end."""
        if self.run is not None and self.lifecycle.fire(RunEvent.STOP):
            self.run.stop()

    def restart(self) -> None:
        """The running optimizer starts over from its best (a new generation)."""
        if self.run is not None and self.running() and self.lifecycle.fire(RunEvent.RESTART):
            self.scrub = None
            self.run.restart()

    def cancel(self) -> bool:
        """Stop following a run whose result has not landed, without taking it (the document stays as
        it is); whether there was one."""
        self.scrub = None
        if self.run is None or not self.lifecycle.fire(RunEvent.CANCEL):
            return False
        self.run.stop()
        return True

    def take_over(self) -> None:
        """A hand edit is coming: what is on screen (the run's best, or the iterate scrubbed to) becomes
        the document first, as the run's own undo step; the run stops and is never adopted after this.
        """
        run = self.run
        if run is None:
            return
        shown, it = self.shown(refresh=False)  # the very scene the edit was made on
        following = self.lifecycle.undecided
        if not self.lifecycle.fire(RunEvent.TAKE_OVER):
            return
        run.stop()
        if it is not None and shown is not self.doc.scene and (following or self.scrub is not None):
            label = "optimize" if self.scrub is None else f"adopt iterate {it.index}"
            self.doc.amend(replace(shown, original=run.base.original or run.base.rig), label, tag=run)
            self._took(f"adopted iterate {it.index}: cost {it.total:.5g}", it.index)
        self.scrub = None

    def steer(self, weights: Weights, drag: bool = False) -> None:
        """New steering settings for a running run: it re-optimizes from its best under them (a new
        generation, whose result lands again). ``drag``: part of a drag, sent at most every
        ``STEER_SECONDS`` and on release (:meth:`poll`). A run that ended or was stopped, or none,
        takes nothing: the settings then only change the document."""
        if self.run is None or not self.lifecycle.allows(RunEvent.STEER) or not self.running():
            self._steering = Steering()
            return
        s = self._steering
        now = self.clock()
        if drag:
            if not s.dragging:
                s.dragging, s.since = True, now
            s.pending = weights
            if now - s.since >= STEER_SECONDS:
                self._send_steering()
            return
        s.pending = weights
        self._send_steering()

    def _send_steering(self) -> None:
        s, run = self._steering, self.run
        weights, s.pending = s.pending, None
        s.since = self.clock()
        if weights is None or run is None or not self.lifecycle.fire(RunEvent.STEER):
            return
        self.scrub = None
        run.set_weights(weights)

    def poll(self) -> None:
        """Called every frame: a drag's steering goes to the run (throttled; its last on release); an
        ended run's best becomes the document (one undo step) when it improved on the motion it started
        from; a run that changed nothing leaves the document alone. The result lands as soon as the
        optimization ends; its check's figure follows in the status bar when the check has been
        evaluated (the document and the undo stack are not touched again)."""
        run = self.run
        if run is None:
            return
        s = self._steering
        if s.pending is not None and (
            not self.doc.document.in_gesture or self.clock() - s.since >= STEER_SECONDS
        ):
            self._send_steering()
        if not self.doc.document.in_gesture:
            s.dragging = False
        st = run.status()
        record = self._record
        if record.awaiting_check and not st.checking and st.state is SessionState.FINISHED:
            record.awaiting_check = False
            if self._held() is not None and self.said() == record.landed_line:  # nothing said since
                self.say(self._result_line(st))
        if st.state is SessionState.FAILED:
            if self.lifecycle.fire(RunEvent.FAIL):
                self.failure = (st.error.splitlines() or ["unknown error"])[0]
                self.say("optimization failed: " + self.failure)
                dispose(run)
                self.run = None
                self._record = RunRecord()
            return
        if (
            st.state is SessionState.FINISHED
            and self.phase in (RunPhase.RUNNING, RunPhase.STOPPING)
            and run.ended()
        ):
            self.lifecycle.fire(RunEvent.WORKER_ENDED)
        if self.phase is not RunPhase.ENDED or self.scrub is not None:
            return  # previewing an iterate: the result lands when the view follows the run again
        if self.doc.document.in_gesture:
            return  # a weight is being dragged: the result lands after the drag's own step
        self.lifecycle.fire(RunEvent.LAND)
        if not st.improved:  # the session's verdict: better than the start by more than the tolerance
            tolerance = 100.0 * run.options.stall_tolerance
            best = f"best {st.best_total:.5g}" if np.isfinite(st.best_total) else "no cost yet"
            if st.stopped_reason == "stopped":
                said = f"stopped after {st.evaluations} evaluations, before any improvement ({best})"
                self.say(f"{said}: the motion is unchanged")
                self._took(f"{said}: the document is the motion before the run")
                return
            gain = f"{best}, within the {tolerance:g} % tolerance of the start"
            self.say(f"no improvement after {st.evaluations} evaluations ({gain}): the motion is unchanged")
            self._took(f"no improvement after {st.evaluations} evaluations ({gain}): the motion is as it was")
            return
        self.doc.amend(run.scene_of(None, self.doc.weights), "optimize", tag=run)
        self._took(f"adopted iterate {st.best_index}: cost {st.best_total:.5g}", st.best_index)
        record.landed_line = self._result_line(st)
        self.say(record.landed_line)
        record.awaiting_check = st.checking

    @staticmethod
    def _result_line(st: SessionStatus) -> str:
        if st.checking:
            check = ", checking"
        elif st.checked_cost is not None:
            error = st.check_relative_error or 0.0
            warn = f" (differs by {100 * error:.1f} %)" if error > CHECK_WARNING else ""
            check = f", checked {st.checked_cost:.4g}{warn}"
        else:
            check = ""
        return (
            f"optimized: cost {st.best_total:.4g}{check}, {st.evaluations} evaluations ({st.stopped_reason})"
        )

    def adopt(self) -> None:
        """Make the previewed iterate (or the best) the document: one undo step. Where the document
        holds this run's own result (the iterate it landed, or one adopted before) and nothing came
        after it, Adopt replaces that step, as a graph editor's "adjust last operation" does: one
        Optimize and its Adopt are one undo step, and Undo returns to the motion before Optimize."""
        run = self.run
        if run is None or not run.ready or run.problem is None:
            return
        index = self.scrubbed_index()
        it = run.best() if index is None else run.iterate(index)
        if it is None or not self.lifecycle.fire(RunEvent.ADOPT):
            return
        run.stop()
        self.scrub = None
        held = self._held()
        own_step = self.doc.document.undo_tag() is run and held is not None and held.index is not None
        if held is not None and held.index == it.index:
            self.say(f"iterate {it.index} is the document already")
            return
        if np.array_equal(it.x, run.problem.x0) and (own_step or self.doc.scene is self.started_from):
            if own_step:
                self.doc.undo()  # the run's step goes: the motion before Optimize (redo brings it back)
            self.say(f"iterate {it.index} is the motion as it was: nothing changed")
            return  # the panel says the document is the motion before the run
        self.doc.amend(run.scene_of(it.index, self.doc.weights), f"adopt iterate {it.index}", tag=run)
        self._took(f"adopted iterate {it.index}: cost {it.total:.5g}", it.index)
        self.say(f"adopted iterate {it.index}: cost {it.total:.4g}")

    def revert(self) -> None:
        """Back to the tangents before the optimization, one undo step. Hand edits made after the run
        stay; where one touched handles the run had changed, the animator is asked first
        (``pending_revert``, answered by :meth:`resolve_revert`)."""
        run = self.run
        if run is None or not self.lifecycle.fire(RunEvent.REVERT):
            return
        run.stop()
        self.scrub = None
        made, now = self._record.made, self.doc.scene
        if made is None or now is made:
            self._reverted(run.base.with_weights(self.doc.weights), "reverted to the motion before the run")
            return
        plan = plan_revert(run.base, made, now)
        if plan.conflicts:
            self._record.pending_revert = plan
            self.say(
                f"revert: {len(plan.conflicts)} key(s) edited since the run: keep or discard those edits?"
            )
            return
        self._reverted(plan.keep_edits, "reverted the run's tangents; the edits since are kept")

    def resolve_revert(self, discard_edits: bool | None) -> None:
        """The animator's answer to a Revert that meets later edits: discard them too (True), keep them
        (False), or cancel (None)."""
        plan, self._record.pending_revert = self._record.pending_revert, None
        if plan is None or discard_edits is None:
            self.say("revert cancelled")
            return
        if discard_edits:
            self._reverted(
                plan.discard_edits, "reverted the run's tangents, and the edits of those keys since"
            )
        else:
            edited = len(plan.conflicts)
            self._reverted(
                plan.keep_edits, f"reverted the run's tangents but on {edited} key(s) edited since"
            )

    def _reverted(self, scene: Scene, line: str) -> None:
        self.doc.push(scene, "revert optimization")
        self._took(line)
        self.say(line)

    def close(self) -> None:
        """The document goes: its run with it (closed off the UI thread), and all the view knew of it."""
        self.lifecycle.fire(RunEvent.CLOSE)
        if self.run is not None:
            dispose(self.run)
            self.run = None
        self._shown = None
        self.scrub = None
        self._record = RunRecord()
        self._steering = Steering()
        self.failure = ""
