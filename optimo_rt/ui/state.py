"""Editor state, owned by the UI thread: the document, what the view shows, the optimizer run.

- ``Document`` (model/commands.py): the scene, its file and the undo stack.
- ``ViewState``: selection, time, playback, camera, scrub position: UI only, never saved.
- ``OptimizerRun``: one solver session and what the UI derived from it (its base scene, the heat
  band's fixed scale). The solver thread writes only the session's run state; the UI reads copies.

Nothing here calls imgui or GL, so the editor's logic is testable with no window.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from optimo_rt.errors import InputError
from optimo_rt.io.scenes import dumps_scene, load_scene, native_path, save_scene
from optimo_rt.model.commands import Document
from optimo_rt.model.curves import FloatArray
from optimo_rt.model.scene import ChannelRef, Kernel, Scene, Weights
from optimo_rt.model.terms import TermSpec
from optimo_rt.render.camera import OrbitCamera
from optimo_rt.solver.cost import Evaluation, Evaluator
from optimo_rt.solver.history import Iterate
from optimo_rt.solver.problem import Problem, build_problem
from optimo_rt.solver.process import ProcessSession
from optimo_rt.solver.session import Session, SessionStatus, SolverOptions, ThreadSession, check_problem_size
from optimo_rt.ui.curve_view import CurveViewState

AUTOSAVE_SECONDS = 20.0
MAX_DEFAULT_SELECTION = 8
FOLLOW_SECONDS = 1.0 / 12.0  # how often the view catches up with a running optimization


def autosave_path() -> Path:
    base = os.environ.get("XDG_STATE_HOME") or os.path.join(os.path.expanduser("~"), ".local", "state")
    return Path(base) / "optimo-rt" / "autosave.json"


@dataclass
class ViewState:
    selected: set[str] = field(default_factory=set)  # joints / IK handles whose curves are shown
    time: float = 1.0
    playing: bool = False
    loop: bool = True
    camera: OrbitCamera = field(default_factory=OrbitCamera)
    frame_request: bool = True  # frame the character on the next viewport draw
    scrub: int | None = None  # position in the iterate list being previewed; None = follow the run
    all_probes: bool = False
    show_ghost: bool = True
    show_torque: bool = False
    live_kernels: bool = True  # re-optimize while a kernel is dragged
    message: str = ""
    curves: CurveViewState = field(default_factory=CurveViewState)  # the curve editor: view, key selection


class OptimizerRun:
    """One optimization of the document's scene, steerable while it runs."""

    def __init__(
        self, scene: Scene, weights: Weights, options: SolverOptions | None = None, worker: str = "thread"
    ) -> None:
        """``worker``: "thread" (nlopt's C API on a thread of this process) or "process" (a child process)."""
        self.base = scene
        self.problem: Problem = build_problem(scene)
        self.session: Session = (
            ProcessSession(self.problem, weights, options)
            if worker == "process"
            else ThreadSession(self.problem, weights, options)
        )
        self.evaluator = Evaluator(self.problem, weights)  # UI thread's own, for the heat band
        self.original: Evaluation = self.evaluator.evaluate(self.problem.x0)
        # fixed colour scale while iterates stream in: the original motion's peak cost density
        peak = float(self.original.display().density.max())
        self.heat_scale = peak if peak > 0 else 1.0
        self.adopted_index: int | None = None
        self.settled = -1  # evaluation count when the UI last took the run's result (or overrode it)
        self.session.start()

    def status(self) -> SessionStatus:
        return self.session.status()

    def iterate_indices(self, all_probes: bool) -> np.ndarray:
        return self.session.history.indices(best_only=not all_probes)

    def iterate(self, index: int) -> Iterate:
        return self.session.history.get(index)

    def scene_of(self, index: int | None = None) -> Scene:
        """The base scene with an iterate's tangents (default: the best so far)."""
        it = self.session.history.best() if index is None else self.iterate(index)
        if it is None:
            return self.base
        return self.problem.apply(it.x).with_weights(self.session.status().weights)

    def close(self) -> None:
        self.session.close()


@dataclass
class HeatBand:
    """Per-sample cost of the scene on screen, for the band over the curve editor."""

    times: FloatArray
    cost: FloatArray  # weighted per-sample cost, N^2 m^2
    weight: FloatArray  # w(t)
    scale: float
    joint_torque: FloatArray  # (N, J) each joint's torque relative to its own peak (the viewport's tint)


