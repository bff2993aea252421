"""The document controller: the only code that changes the document (model/commands.py).

Everything the animator changes in the scene goes through here as a command: hand edits, cost terms
and the steering settings (global and per-joint weights, kernels), which live in the scene's
settings. So undo, redo, the dirty mark, autosave and recovery cover them all. A drag is one command:
it previews while it lasts and becomes one undo step on release. UI thread only; no imgui here.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from optimo_rt.io.scenes import BUILTIN_PREFIX
from optimo_rt.model.commands import Document
from optimo_rt.model.scene import Scene, Weights
from optimo_rt.model.terms import TermSpec


def weights_label(old: Weights, new: Weights) -> str:
    """The undo step's name for a change of the steering settings."""
    if old.kernels != new.kernels:
        if len(new.kernels) > len(old.kernels):
            return "add kernel"
        return "remove kernel" if len(new.kernels) < len(old.kernels) else "move kernel"
    if dict(old.joint_regularization) != dict(new.joint_regularization):
        return "joint weight"
    return "regularization"


def is_builtin(path: Path) -> bool:
    """Whether ``path`` names a scene embedded in the package (``builtin:NAME``), also as a path made
    absolute against some folder (as older autosaves recorded it): no file is behind it."""
    return str(path).startswith(BUILTIN_PREFIX) or path.name.startswith(BUILTIN_PREFIX)


class DocumentController:
    def __init__(self, scene: Scene, path: Path | None = None, source: Path | None = None) -> None:
        """``source``: the file the scene was read from when that is not its own file (an import)."""
        self.document = Document(scene, path)
        self.opened = scene  # the document as it was opened (its motion sets the heat band's scale)
        self.source = source or path  # where it came from: Save as starts beside it

    @property
    def scene(self) -> Scene:
        return self.document.scene

    @property
    def weights(self) -> Weights:
        return self.document.scene.settings.weights

    # -- commands ----------------------------------------------------------------------------------
    def push(self, scene: Scene, label: str) -> None:
        self.document.push(scene, label)

    def amend(self, scene: Scene, label: str, tag: object) -> None:
        self.document.amend(scene, label, tag)

    def preview(self, scene: Scene, label: str = "") -> None:
        self.document.preview(scene, label)

    def end_gesture(self, label: str = "drag") -> None:
        self.document.end_gesture(label)

    def settle(self, gesture_active: bool) -> None:
        """End of a UI frame: a gesture whose widget was let go (no item active) becomes its undo step."""
        if self.document.in_gesture and not gesture_active:
            self.document.end_gesture()

    def set_weights(self, weights: Weights, gesture: bool = True) -> bool:
        """The scene's steering settings. ``gesture``: part of a drag (one step on release); else one
        step now. Returns whether anything changed."""
        old = self.weights
        if weights == old:
            return False
        scene = self.scene.with_weights(weights)
        label = weights_label(old, weights)
        if gesture:
            self.document.preview(scene, label)
        else:
            self.document.push(scene, label)
        return True

    def set_terms(self, terms: tuple[TermSpec, ...], label: str) -> None:
        scene = self.scene
        self.document.push(replace(scene, settings=replace(scene.settings, terms=terms)), label)

    def undo(self) -> bool:
        return self.document.undo()

    def redo(self) -> bool:
        return self.document.redo()

    # -- documents ---------------------------------------------------------------------------------
    def replace_document(
        self, scene: Scene, path: Path | None, saved: bool = True, source: Path | None = None
    ) -> None:
        """A new document (no history). ``saved``: it equals its file (False: recovered work);
        ``source``: the file it was read from, when not ``path`` (an import)."""
        self.document.replace_all(scene, path)
        self.opened = scene
        source = source or path
        self.source = None if source is None or is_builtin(source) else source  # no file behind it
        if not saved:
            self.document.mark_unsaved()

    def saved_as(self, scene: Scene, path: Path) -> None:
        """The document was written to ``path`` (``scene`` is what was written: the current one)."""
        if scene is self.document.scene:
            self.document.mark_saved(path)
            self.source = path

    def folder(self) -> Path | None:
        """The folder of the document's file, else of the file it was imported from (where Open and
        Save as start); None for a new or built-in scene."""
        for p in (self.document.path, self.source):
            if p is not None and not is_builtin(p) and p.parent.is_dir():
                return p.parent.resolve()
        return None

    def save_suggestion(self) -> Path:
        """The name Save as proposes: the document's own file; else, beside the file it was imported
        from, that file's name as a scene (never the imported file itself: an OptiMo .json gets a
        suffix); else the scene's name (in the folder the browser is in)."""
        path, source = self.document.path, self.source
        if path is not None:
            return path
        if source is not None:
            named = source.with_suffix(".json")
            return named if named != source else source.with_name(f"{source.stem}-optimo-rt.json")
        return Path(f"{self.scene.name or 'scene'}.json")
