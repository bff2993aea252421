"""The document and its one undo stack. Every edit is a new immutable Scene pushed with a label.

A drag gesture is one step: the editor shows the edited scene while the gesture lasts
(``preview``) and pushes once when it ends (``commit``). An optimization's adoption is one step; a
live re-optimization of the same run amends that step instead of piling up new ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from optimo_rt.model.scene import Scene


def same_document(a: Scene, b: Scene) -> bool:
    """Whether ``b`` is ``a`` again: the same motion (the same rig and original, by identity: an edit
    of the motion makes new ones) and equal settings, range and names (compared by value)."""
    return (
        a.rig is b.rig
        and a.original is b.original
        and (a.min_frame, a.max_frame, a.fps, a.name, a.character)
        == (b.min_frame, b.max_frame, b.fps, b.name, b.character)
        and a.settings == b.settings
    )


@dataclass(frozen=True)
class Step:
    scene: Scene
    label: str
    tag: object = None  # what made the step (an optimization run), so it can be amended


@dataclass
class Document:
    """The scene being edited, its file and its history. UI thread only."""

    scene: Scene
    path: Path | None = None
    _undo: list[Step] = field(default_factory=list)
    _redo: list[Step] = field(default_factory=list)
    _saved: Scene | None = None
    _gesture: Scene | None = None  # the scene before the drag in progress
    _gesture_label: str = ""  # what the gesture does, when the code that started it named it
    _made: int = 0  # steps made so far (undo and redo make none)

    def __post_init__(self) -> None:
        self._saved = self.scene

    @property
    def dirty(self) -> bool:
        return self.scene is not self._saved

    def mark_saved(self, path: Path | None = None) -> None:
        if path is not None:
            self.path = path
        self._saved = self.scene

    def mark_unsaved(self) -> None:
        """The file on disk (if any) does not hold this scene (a recovered autosave)."""
        self._saved = None

    def push(self, scene: Scene, label: str, tag: object = None) -> None:
        """Make ``scene`` the document, undoable as one step named ``label``."""
        self.end_gesture()
        if scene is self.scene:
            return
        self._undo.append(Step(self.scene, label, tag))
        self._redo.clear()
        self._made += 1
        self.scene = scene

    def amend(self, scene: Scene, label: str, tag: object) -> None:
        """Replace the last step's result (and name) if it came from ``tag``; else push a new step."""
        self.end_gesture()
        if self.undo_tag() is tag and tag is not None and not self._redo:
            self._undo[-1] = replace(self._undo[-1], label=label)
            self.scene = scene
            return
        self.push(scene, label, tag)

    def preview(self, scene: Scene, label: str = "") -> None:
        """Show an edit in progress (a drag): one step when :meth:`end_gesture` comes. ``label`` names
        the step (else :meth:`end_gesture`'s label does)."""
        if self._gesture is None:
            self._gesture = self.scene
            self._gesture_label = label
        self.scene = scene

    def end_gesture(self, label: str = "drag") -> None:
        if self._gesture is None:
            return
        before, self._gesture = self._gesture, None
        if before is self.scene:
            return
        if same_document(before, self.scene):  # dragged away and back: no step, the very scene it began
            self.scene = before
            return
        self._undo.append(Step(before, self._gesture_label or label))
        self._redo.clear()
        self._made += 1

    @property
    def in_gesture(self) -> bool:
        return self._gesture is not None

    @property
    def made(self) -> int:
        """How many steps were made (a new one each edit; undo and redo make none)."""
        return self._made

    def last_step(self) -> Step | None:
        """The step undo would take back (its ``scene`` is the document before it)."""
        return self._undo[-1] if self._undo else None

    def revise(self, made: Scene, scene: Scene) -> bool:
        """Make ``scene`` the last step's outcome if the document is still ``made`` (what the step
        made) and no gesture or redo is pending: the step and its revision are one undo step (the live
        re-optimization of an edit). Returns whether it did."""
        if self._gesture is not None or self._redo or not self._undo or self.scene is not made:
            return False
        self.scene = scene
        return True

    def undo(self) -> bool:
        self.end_gesture()
        if not self._undo:
            return False
        step = self._undo.pop()
        self._redo.append(Step(self.scene, step.label, step.tag))
        self.scene = step.scene
        return True

    def redo(self) -> bool:
        self.end_gesture()
        if not self._redo:
            return False
        step = self._redo.pop()
        self._undo.append(Step(self.scene, step.label, step.tag))
        self.scene = step.scene
        return True

    def undo_label(self) -> str | None:
        return self._undo[-1].label if self._undo else None

    def undo_tag(self) -> object:
        """What made the last step (see :meth:`amend`), None for a plain edit or no step."""
        return self._undo[-1].tag if self._undo else None

    def redo_label(self) -> str | None:
        return self._redo[-1].label if self._redo else None

    def replace_all(self, scene: Scene, path: Path | None) -> None:
        """A newly opened document: no history."""
        self.scene = scene
        self.path = path
        self._undo.clear()
        self._redo.clear()
        self._gesture = None
        self._saved = scene