class EditorState:
    """Everything the editor's windows read and change. UI thread only."""

    def __init__(self, scene: Scene, path: Path | None = None) -> None:
        self.document = Document(scene, path)
        self.view = ViewState(selected=self._default_selection(scene), time=scene.min_frame)
        self.run: OptimizerRun | None = None
        self.weights = scene.settings.weights
        self.options = SolverOptions()
        self.worker = "thread"
        self._heat_for: tuple[object, object] | None = None
        self._heat: HeatBand | None = None
        self._heat_eval: Evaluator | None = None
        self._last_autosave = time.monotonic()
        self._autosaved: Scene | None = scene
        self.pending_close = False
        self._shown_cache: tuple[OptimizerRun, int, Scene] | None = None
        self._shown_at = 0.0

    # -- what is shown ---------------------------------------------------------------------------
    @classmethod
    def _default_selection(cls, scene: Scene) -> set[str]:
        """Every animated joint of a small rig; of a large one (a glTF character), the first only:
        hundreds of curves with all their handles would bury the curve editor."""
        owners = cls._animated_owners(scene)
        return set(owners) if len(owners) <= MAX_DEFAULT_SELECTION else set(owners[:1])

    @staticmethod
    def _animated_owners(scene: Scene) -> list[str]:
        return sorted({r.owner_name(scene.rig) for r in scene.channel_refs() if scene.channel(r).animated})

    def shown(self) -> tuple[Scene, Iterate | None]:
        """The document, or the iterate on screen: the one scrubbed to, or the run's best while it runs.

        Scrubbing previews without touching the document.
        """
        run = self.run
        if run is None:
            return self.document.scene, None
        it: Iterate | None = None
        if self.view.scrub is not None:
            indices = run.iterate_indices(self.view.all_probes)
            if len(indices):
                k = int(np.clip(self.view.scrub, 0, len(indices) - 1))
                try:
                    it = run.iterate(int(indices[k]))
                except KeyError:
                    it = None
        elif run.status().state == "running":
            # the curves and the character follow the optimizer, refreshed at a pace the eye can follow
            # (every new best would mean re-sampling curves and re-costing the motion every frame)
            now = time.monotonic()
            cached = self._shown_cache
            if cached is not None and cached[0] is run and now - self._shown_at < FOLLOW_SECONDS:
                return cached[2], run.iterate(cached[1])
            it = run.session.history.best()
            self._shown_at = now
        if it is None:
            return self.document.scene, None
        cached = self._shown_cache
        if cached is None or cached[0] is not run or cached[1] != it.index:
            cached = (run, it.index, run.problem.apply(it.x))
            self._shown_cache = cached
        return cached[2], it

    def shown_scene(self) -> Scene:
        return self.shown()[0]

    def shown_channels(self) -> list[ChannelRef]:
        scene = self.document.scene
        return [
            r
            for r in scene.channel_refs()
            if scene.channel(r).animated and r.owner_name(scene.rig) in self.view.selected
        ]

    def heat_band(self) -> HeatBand | None:
        """The weighted per-sample cost of what is on screen (recomputed only when that changes)."""
        scene, it = self.shown()
        if self.document.in_gesture and self._heat is not None:
            return self._heat  # a drag in progress: the band catches up when it ends
        what: object = (id(self.run), it.index) if it is not None else scene
        key = (what, self.weights)
        # an iterate index or the very scene object (a Scene compares field by field: far too slow here)
        same = self._heat_for is not None and (
            self._heat_for[0] is key[0] or (isinstance(key[0], tuple) and self._heat_for[0] == key[0])
        )
        if same and self._heat_for is not None and self._heat_for[1] == key[1]:
            return self._heat
        run = self.run
        if it is not None and run is not None:
            run.evaluator.set_weights(self.weights)
            result = run.evaluator.evaluate(it.x)
        else:
            problem = build_problem(scene.with_weights(self.weights))
            if problem.n == 0:
                return None
            result = self._evaluator_for(problem).evaluate(problem.x0)
        shown = result.display()  # the quadrature's nodes as means over the display cells
        scale = run.heat_scale if run is not None else float(shown.density.max()) or 1.0
        self._heat = HeatBand(shown.times, shown.density, shown.weight, scale, shown.relative_joint_torque())
        self._heat_for = key
        return self._heat

    def _evaluator_for(self, problem: Problem) -> Evaluator:
        """An evaluator for hand-edited scenes, reusing the MuJoCo model while the rig stays the same."""
        dynamics = None
        old = self._heat_eval
        if old is not None and old.dynamics.compatible(problem.scene):
            dynamics = old.dynamics
        ev = Evaluator(problem, self.weights, dynamics=dynamics)
        self._heat_eval = ev
        return ev

    # -- edits -----------------------------------------------------------------------------------
    def edit(self, scene: Scene, label: str) -> None:
        """A hand edit: the animator takes over, so a running optimization stops first."""
        self._take_over()
        self.document.push(scene, label)

    def preview_edit(self, scene: Scene) -> None:
        self._take_over()
        self.document.preview(scene)

    def _take_over(self) -> None:
        """Stop a running optimization without adopting it: the hand edit wins (Adopt still can).

        The edit starts from what is on screen (the run's best, or the iterate scrubbed to), so the
        preview gives way to the document from here on.
        """
        self.view.scrub = None
        run = self.run
        if run is not None and run.status().state == "running":
            run.session.stop()
            run.session.finished(30.0)
            run.settled = run.status().evaluations

    def undo(self) -> None:
        self.stop_optimization()
        self.document.undo()

    def redo(self) -> None:
        self.stop_optimization()
        self.document.redo()

    def set_weights(self, weights: Weights, live: bool = True) -> None:
        """New weights; with ``live`` an existing run re-optimizes from its best (warm restart)."""
        if weights == self.weights:
            return
        self.weights = weights
        if live and self.run is not None:
            self.view.scrub = None
            self.run.session.set_weights(weights)

    def add_kernel(self, center: float, sigma: float = 3.0) -> None:
        self.set_weights(
            replace(self.weights, kernels=(*self.weights.kernels, Kernel(center, sigma))), live=False
        )

    def remove_kernel(self, k: int) -> None:
        kernels = list(self.weights.kernels)
        del kernels[k]
        self.set_weights(replace(self.weights, kernels=tuple(kernels)), live=self.view.live_kernels)

    def set_terms(self, terms: tuple[TermSpec, ...], label: str = "edit cost terms") -> None:
        """The scene's cost terms (an undoable edit; the next optimization uses them)."""
        scene = self.document.scene
        self.edit(replace(scene, settings=replace(scene.settings, terms=terms)), label)

    # -- optimizer -------------------------------------------------------------------------------
    def optimize(self) -> None:
        """Optimize the tangents of the selected joints (the hierarchy's selection) from the document."""
        self.stop_optimization()
        self.document.end_gesture()
        animated = set(self._animated_owners(self.document.scene))
        chosen = self.view.selected & animated
        if not chosen:
            self.view.message = "select the joints to optimize in the hierarchy first"
            return
        if self.run is not None:
            self.run.close()
        scene = self.document.scene.with_weights(self.weights)
        selected = () if chosen == animated else tuple(sorted(chosen))
        scene = replace(scene, settings=replace(scene.settings, selected=selected))
        try:
            check_problem_size(build_problem(scene), self.options)
        except InputError as e:
            self.view.message = e.message
            return
        self.run = OptimizerRun(scene, self.weights, self.options, self.worker)
        self.view.scrub = None

    def stop_optimization(self) -> None:
        if self.run is not None and self.run.status().state == "running":
            self.run.session.stop()
            self.run.session.finished(5.0)
            self.poll()

    def poll(self) -> None:
        """Called every frame: adopt a finished run's best into the document (one undo step)."""
        run = self.run
        if run is None:
            return
        st = run.status()
        if st.state == "failed":
            self.view.message = "optimization failed: " + st.error.splitlines()[0]
            self.run = None
            return
        if st.state == "finished" and run.settled != st.evaluations and self.view.scrub is None:
            run.settled = st.evaluations
            run.adopted_index = st.best_index
            self.document.amend(run.scene_of(), "optimize", tag=run)
            self.view.message = (
                f"optimized: cost {st.best_total:.4g}, {st.evaluations} evaluations ({st.stopped_reason})"
            )

    def adopt(self) -> None:
        """Make the previewed iterate (or the best) the document: one undo step."""
        run = self.run
        if run is None:
            return
        self.stop_optimization()
        indices = run.iterate_indices(self.view.all_probes)
        index = None
        if self.view.scrub is not None and len(indices):
            index = int(indices[int(np.clip(self.view.scrub, 0, len(indices) - 1))])
        scene = run.scene_of(index)
        run.adopted_index = index if index is not None else run.status().best_index
        run.settled = run.status().evaluations
        self.document.push(scene, f"adopt iterate {run.adopted_index}")
        self.view.scrub = None

    def revert(self) -> None:
        """Back to the motion before the optimization (undoable)."""
        run = self.run
        if run is None:
            return
        self.stop_optimization()
        run.settled = run.status().evaluations
        self.document.push(run.base, "revert optimization")
        self.view.scrub = None

    # -- files -----------------------------------------------------------------------------------
    def open(self, path: Path) -> None:
        scene = load_scene(path)
        self.close_run()
        self.document.replace_all(scene, native_path(path))
        self.weights = scene.settings.weights
        self.view = ViewState(selected=self._default_selection(scene), time=scene.min_frame)

    def save(self, path: Path | None = None) -> Path:
        target = path or self.document.path
        if target is None:
            raise ValueError("no file name yet: use Save As")
        scene = self.document.scene.with_weights(self.weights)
        save_scene(scene, target)
        self.document.scene = scene
        self.document.mark_saved(Path(target))
        return Path(target)

    def autosave(self, force: bool = False) -> bool:
        """Write the document to the autosave file when it changed (every AUTOSAVE_SECONDS)."""
        now = time.monotonic()
        if not force and now - self._last_autosave < AUTOSAVE_SECONDS:
            return False
        self._last_autosave = now
        if self.document.scene is self._autosaved or not self.document.dirty:
            return False
        path = autosave_path()
        path.parent.mkdir(parents=True, exist_ok=True)
        from optimo_rt.io.atomic import write_text_atomic

        write_text_atomic(path, dumps_scene(self.document.scene.with_weights(self.weights)))
        self._autosaved = self.document.scene
        return True

    def close_run(self) -> None:
        if self.run is not None:
            self.run.close()
            self.run = None


def recover_autosave() -> Scene | None:
    """The autosaved scene left by a session that did not end cleanly, if any."""
    path = autosave_path()
    if not path.exists():
        return None
    try:
        return load_scene(path)
    except Exception:
        return None


def clear_autosave() -> None:
    try:
        autosave_path().unlink()
    except FileNotFoundError:
        pass
