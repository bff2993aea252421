"""Opening a file off the UI thread (ui/open_progress.py): the old document stays until the new one is
read and its heat band's scale evaluated, the prompt names the step in hand, errors and Cancel."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest
from imgui_bundle import imgui

from optimo_rt.app import EditorApp
from optimo_rt.io.scenes import load_scene, save_scene
from optimo_rt.model.builtin import fox_tail, waving
from optimo_rt.model.scene import Scene
from optimo_rt.solver import cost
from optimo_rt.ui.open_progress import PROMPT, SceneOpening
from optimo_rt.ui.state import EditorState
from tests.ui.driver import Items
from tests.ui.headless import HeadlessImGui


@pytest.fixture
def state_home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    home = tmp_path / "state"
    monkeypatch.setenv("XDG_STATE_HOME", str(home))
    return home


def _app(st: EditorState) -> EditorApp:
    app = EditorApp(st)
    app.exit_app = lambda: None  # type: ignore[method-assign]
    return app


class _HeldLoader:
    """A loader that reads the file only once released (the test looks at the prompt meanwhile)."""

    def __init__(self, st: EditorState) -> None:
        self.release = threading.Event()
        self._load = st.files.load

    def __call__(self, path: Path, animation: str | None) -> tuple[Scene, Path | None, list[str]]:
        assert self.release.wait(60)
        return self._load(path, animation)


def _ui_thread_evaluations(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Counts the cost evaluations made on the test's (the UI) thread."""
    seen: list[int] = []
    evaluate = cost.Evaluator.evaluate

    def counted(self: cost.Evaluator, x: np.ndarray) -> cost.Evaluation:
        if threading.current_thread() is threading.main_thread():
            seen.append(1)
        return evaluate(self, x)

    monkeypatch.setattr(cost.Evaluator, "evaluate", counted)
    return seen


def test_the_file_is_read_and_its_band_evaluated_off_the_ui_thread(
    tmp_path: Path, state_home: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "waving.json"
    save_scene(waving(), path)
    st = EditorState(fox_tail())
    app = _app(st)
    evaluations = _ui_thread_evaluations(monkeypatch)
    app.open_path(path)
    assert app.opening is not None and app.opening.wait(60)
    assert st.document.scene.name == fox_tail().name  # the old document until the UI thread takes it
    app.poll_opening()
    assert app.opening is None and st.document.path is not None
    expected = load_scene(path)
    for ref in expected.channel_refs():
        np.testing.assert_array_equal(st.document.scene.channel(ref).keys, expected.channel(ref).keys)
    band = st.heat_band()
    assert band is not None and evaluations == []  # the band and its scale came with the opened file
    # the same band as a document opened the plain way (evaluated on the spot)
    plain = EditorState(expected).heat_band()
    assert plain is not None and evaluations
    np.testing.assert_allclose(band.cost, plain.cost, rtol=1e-12)
    assert band.scale == pytest.approx(plain.scale, rel=1e-12)


def test_the_prompt_names_the_step_in_hand_and_cancel_keeps_the_old_document(
    items: Items, gui: HeadlessImGui, tmp_path: Path, state_home: Path
) -> None:
    path = tmp_path / "waving.json"
    save_scene(waving(), path)
    st = EditorState(fox_tail())
    app = _app(st)
    loader = _HeldLoader(st)
    app.opening = SceneOpening(path, loader, st.heat.physics_copy)
    shown: list[bool] = []
    gui.frame(lambda: (app.show_gui(), shown.append(imgui.is_popup_open(PROMPT))))
    gui.frame(lambda: (app.show_gui(), shown.append(imgui.is_popup_open(PROMPT))))
    assert shown[-1]
    assert app.opening.progress() == ("reading the file (1 of 4)", 0.0)
    opening = app.opening
    gui.click(app.show_gui, items["Cancel"])
    assert opening.cancelled
    loader.release.set()
    assert opening.wait(60)
    gui.frame(app.show_gui)
    assert app.opening is None and st.document.scene.name == fox_tail().name
    assert "cancelled" in st.message
    with pytest.raises(RuntimeError):
        opening.take()


class _Recording(SceneOpening):
    """Notes the progress each time a step begins."""

    seen: ClassVar[list[tuple[str, float]]] = []

    def _begin(self, prepare_stage: int) -> None:
        super()._begin(prepare_stage)
        self.seen.append(self.progress())


def test_every_step_is_named_in_turn_with_the_fraction_done() -> None:
    seen = _Recording.seen = []

    def load(path: Path, animation: str | None) -> tuple[Scene, Path | None, list[str]]:
        seen.append(("loaded", -1.0))
        return waving(), None, []

    opening = _Recording(Path("waving.json"), load, lambda scene: None)
    assert opening.wait(60)
    assert seen == [
        ("loaded", -1.0),
        ("building the problem (2 of 4)", 0.25),
        ("preparing the physics (3 of 4)", 0.5),
        ("evaluating the torques (4 of 4)", 0.75),
    ]
    assert opening.take().scene.name == waving().name


def test_a_file_that_cannot_be_read_is_one_error_line_and_the_old_document_stays(
    tmp_path: Path, state_home: Path
) -> None:
    bad = tmp_path / "broken.json"
    bad.write_text('{"format": "optimo-rt", "version": 1, "rig": ')
    st = EditorState(fox_tail())
    app = _app(st)
    app.open_path(bad)
    assert app.opening is not None and app.opening.wait(60)
    app.poll_opening()
    assert app.error and "\n" not in app.error and "broken.json" in app.error
    assert st.document.scene.name == fox_tail().name
