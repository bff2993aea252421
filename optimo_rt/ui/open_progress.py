"""Opening a scene file off the UI thread: reading it and evaluating its motion for the heat band's
scale (the first frame of a mocap clip's document needs that: seconds for 60,000 keys) run on a
thread of their own while the editor keeps drawing, with a progress prompt naming the step in hand.

The old document stays until the new one is ready; the UI thread takes the result (one call, when
``done()``), so nothing the windows read changes under them. Cancel drops the result: the thread
finishes its step and its work is thrown away. The prompt is drawn by :func:`progress_prompt`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from imgui_bundle import imgui

from optimo_rt.errors import InputError
from optimo_rt.model.scene import Scene
from optimo_rt.solver import workers
from optimo_rt.solver.dynamics import Dynamics
from optimo_rt.ui.animations import Animations
from optimo_rt.ui.heat_band import PREPARE_STAGES, PreparedScale, prepare_scale

STAGES = ("reading the file", *PREPARE_STAGES)
PROMPT = "Opening"
Loader = Callable[[Path, str | None], tuple[Scene, Path | None, list[str]]]  # FileController.load


class _Cancelled(Exception):
    pass


@dataclass(frozen=True)
class OpenedScene:
    """A scene file read, with what its document needs first."""

    path: Path
    scene: Scene
    target: Path | None  # where Save writes it back (None: an import, Save as asks)
    warnings: list[str]
    prepared: PreparedScale  # its original motion evaluated: the heat band's scale
    animations: Animations  # a glTF's animations (the one read among them); none for other files


class SceneOpening:
    """One file being opened on a thread. UI thread: ``progress``, ``done``, ``take``, ``cancel``."""

    def __init__(
        self,
        path: Path,
        load: Loader,
        physics: Callable[[Scene], Dynamics | None],
        animation: str | None = None,
    ) -> None:
        """``load``: reads a scene (InputError / OSError); ``physics``: a physics model of the thread's
        own for a scene's rig, where one is at hand (the heat band's copy), else None; ``animation``:
        which of a glTF's animations becomes the keys (None: the first)."""
        self.path = path
        self.animation = animation
        self.began = time.monotonic()
        self.cancelled = False
        self._stage = 0
        self._result: OpenedScene | None = None
        self._error: InputError | OSError | None = None
        self._finished = threading.Event()
        self._load, self._physics = load, physics
        self._thread = workers.spawn("optimo-open", self._work, self.cancel)

    def _work(self) -> None:
        try:
            scene, target, warnings = self._load(self.path, self.animation)
            animations = Animations.of(self.path, self.animation)
            dynamics = self._physics(scene)
            prepared = prepare_scale(scene, dynamics, self._begin)
            self._result = OpenedScene(self.path, scene, target, warnings, prepared, animations)
        except (InputError, OSError) as e:
            self._error = e
        except _Cancelled:
            pass
        finally:
            self._finished.set()

    def _begin(self, prepare_stage: int) -> None:
        if self.cancelled:  # cancelled (or the editor quits): the steps left are not taken
            raise _Cancelled
        self._stage = 1 + prepare_stage

    def progress(self) -> tuple[str, float]:
        """The step in hand, as the prompt names it, and the fraction of the steps done."""
        stage = min(self._stage, len(STAGES) - 1)
        return f"{STAGES[stage]} ({stage + 1} of {len(STAGES)})", stage / len(STAGES)

    def done(self) -> bool:
        return self._finished.is_set()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the thread ends (tests, scripted runs); whether it did."""
        return self._finished.wait(timeout)

    def take(self) -> OpenedScene:
        """The opened scene, once ``done()``; raises what reading the file raised."""
        if not self.done():
            raise RuntimeError("the scene is still being opened")
        if self._error is not None:
            raise self._error
        if self._result is None:
            raise RuntimeError("the opening was cancelled")
        return self._result

    def cancel(self) -> None:
        """Drop the result (any thread): the thread ends after the step in hand."""
        self.cancelled = True


def progress_prompt(opening: SceneOpening) -> None:
    """The modal prompt while ``opening`` runs: the file, the step in hand, a bar, Cancel."""
    if not imgui.is_popup_open(PROMPT):
        imgui.open_popup(PROMPT)
    if not imgui.begin_popup_modal(PROMPT, None, imgui.WindowFlags_.always_auto_resize)[0]:
        return
    label, fraction = opening.progress()
    imgui.text(f"Opening {opening.path.name}")
    imgui.text_disabled(f"{label}, {time.monotonic() - opening.began:.0f} s")
    imgui.progress_bar(fraction, imgui.ImVec2(360, 0))
    if imgui.button("Cancel"):
        opening.cancel()
    if opening.done() or opening.cancelled:
        imgui.close_current_popup()
    imgui.end_popup()
