"""Small things an animator notices: the in-app browser starts in the open file's folder and never
highlights a row of the folder it left; Save as in a read-only folder says so before a name is typed
and starts in the documents folder; range limits read in the curve editor's unit."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from optimo_rt.app import EditorApp
from optimo_rt.io.scenes import save_scene
from optimo_rt.model.builtin import fox_tail
from optimo_rt.model.terms import TermSpec
from optimo_rt.ui import file_browser, optimizer_panel
from optimo_rt.ui.optimizer_panel import gui_optimizer_panel
from optimo_rt.ui.state import EditorState
from tests.ui.driver import Items
from tests.ui.headless import HeadlessImGui


@pytest.fixture
def elsewhere(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The working folder is not the document's (as when the editor is started from a launcher)."""
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    return cwd


def _app(st: EditorState) -> EditorApp:
    app = EditorApp(st)
    app.browser.use_native = False
    return app


def test_open_starts_in_the_open_files_folder(gui: HeadlessImGui, tmp_path: Path, elsewhere: Path) -> None:
    shots = tmp_path / "shots"
    shots.mkdir()
    scene_file = shots / "tail.json"
    save_scene(fox_tail(), scene_file)
    st = EditorState(fox_tail(), worker="thread")
    app = _app(st)
    assert app.browser.directory == elsewhere.resolve()  # a new scene: the working folder
    st.open(scene_file)  # opened later (File > Open, recovery): its folder is where Open starts next
    app._open()
    assert app.browser.active and app.browser.directory == shots.resolve()
    app.browser.request = None
    started = _app(EditorState(fox_tail(), path=scene_file, worker="thread"))  # the editor started on a file
    assert started.browser.directory == shots.resolve()


def test_the_listing_never_highlights_a_row_of_the_folder_it_left(
    items: Items, gui: HeadlessImGui, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    for folder in ("a", "a/b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "take.json").write_text("{}")  # the same name in both folders
    browser = file_browser.FileBrowser(directory=tmp_path / "a", use_native=False)
    browser.ask("open", "Open a scene", lambda p: None)
    selected: list[tuple[str, bool]] = []
    real = file_browser.imgui.selectable

    def record(label: str, sel: bool, *args: Any) -> Any:
        selected.append((label, sel))
        return real(label, sel, *args)

    monkeypatch.setattr(file_browser.imgui, "selectable", record)
    gui.frame(browser.gui)
    gui.frame(browser.gui)
    gui.click(browser.gui, items["take.json"])  # picked in a/
    assert browser.text == "take.json"
    gui.frame(browser.gui)
    at = items["b/"]
    gui.click(browser.gui, at)
    gui.click(browser.gui, at)  # a double click on b/: into a/b, whose take.json is another file
    assert browser.directory == (tmp_path / "a" / "b").resolve()
    selected.clear()
    gui.frame(browser.gui)
    assert ("take.json##e", False) in selected and not any(s for _, s in selected)
    assert browser.text == ""


def test_save_as_in_a_read_only_folder_says_so_before_a_name_is_typed(
    gui: HeadlessImGui, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    data = tmp_path / "data"  # as the Fox's data folder: readable, not writable
    docs = tmp_path / "home" / "Documents"
    data.mkdir()
    docs.mkdir(parents=True)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.delenv("XDG_DOCUMENTS_DIR", raising=False)
    monkeypatch.setattr(file_browser, "writable", lambda folder: Path(folder).resolve() != data.resolve())
    chosen: list[Path] = []
    browser = file_browser.FileBrowser(directory=tmp_path, use_native=False)
    browser.ask("save", "Save the scene", chosen.append, data / "Fox.json")
    drawn: list[str] = []
    real = file_browser.imgui.text_colored
    monkeypatch.setattr(file_browser.imgui, "text_colored", lambda c, t: (drawn.append(t), real(c, t)))
    gui.frame(browser.gui)
    assert any(f"{data.resolve()} is read-only" in t and str(docs.resolve()) in t for t in drawn)
    assert browser.directory == docs.resolve() and browser.text == "Fox.json"  # the name kept
    browser.submit()
    assert chosen == [docs.resolve() / "Fox.json"]


def test_range_limits_read_in_the_curve_editors_unit(
    gui: HeadlessImGui, monkeypatch: pytest.MonkeyPatch
) -> None:
    st = EditorState(fox_tail(), worker="thread")
    lo, hi = -0.123, 0.456
    st.set_terms((TermSpec("range", 10.0, channel="tail_01.rot_y", lo=lo, hi=hi),))
    lines: list[str] = []
    real = optimizer_panel.imgui.text_wrapped
    monkeypatch.setattr(optimizer_panel.imgui, "text_wrapped", lambda t: (lines.append(t), real(t)))
    st.view.curves.degrees = True
    gui.frame(lambda: gui_optimizer_panel(st))
    deg = f"range(tail_01.rot_y) [{math.degrees(lo):.1f}, {math.degrees(hi):.1f}] deg"
    assert deg == "range(tail_01.rot_y) [-7.0, 26.1] deg" and any(deg in t for t in lines)
    lines.clear()
    st.view.curves.degrees = False
    gui.frame(lambda: gui_optimizer_panel(st))
    assert any("range(tail_01.rot_y) [-0.12, 0.46] rad" in t for t in lines)
