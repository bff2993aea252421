"""Live physics while keying (opt-in, Edit > Live physics): once the animator lets go of a key drag
(move or scale keys), the tangents near the moved keys are re-optimized on a thread
(solver/local_edit.py: Levenberg-Marquardt from the edited tangents) and the result replaces the
edit's own outcome, so the edit and its re-optimization are one undo step; the scene before the edit
is the ghost until the next one. A newer edit, an undo or a run gives the re-optimization in hand up
(its result would land on a document it was not made for). Tangent drags are the animator's own
shape and start nothing. UI thread: :meth:`LiveMode.poll`, once a frame; no imgui here.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

from optimo_rt.model.commands import Document
from optimo_rt.model.curves import FloatArray
from optimo_rt.model.scene import Scene, Weights
from optimo_rt.solver import workers
from optimo_rt.solver.dynamics import Dynamics
from optimo_rt.solver.local_edit import Cancelled, local_problem, moved_keys, refusal, reoptimize
from optimo_rt.solver.problem import Problem
from optimo_rt.solver.session import lower_thread_priority

KEY_EDITS = ("move key", "move keys", "scale keys")  # the undo steps that start a re-optimization
# The re-optimization runs at the UI's own priority: it is short (local_edit.MAX_EVALUATIONS trial
# points) and what the animator waits for; niced by 5 as the solver's worker, it took twice as long on
# a loaded machine (waving, load 7 on 2 cores: median 884 ms against 430 ms, benchmarks/live_edit.py).
LIVE_NICE = 0


@dataclass
class _Job:
    before: Scene  # the document before the edit: the ghost
    edited: Scene  # what the edit made: the document the result is for
    problem: Problem
    weights: Weights
    x: FloatArray | None = None
    error: str = ""
    cancelled: bool = False
    finished: threading.Event = field(default_factory=threading.Event)

    @property
    def done(self) -> bool:
        return self.finished.is_set()


class LiveMode:
    """The re-optimization after each key edit, its result and its ghost."""

    def __init__(self) -> None:
        self.enabled = False
        self.base: Scene | None = None  # the last live edit's original (the ghost), while it is shown
        self.landed = 0  # re-optimizations that became the document
        self._made = 0  # the document's steps made when last looked
        self._result: Scene | None = None  # the last re-optimization that became the document
        self._job: _Job | None = None
        self._dynamics: Dynamics | None = None  # the thread's physics model, reused while the rig stays
        self._lock = threading.Lock()

    def busy(self) -> bool:
        return self._job is not None

    def poll(self, document: Document, weights: Weights, run_active: bool) -> str:
        """Once a frame: make a finished re-optimization the document, start one after a new key
        edit. Returns a line for the status bar ("" when nothing happened)."""
        said = ""
        job = self._job
        if job is not None and (document.scene is not job.edited or run_active):
            job.cancelled = True  # the document moved on (an edit, an undo, a run): not its result
            self._job = None
        elif job is not None and job.done:
            self._job = None
            result = job.problem.apply(job.x, job.edited) if job.x is not None else None
            if job.error:
                said = f"live physics: {job.error}"
            elif result is not None and document.revise(job.edited, result):
                self.base, self._result = job.before, result
                self.landed += 1
                said = (
                    "live physics: the tangents near the moved keys re-optimized (the edit's own undo step)"
                )
        if self.base is not None and document.scene is not self._result:
            self.base = None  # the ghost lasts while the live edit's result is the document
        if document.made != self._made:
            self._made = document.made
            step = document.last_step()
            if self.enabled and not run_active and step is not None and step.label in KEY_EDITS:
                said = self._start(step.scene, document.scene, weights) or said
        return said

    def _start(self, before: Scene, edited: Scene, weights: Weights) -> str:
        problem = local_problem(edited, moved_keys(before, edited))
        why = refusal(problem)
        if why:
            return f"live physics: {why}"
        if self._job is not None:
            self._job.cancelled = True
        job = self._job = _Job(before, edited, problem, weights)
        workers.spawn("optimo-live", lambda: self._work(job), lambda: setattr(job, "cancelled", True))
        return ""

    def _work(self, job: _Job) -> None:
        lower_thread_priority(LIVE_NICE)
        with self._lock:  # one re-optimization at a time: they share the physics model
            try:
                dynamics = self._dynamics
                if dynamics is not None and not dynamics.compatible(job.problem.scene):
                    dynamics = None
                x, ev = reoptimize(job.problem, job.weights, dynamics, lambda: job.cancelled)
                self._dynamics = ev.dynamics
                job.x = x
            except Cancelled:
                pass
            except Exception as e:  # shown in the status bar, never a traceback in the editor
                job.error = f"{type(e).__name__}: {e}"
            finally:
                job.finished.set()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the re-optimization in hand ended (tests, benchmarks); whether it did."""
        job = self._job
        return job is None or job.finished.wait(timeout)

    def ghost(self, document: Scene) -> Scene | None:
        """The scene the last live edit started from, while its result is the ``document``."""
        return self.base if self.base is not None and document is self._result else None
