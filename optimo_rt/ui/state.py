"""The editor's state, as the windows see it: a facade over the pieces that own it.

- ``DocumentController`` (ui/document_controller.py): the scene, its file and the undo stack; every
  change of the scene (edits, cost terms, weights and kernels) is one of its commands.
- ``RunView`` (ui/run_view.py): the optimizer run, the iterate on screen, when results are taken.
- ``HeatBandCache`` (ui/heat_band.py): the heat band and its fixed scale per document.
- ``FileController`` (ui/files.py): open, save, the autosave and crash recovery.
- ``ViewState``: selection, time, playback, camera: UI only, never saved.

Nothing here calls imgui or GL, so the editor's logic is testable with no window. UI thread only.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from optimo_rt.model.builtin import BUILTIN, DEFAULT
from optimo_rt.model.commands import Document
from optimo_rt.model.contacts import Contacts, default_contact_points, detect_schedule, ground_under
from optimo_rt.model.key_reduction import ReductionReport, reduce_keys_report
from optimo_rt.model.scene import ChannelRef, Kernel, Scene, Weights
from optimo_rt.model.terms import TermSpec
from optimo_rt.render.camera import OrbitCamera
from optimo_rt.solver.history import Iterate
from optimo_rt.solver.process import prestart as prestart_worker
from optimo_rt.solver.session import AUTO, SolverOptions
from optimo_rt.solver.vocabulary import DEFAULT_WORKER, Worker
from optimo_rt.ui.algorithm_choice import fallback_note, refusal
from optimo_rt.ui.animations import Animations
from optimo_rt.ui.curve_view import CurveViewState
from optimo_rt.ui.document_controller import DocumentController
from optimo_rt.ui.files import FileController, import_note
from optimo_rt.ui.heat_band import HeatBand, HeatBandCache, PreparedScale
from optimo_rt.ui.limits_view import LimitsCache
from optimo_rt.ui.live_mode import LiveMode
from optimo_rt.ui.optimize_set import animated_owners, optimized_owners
from optimo_rt.ui.plausibility_view import PlausibilityCache
from optimo_rt.ui.residual_view import ResidualCache, ResidualStrip
from optimo_rt.ui.run_view import FOLLOW_SECONDS, OptimizerRun, RunView
from optimo_rt.ui.scene_edits import edit_scene

if TYPE_CHECKING:  # its prompt draws with imgui; nothing here does
    from optimo_rt.ui.open_progress import OpenedScene

__all__ = ["FOLLOW_SECONDS", "EditorState", "HeatBand", "OptimizerRun", "ViewState"]

MAX_DEFAULT_SELECTION = 8
UNTITLED = "untitled"  # a new document's name (File > New): Save as proposes untitled.json


FrameRequest = Literal["clip", "pose"]  # what the viewport frames next


@dataclass
class ViewState:
    selected: set[str] = field(default_factory=set)  # joints / IK handles whose curves are shown
    time: float = 1.0
    playing: bool = False
    loop: bool = True
    camera: OrbitCamera = field(default_factory=OrbitCamera)
    # frame the character on the next viewport draw: over its clip (a new character), or its pose now (F)
    frame_request: FrameRequest | None = "clip"
    show_ghost: bool = True
    show_torque: bool = False
    show_physics: bool = True  # a free root's centre of mass path and ballistic arcs in the viewport
    live_kernels: bool = True  # re-optimize while a kernel is dragged
    curves: CurveViewState = field(default_factory=CurveViewState)  # the curve editor: view, key selection
    _message: str = ""
    said_on: object = None  # the document the message was said of (the status bar drops it after a change)

    @property
    def message(self) -> str:
        """The status bar's line (the last thing said to the animator)."""
        return self._message

    @message.setter
    def message(self, text: str) -> None:
        self._message = text
        self.said_on = None  # stamped with the document by the next status line drawn


class EditorState:
    """Everything the editor's windows read and change. UI thread only. The windows read the run's
    state from ``runs`` (what is on screen, what the document holds of the run); they change the run
    and the document only through the methods here."""

    def __init__(
        self,
        scene: Scene,
        path: Path | None = None,
        source: Path | None = None,
        worker: Worker = DEFAULT_WORKER,
    ) -> None:
        """``path``: the document's own file; ``source``: the file it was imported from (if another);
        ``worker``: where its runs' solver runs."""
        self.doc = DocumentController(scene, path, source)
        self.runs = RunView(self.doc, self._say, lambda: self.view.message)
        self.heat = HeatBandCache(scene)
        self.limits = LimitsCache()  # the limits of the motion on screen (the curve editor's bands)
        self.plausibility = PlausibilityCache()  # its plausibility report (the panel, the highlights)
        self.residual = ResidualCache()  # a free root's residual strip under the heat band
        self.notes: list[str] = []  # warnings for the animator not yet dismissed (an import's, an autosave's)
        self.import_notes: list[str] = []  # the document's import warnings, kept to be read again
        self.files = FileController(self.doc, self.notes.append)
        self.view = self._fresh_view(scene)
        self.options = SolverOptions(algorithm=AUTO)  # the fastest that takes the scene (the panel says)
        self.worker = worker
        self.pending_close = False
        self.live = LiveMode()  # opt-in: the tangents near moved keys re-optimized on release
        self.animations = Animations()  # a glTF document's animations (File > Animation chooses one)

    # -- the pieces' state, as the windows read it ---------------------------------------------------
    @property
    def document(self) -> Document:
        return self.doc.document

    @property
    def run(self) -> OptimizerRun | None:
        return self.runs.run

    @property
    def weights(self) -> Weights:
        """The document's steering settings (its scene's weights)."""
        return self.doc.weights

    @property
    def message(self) -> str:
        return self.view.message

    @message.setter
    def message(self, text: str) -> None:
        self.view.message = text

    def _say(self, text: str) -> None:
        self.view.message = text

    def status_message(self) -> str:
        """The message as the status bar shows it: only while the document is the one it was said of
        ("optimized", "saved"... say nothing of a document edited since)."""
        view = self.view
        if view.said_on is None:
            view.said_on = self.doc.scene
        return view.message if view.said_on is self.doc.scene else ""

    def _fresh_view(self, scene: Scene) -> ViewState:
        """The views of a new document: its own range, time, selection (the joints it optimized)."""
        chosen = set(scene.settings.selected) & set(self._animated_owners(scene))
        return ViewState(selected=chosen or self._default_selection(scene), time=scene.min_frame)

    def new_document(self, prepared: PreparedScale | None = None) -> None:
        """After open or recovery: every panel shows the new document (range, selection, band);
        ``prepared``: its heat band's scale, evaluated while it was opened."""
        scene = self.doc.scene
        self.runs.close()
        # the replaced document's import notes go with it (unread ones too: a recovery replaced the file)
        self.notes = [n for n in self.notes if n not in self.import_notes]
        self.import_notes = []
        self.heat.reset(self.doc.opened, prepared)
        self.view = self._fresh_view(scene)
        self.animations = Animations()  # a file opened says which it has (after this)

    # -- what is shown ---------------------------------------------------------------------------
    @classmethod
    def _default_selection(cls, scene: Scene) -> set[str]:
        """Every animated joint of a small rig; of a large one (a glTF character), the first only:
        hundreds of curves with all their handles would bury the curve editor."""
        owners = cls._animated_owners(scene)
        return set(owners) if len(owners) <= MAX_DEFAULT_SELECTION else set(owners[:1])

    @staticmethod
    def _animated_owners(scene: Scene) -> list[str]:
        return animated_owners(scene)

    def shown(self) -> tuple[Scene, Iterate | None]:
        return self.runs.shown()

    def shown_scene(self) -> Scene:
        return self.runs.shown()[0]

    def shown_channels(self) -> list[ChannelRef]:
        scene = self.document.scene
        return [
            r
            for r in scene.channel_refs()
            if scene.channel(r).animated and r.owner_name(scene.rig) in self.view.selected
        ]

    def heat_band(self) -> HeatBand | None:
        """The weighted per-sample cost of what is on screen, on the document's fixed scale."""
        if self.document.in_gesture and self.heat.last() is not None:
            return self.heat.last()  # a drag in progress: the band catches up when it ends
        scene, it = self.shown()
        run = self.run
        landed = self.runs.landed() if it is None else None
        if landed is not None:
            it = landed  # the document is that iterate of the run: its band, and from the cache's thread
        if it is not None and run is not None and run.problem is not None:
            # following a running run (or a result just landed): each new iterate's band comes from the
            # cache's own thread, the band on screen stays until it is ready
            following = landed is not None or (self.runs.following() and self.runs.running())
            return self.heat.band(scene, self.weights, (run, it.index, run.problem, it.x), wait=not following)
        return self.heat.band(scene, self.weights)

    def residual_strip(self) -> ResidualStrip | None:
        """The residual of the motion on screen (a free root's), kept while a drag is in progress and
        while a run runs (each iterate would cost the UI thread an evaluation: the strip catches up
        when the run ends)."""
        return self.residual.strip(self.shown_scene(), hold=self.document.in_gesture or self.runs.running())

    # -- edits -----------------------------------------------------------------------------------
    def set_contacts(self, contacts: Contacts, label: str, gesture: bool = False) -> None:
        """The document's contacts (their schedule: the contact bars), one undo step (``gesture``: part
        of a drag, one step when it ends). A run already going keeps the schedule it started with."""
        edit_scene(self, lambda s: replace(s, settings=replace(s.settings, contacts=contacts)), label,
                   gesture)  # fmt: skip

    def detect_contacts(self) -> None:
        """Contact points at the feet's corners and their schedule detected from the motion on screen
        (one undo step); the ground, where the scene had no contacts, under the lowest any of them comes
        (:func:`optimo_rt.model.contacts.ground_under`)."""
        scene = self.shown_scene()
        old = scene.settings.contacts
        points = default_contact_points(scene)
        if not points:
            self.message = "no foot to put contacts on (no joint named for a toe, foot or ankle, no leaf)"
            return
        ground = old.ground_height if old.points else ground_under(scene, points)
        found = Contacts(points, (), ground, old.friction)
        measured = replace(scene, settings=replace(scene.settings, contacts=found))
        detected = found.with_schedule(detect_schedule(measured, points))
        self.set_contacts(detected, "detect contacts")
        spans = sum(len(s) for s in detected.intervals)
        self.message = f"{len(points)} contact points, {spans} contacts found (ground at {ground:.3g} units)"

    def edit(self, scene: Scene, label: str) -> None:
        """A hand edit: what is on screen becomes the document first (a running run's own undo step)."""
        self.runs.take_over()
        self.doc.push(scene, label)

    def reduce_keys(self, tolerance_deg: float) -> ReductionReport:
        """Refit every curve on screen to few keys within ``tolerance_deg`` (one undo step; none when no
        key could go): for baked or captured motion, whose key on every frame leaves the optimizer nothing."""
        scene, report = reduce_keys_report(self.shown_scene(), tolerance_deg)
        if report.keys_after < report.keys_before:
            self.edit(scene, f"reduce keys ({tolerance_deg:g} deg)")
        return report

    def preview_edit(self, scene: Scene, label: str = "") -> None:
        self.runs.take_over()
        self.doc.preview(scene, label)

    def end_frame(self, any_item_active: bool) -> None:
        """After the windows drew: a gesture whose widget was let go is committed (one undo step)."""
        self.doc.settle(any_item_active)

    def undo(self) -> None:
        """Undo the last step; while a run is live, undo cancels it (its result is not taken)."""
        if self.runs.cancel():
            self.message = "optimization cancelled: the motion is as before it"
            return
        label = self.document.undo_label()
        if self.doc.undo():
            self.message = f"undo: {label}"  # as a graph editor's command line names what it undid

    def redo(self) -> None:
        self.runs.cancel()
        label = self.document.redo_label()
        if self.doc.redo():
            self.message = f"redo: {label}"

    def set_weights(self, weights: Weights, live: bool = True, gesture: bool = True) -> None:
        """New steering settings (a document command; ``gesture``: part of a drag, one step on release).
        Only the document changes, unless a run is running and ``live``: it then re-optimizes from its
        best (a new generation; a drag's changes throttled, the last on release). Never starts a run."""
        if not self.doc.set_weights(weights, gesture):
            return
        if live:
            self.runs.steer(weights, drag=gesture)

    def end_gesture(self, label: str = "drag") -> None:
        """A drag's widget was let go: its one undo step (and its last steering goes to a running run)."""
        self.doc.end_gesture(label)

    def add_kernel(self, center: float, sigma: float = 3.0) -> None:
        """One undo step; a running run re-optimizes under it (a new generation) when kernels steer live,
        as moving or removing one does: the panel's numbers are then all of the document's objective."""
        kernels = (*self.weights.kernels, Kernel(center, sigma))
        self.set_weights(replace(self.weights, kernels=kernels), live=self.view.live_kernels, gesture=False)

    def remove_kernel(self, k: int) -> None:
        kernels = list(self.weights.kernels)
        del kernels[k]
        self.set_weights(replace(self.weights, kernels=tuple(kernels)), live=self.view.live_kernels,
                         gesture=False)  # fmt: skip

    def set_terms(self, terms: tuple[TermSpec, ...], label: str = "edit cost terms") -> None:
        """The scene's cost terms (an undoable edit; the next optimization uses them)."""
        self.runs.take_over()
        self.doc.set_terms(terms, label)

    # -- optimizer -------------------------------------------------------------------------------
    def optimize(self) -> None:
        """Optimize the tangents of the document's optimized joints (``Settings.selected``: the
        hierarchy's "opt" column; empty = every animated joint) from the document; the run is set up off
        the UI thread."""
        self.runs.take_over()
        scene = self.document.scene
        if not optimized_owners(scene):
            self.message = "mark the joints to optimize in the hierarchy's opt column first"
            return
        self.runs.start(scene, self.options, self.worker, self.heat.physics_copy(scene))

    def stop_optimization(self) -> None:
        """Stop the run (returns at once); its best becomes the document when the worker has ended."""
        self.runs.stop()

    def restart_optimization(self) -> None:
        """The running optimizer starts over from its best (a new generation)."""
        self.runs.restart()

    def preview(self, position: int | None) -> None:
        """Preview the iterate at ``position`` in the iterate list (None: follow the run again)."""
        self.runs.scrub = position

    def poll(self) -> None:
        """Called every frame: adopt a finished run's best into the document (one undo step); with the
        solver in a child process, one is kept started for the next run while none runs."""
        self.runs.poll()
        run = self.run
        if run is not None and run.fell_back_from and self.options.algorithm == run.fell_back_from:
            self._choose_auto(run.algorithm_note)  # the run went on with Auto: the box says so too
        if self.worker == "process" and not self.runs.running():
            prestart_worker()
        said = self.live.poll(self.document, self.weights, self.runs.running())
        if said:
            self.message = said

    def ghost(self) -> Scene | None:
        """What the ghost shows: a run's original motion, else the last live edit's (ui/live_mode.py)."""
        return self.run.base if self.run is not None else self.live.ghost(self.document.scene)

    def adopt(self) -> None:
        self.runs.adopt()

    def revert(self) -> None:
        self.runs.revert()

    def resolve_revert(self, discard_edits: bool | None) -> None:
        """The animator's answer to a Revert that meets later hand edits (see RunView.resolve_revert)."""
        self.runs.resolve_revert(discard_edits)

    def close_run(self) -> None:
        self.runs.close()

    # -- files -----------------------------------------------------------------------------------
    def open(self, path: Path) -> None:
        """Open ``path`` as the document (InputError when it cannot be read; the old one stays)."""
        warnings = self.files.open(path)
        self._opened(path, warnings, animations=Animations.of(path, None))

    def new_scene(self) -> None:
        """File > New: the default character (the waving figure) as a new, untitled document."""
        self.files.new(replace(BUILTIN[DEFAULT](), name=UNTITLED))
        self.new_document()
        self.message = "new scene (untitled): the default character"

    def take_opened(self, opened: OpenedScene) -> None:
        """Make a scene opened on a thread (ui/open_progress.py) the document, its heat band's scale
        already evaluated."""
        self.files.take(opened.path, opened.scene, opened.target)
        self._opened(opened.path, opened.warnings, opened.prepared, opened.animations)

    def _opened(
        self,
        path: Path,
        warnings: list[str],
        prepared: PreparedScale | None = None,
        animations: Animations | None = None,
    ) -> None:
        self.new_document(prepared)
        self.animations = animations or Animations()
        self.import_notes = [import_note(path, w) for w in warnings]
        self.notes.extend(self.import_notes)
        self.message = f"opened {path.name}"
        if warnings:
            self.message = f"opened {path.name} with {len(warnings)} import warning(s)"
        if self.animations.choice():
            count = len(self.animations.names)
            self.message += f"; animation {self.animations.chosen!r} of {count} (File > Animation: another)"
        why = refusal(prepared.problem, self.options.algorithm) if prepared is not None else ""
        if why:  # the algorithm chosen for the last document cannot run this one
            self._choose_auto(f"{self.message}; {fallback_note(self.options.algorithm, why)}")

    def _choose_auto(self, note: str) -> None:
        """The chosen algorithm cannot run the document: Auto is the choice, and the status bar says why."""
        self.options = replace(self.options, algorithm=AUTO)
        self.message = note

    def show_import_notes(self) -> None:
        """Show the document's import warnings again (the prompt that lists them)."""
        self.notes = [*self.import_notes, *(n for n in self.notes if n not in self.import_notes)]

    def save(self, path: Path | None = None) -> Path:
        return self.files.save(path)

    def autosave(self, force: bool = False) -> bool:
        return self.files.autosave(force)
