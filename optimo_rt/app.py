"""The editor application: hello_imgui runner, docking layout, menus, shortcuts, GL lifecycle.

Windows: Hierarchy (left), Viewport (centre), Curves (below it), Timeline (bottom), Optimizer (right).
Each window is a function of the editor state (:mod:`optimo_rt.ui`). Only this thread calls imgui,
implot or GL; the optimizer runs on its worker thread and is read through immutable snapshots.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from imgui_bundle import hello_imgui, imgui, immapp

from optimo_rt.errors import InputError
from optimo_rt.io.png import write_png
from optimo_rt.io.scenes import BUILTIN_PREFIX
from optimo_rt.model.builtin import BUILTIN
from optimo_rt.model.scene import Scene
from optimo_rt.solver.vocabulary import DEFAULT_WORKER, Worker
from optimo_rt.ui.animations import Animations
from optimo_rt.ui.backdrop import Backdrop
from optimo_rt.ui.curve_editor import CurveEditorView, gui_curve_editor
from optimo_rt.ui.file_browser import FileBrowser
from optimo_rt.ui.files import Autosave, find_autosaves
from optimo_rt.ui.hierarchy import gui_hierarchy
from optimo_rt.ui.open_progress import SceneOpening, progress_prompt
from optimo_rt.ui.optimizer_panel import gui_optimizer_panel
from optimo_rt.ui.recent import recent, remember
from optimo_rt.ui.state import EditorState
from optimo_rt.ui.text_fit import fitted_text
from optimo_rt.ui.timeline import advance, frame_label, gui_timeline, timeline_shortcuts
from optimo_rt.ui.viewport_panel import ViewportPanel


@dataclass(frozen=True)
class FrameLimit:
    """``--frames N [--screenshot PATH]``: draw N frames, then exit (and save the last one as PNG). Such a
    run keeps no state: no autosave recovery, no layout, no idling, no unsaved-changes prompt."""

    frames: int | None = None  # None: run until the window is closed
    screenshot: Path | None = None


# the editor's solver worker runs this much nicer than the UI (benchmarks/solver_share.py chose it)
# With nothing moving, the window redraws this often (hello_imgui's idling; any input wakes it at once):
# the idle editor on waving under Xvfb took 5.3 % of a core at 1 fps, 6.9 % at 2, main's 21.6 % (no idling)
IDLE_FPS = 1.0
EDITOR_WORKER_NICE = 5  # 10 starved it behind llvmpipe's UI: twice the run's time for 8 % of p95 frame
DEFAULT_WINDOW = (1280, 720)  # the window at first launch (later: as it was last closed)
RECOVERY_WRAP_PX = 640.0  # the recovery prompt's lines wrap at most this wide (and inside the window)


def _close_menus() -> bool:
    """Close the open menus and context menus (not modal prompts); whether there were any.

    With keyboard navigation off (hello_imgui's default), Esc would leave a menu open, and the next
    click, meant for a button, would only close it."""
    any_popup = imgui.PopupFlags_.any_popup_id | imgui.PopupFlags_.any_popup_level
    if not imgui.is_popup_open("", any_popup) or imgui.internal.get_top_most_popup_modal() is not None:
        return False
    imgui.internal.close_popups_except_modals()
    return True


class EditorApp:
    def __init__(
        self, state: EditorState, limit: FrameLimit | None = None, recovered: list[Autosave] | None = None
    ) -> None:
        self.state = state
        self.limit = limit or FrameLimit()
        self.viewport = ViewportPanel()
        self.backdrop = Backdrop()  # the docked area's background is the frame's clear
        self.curves = CurveEditorView()
        self.browser = FileBrowser(directory=state.doc.folder() or Path.cwd())
        self.frame = 0
        self.last = time.perf_counter()
        self.recovered = recovered or []
        self.error = ""
        self.reduce_tolerance = 0.5  # degrees, Edit > Reduce keys
        self.show_fps = True  # the status line's frame rate; View > FPS > "FPS in status bar" toggles it
        self.unsaved_then: Callable[[], None] | None = None  # what the unsaved-changes prompt guards
        self.quitting = False
        self.runner: hello_imgui.RunnerParams | None = None  # the window's runner (None: headless tests)
        self.opening: SceneOpening | None = None  # a file being opened on its thread (ui/open_progress.py)

    # -- per frame -------------------------------------------------------------------------------
    def show_gui(self) -> None:
        self.backdrop.begin_frame()  # the first of the frame's callbacks after the dock space
        now = time.perf_counter()
        dt = now - self.last
        self.last = now
        self.frame += 1
        st = self.state
        # a gesture whose widget was let go last frame becomes its undo step (before anything reads it)
        st.end_frame(imgui.is_any_item_active())
        st.poll()
        self.poll_opening()
        self._idle_when_still()
        advance(st, dt)
        self._shortcuts()
        self._popups()
        self.browser.gui()
        st.autosave()
        if self.limit.frames is not None and self.frame >= self.limit.frames:
            self.exit_app()

    def _idle_when_still(self) -> None:
        """Let hello_imgui idle (no redraw until an input, IDLE_FPS at most) only while nothing on
        screen moves by itself: playback, a run, a file being opened, a live edit, a band on its way."""
        if self.runner is None or self.limit.frames is not None:
            return
        st = self.state
        moving = st.view.playing or st.runs.running() or self.opening is not None
        hello_imgui.get_runner_params().fps_idling.enable_idling = not (
            moving or st.live.busy() or st.heat.pending()
        )

    def _shortcuts(self) -> None:
        io = imgui.get_io()
        st = self.state
        if imgui.is_key_pressed(imgui.Key.escape, False) and _close_menus():
            return  # Esc closes an open menu (and does nothing else), so the next click is not swallowed
        if io.want_text_input or self.browser.active:
            return
        ctrl = io.key_ctrl or io.key_super
        if imgui.is_key_pressed(imgui.Key.space, False):
            st.view.playing = not st.view.playing
        if ctrl and imgui.is_key_pressed(imgui.Key.z, False):
            st.redo() if io.key_shift else st.undo()
        if ctrl and imgui.is_key_pressed(imgui.Key.y, False):
            st.redo()
        if ctrl and imgui.is_key_pressed(imgui.Key.s, False):
            self.save(as_new=io.key_shift or st.document.path is None)
        if ctrl and imgui.is_key_pressed(imgui.Key.n, False):
            self.new_scene()
        if ctrl and imgui.is_key_pressed(imgui.Key.o, False):
            self._open()
        if ctrl and imgui.is_key_pressed(imgui.Key.q, False):
            self._ask_unsaved(self._quit)
        timeline_shortcuts(st)  # arrows step frames, `,` `.` step keys; F is the viewport's or the curves'
        if (
            imgui.is_key_pressed(imgui.Key.escape, False)
            and st.run is not None
            and not imgui.is_any_item_active()
        ):
            st.stop_optimization()

    def _popups(self) -> None:
        st = self.state
        if self.opening is not None:  # the file being opened: its prompt alone (the rest wait for it)
            progress_prompt(self.opening)
            return
        self._recovery_popup()
        if st.pending_close:
            st.pending_close = False
            self._ask_unsaved(self._quit)
        # One modal at a time, by priority (recovery, unsaved changes, error, notes): two modals opened at
        # the same level in one frame displace each other every frame and leave a window that takes no
        # input (a crash's autosave with a glTF's import notes did).
        if self.unsaved_then is not None and not self.recovered:
            imgui.open_popup("Unsaved changes")
        if imgui.begin_popup_modal("Unsaved changes", None, imgui.WindowFlags_.always_auto_resize)[0]:
            name = str(st.document.path) if st.document.path else st.document.scene.name
            imgui.text(f"{name} has unsaved changes.")
            then = self.unsaved_then
            save = imgui.button("Save")
            if save:
                self.unsaved_then = None
                imgui.close_current_popup()
                self.save(as_new=st.document.path is None, then=then)
            imgui.same_line()
            discard = imgui.button("Discard changes")
            if discard:
                self.unsaved_then = None
                imgui.close_current_popup()
                st.files.discard_autosave()
                if then is not None:
                    then()
            imgui.same_line()
            cancel = imgui.button("Cancel")
            if cancel:
                self.unsaved_then = None
                imgui.close_current_popup()
            imgui.end_popup()
        if self.error and not self.recovered and self.unsaved_then is None:
            imgui.open_popup("Error")
        if imgui.begin_popup_modal("Error", None, imgui.WindowFlags_.always_auto_resize)[0]:
            imgui.text(self.error)
            if imgui.button("OK"):
                self.error = ""
                imgui.close_current_popup()
            imgui.end_popup()
        if st.notes and not self.error and not self.recovered and self.unsaved_then is None:
            imgui.open_popup("Notes")
        if imgui.begin_popup_modal("Notes", None, imgui.WindowFlags_.always_auto_resize)[0]:
            for note in st.notes[:20]:
                imgui.bullet_text(note)
            if len(st.notes) > 20:
                imgui.text_disabled(f"... and {len(st.notes) - 20} more")
            ok = imgui.button("OK")
            if ok:
                st.notes.clear()
                imgui.close_current_popup()
            imgui.end_popup()

    def _recovery_popup(self) -> None:
        """Autosaves of editors that did not close cleanly, each named by its document."""
        if self.recovered:
            imgui.open_popup("Recover work")
        if not imgui.begin_popup_modal("Recover work", None, imgui.WindowFlags_.always_auto_resize)[0]:
            return
        # lines wrap inside the window (a long path or error ran off it); the prompt grows to fit them
        imgui.push_text_wrap_pos(min(RECOVERY_WRAP_PX, 0.8 * imgui.get_main_viewport().size.x))
        imgui.text_wrapped("optimo-rt did not close cleanly; these autosaves were left:")
        for k, found in enumerate(list(self.recovered)):
            imgui.separator()
            imgui.text_wrapped(f"{found.title}\n  autosaved {found.written}")
            if found.scene is None:
                imgui.push_style_color(imgui.Col_.text, imgui.ImVec4(1.0, 0.45, 0.45, 1.0))
                imgui.text_wrapped(f"  cannot be read: {found.error}")
                imgui.pop_style_color()
                imgui.text_wrapped(f"  kept at {found.file}")
            else:
                recover = imgui.button(f"Recover##{k}")
                if recover:
                    self._ask_unsaved(functools.partial(self._recover, found))
                    self.recovered.remove(found)
                imgui.same_line()
            if imgui.button(f"Discard##{k}"):  # an unreadable one too: nothing of it can come back
                with contextlib.suppress(OSError):
                    found.file.unlink()
                self.recovered.remove(found)
        imgui.pop_text_wrap_pos()
        imgui.separator()
        later = imgui.button("Later (keep them)")
        if later or not self.recovered:
            self.recovered = []
            imgui.close_current_popup()
        imgui.end_popup()

    def _recover(self, found: Autosave) -> None:
        self.state.files.recover(found)
        self.state.new_document()
        self.state.message = f"recovered {found.title}"

    def _ask_unsaved(self, then: Callable[[], None]) -> None:
        """Run ``then`` now if the document is saved, else once the animator saved or discarded it."""
        if self.state.document.dirty and self.limit.frames is None:
            self.unsaved_then = then
        else:
            then()

    def _quit(self) -> None:
        self.state.files.discard_autosave()
        self.quitting = True
        self.exit_app()

    def exit_app(self) -> None:
        hello_imgui.get_runner_params().app_shall_exit = True

    # -- files -----------------------------------------------------------------------------------
    def _open(self) -> None:
        """File > Open: asks about unsaved changes first, then for the file."""
        self._ask_unsaved(
            lambda: self.browser.ask("open", "Open a scene", self.open_path, folder=self.state.doc.folder())
        )

    def new_scene(self) -> None:
        """File > New: asks about unsaved changes first, as Open does; a file being opened is dropped."""

        def new() -> None:
            if self.opening is not None:
                self.opening.cancel()
                self.opening = None
            self.state.new_scene()

        self._ask_unsaved(new)

    def open_builtin(self, name: str) -> None:
        """File > Open built-in > NAME: asks about unsaved changes first, as Open does."""
        self._ask_unsaved(lambda: self.open_path(Path(f"{BUILTIN_PREFIX}{name}")))

    def open_path(self, path: Path, animation: str | None = None) -> None:
        """Read ``path`` on a thread, its progress in a prompt; the document changes once it is read
        (``animation``: which of a glTF's becomes the keys; None: the first)."""
        if self.opening is not None:
            self.opening.cancel()
        st = self.state
        self.opening = SceneOpening(path, st.files.load, st.heat.physics_copy, animation)

    def poll_opening(self) -> None:
        """Every frame: a file read on its thread becomes the document (or its error line is shown)."""
        opening = self.opening
        if opening is None or not (opening.done() or opening.cancelled):
            return
        self.opening = None
        if opening.cancelled:
            self.state.message = f"opening {opening.path.name} cancelled"
            return
        try:
            self.state.take_opened(opening.take())
            remember(opening.path)
        except InputError as e:
            self.error = e.line()
        except OSError as e:
            self.error = f"{opening.path}: {e.strerror or e}"

    def save(self, as_new: bool, then: Callable[[], None] | None = None) -> None:
        """Save (or Save as, through the file dialog); ``then`` runs once the scene is on disk."""
        st = self.state
        path = st.document.path
        if as_new or path is None:
            suggested = st.doc.save_suggestion()  # an import's (recovered or not): beside its file
            self.browser.ask("save", "Save the scene", lambda p: self._write(p, then), suggested)
            return
        self._write(path, then)

    def _write(self, path: Path, then: Callable[[], None] | None) -> None:
        try:
            saved = self.state.save(path)
        except (OSError, ValueError, InputError) as e:
            self.error = f"{path}: {getattr(e, 'strerror', None) or e}"
            return
        self.state.message = f"saved {saved}"
        remember(saved)
        if then is not None:
            then()

    def show_menus(self) -> None:
        st = self.state
        file_menu = imgui.begin_menu("File")
        if file_menu:
            if imgui.menu_item("New", "Ctrl+N", False)[0]:
                self.new_scene()
            if imgui.menu_item("Open / import...", "Ctrl+O", False)[0]:
                self._open()
            files = recent()
            if imgui.begin_menu("Open recent", bool(files)):
                for k, path in enumerate(files):
                    if imgui.menu_item(f"{path.name}##recent{k}", "", False)[0]:
                        self._ask_unsaved(functools.partial(self.open_path, path))
                    imgui.set_item_tooltip(str(path))
                imgui.end_menu()
            self._animation_menu()
            builtin_menu = imgui.begin_menu("Open built-in")
            if builtin_menu:
                for name in BUILTIN:
                    chosen = imgui.menu_item(name, "", False)[0]
                    if chosen:
                        self.open_builtin(name)
                imgui.end_menu()
            if imgui.menu_item("Save", "Ctrl+S", False)[0]:
                self.save(as_new=st.document.path is None)
            if imgui.menu_item("Save as...", "Ctrl+Shift+S", False)[0]:
                self.save(as_new=True)
            imgui.separator()
            if imgui.menu_item("Quit", "Ctrl+Q", False)[0]:
                self._ask_unsaved(self._quit)  # unsaved changes: save, discard or cancel first
            imgui.end_menu()
        if imgui.begin_menu("Edit"):
            undo, redo = st.document.undo_label(), st.document.redo_label()
            if imgui.menu_item(f"Undo {undo or ''}", "Ctrl+Z", False, undo is not None)[0]:
                st.undo()
            if imgui.menu_item(f"Redo {redo or ''}", "Ctrl+Shift+Z", False, redo is not None)[0]:
                st.redo()
            imgui.separator()
            if imgui.begin_menu("Reduce keys"):
                _, self.reduce_tolerance = imgui.slider_float(
                    "tolerance (deg)", self.reduce_tolerance, 0.05, 5.0, "%.2f"
                )
                if imgui.menu_item("Reduce keys on every curve", "", False)[0]:
                    self._reduce_keys()
                imgui.end_menu()
            _, st.live.enabled = imgui.menu_item("Live physics", "", st.live.enabled)
            if imgui.is_item_hovered():
                imgui.set_tooltip("Letting go of a key drag re-optimizes the tangents near the moved keys")
            if imgui.menu_item("Detect contacts", "", False)[0]:
                st.detect_contacts()
            if imgui.is_item_hovered():
                imgui.set_tooltip(
                    "contact points at the feet's corners, and when each is on the ground (near it and\n"
                    "nearly still), from the motion as it is now: the contact bars under the heat band"
                )
            imgui.end_menu()
        display_menu = imgui.begin_menu("Display")
        if display_menu:
            _, st.view.show_ghost = imgui.menu_item("Ghost of the original", "", st.view.show_ghost)
            _, st.view.show_torque = imgui.menu_item("Torque colours", "", st.view.show_torque)
            physics = imgui.menu_item("Centre of mass and flight arcs", "", st.view.show_physics)
            st.view.show_physics = physics[1]
            if imgui.menu_item("Frame the character", "F", False)[0]:
                st.view.frame_request = "pose"
            count = len(st.import_notes)
            notes = imgui.menu_item(f"Import notes ({count})", "", False, count > 0)[0]
            if notes:
                st.show_import_notes()
            imgui.end_menu()

    def _animation_menu(self) -> None:
        """File > Animation: a glTF's animations, the document's checked; another re-opens the file
        with it (asking about unsaved changes first)."""
        animations = self.state.animations
        if not imgui.begin_menu("Animation", animations.choice()):
            if animations.choice():
                imgui.set_item_tooltip(f"the animations of {animations.source}")
            return
        for name in animations.names:
            chosen = imgui.menu_item(name, "", name == animations.chosen)[0]
            if chosen and name != animations.chosen and animations.source is not None:
                self._ask_unsaved(functools.partial(self.open_path, animations.source, name))
        imgui.end_menu()

    def _reduce_keys(self) -> None:
        r = self.state.reduce_keys(self.reduce_tolerance)
        if r.keys_after < r.keys_before:
            self.state.message = (
                f"reduced {r.keys_before} keys to {r.keys_after} ({100 * r.ratio:.1f} %); "
                f"worst error {r.worst_rotation_deg:.3g} deg"
            )
        else:
            self.state.message = f"no key could go within {self.reduce_tolerance:g} deg"

    def show_status(self) -> None:
        """The status bar: the document, the frame and the last message, clipped before the notes
        button and the frame rate at the right end (a clipped line's full text is its tooltip)."""
        st = self.state
        if self.runner is not None and self.runner.imgui_window_params.show_status_fps:
            # View > FPS > "FPS in status bar" sets hello_imgui's own readout, which would print over
            # this line (it draws after it): the item toggles the line's own frame rate instead
            self.runner.imgui_window_params.show_status_fps = False
            self.show_fps = not self.show_fps
        name = st.document.path.name if st.document.path else st.document.scene.name
        style = imgui.get_style()
        fps = f"{imgui.get_io().framerate:5.1f} fps" if self.show_fps else ""
        fps_x = imgui.get_window_width() - imgui.calc_text_size(fps).x - style.window_padding.x
        notes = f"{len(st.import_notes)} import note(s)"
        notes_w = imgui.calc_text_size(notes).x + 2 * style.frame_padding.x + style.item_spacing.x
        room = fps_x - style.item_spacing.x - imgui.get_cursor_pos_x() - (notes_w if st.import_notes else 0)
        line = f"{name}{' *' if st.document.dirty else ''}   {frame_label(st)}   {st.status_message()}"
        fitted_text(line, max(room, 0.0))
        if st.import_notes:  # the import's warnings stay one click away
            imgui.same_line()
            clicked = imgui.small_button(notes)
            if clicked:
                st.show_import_notes()
        if self.show_fps:
            imgui.same_line(fps_x)
            imgui.text_disabled(fps)

    def confirm_exit(self) -> bool:
        if self.state.document.dirty and self.limit.frames is None and not self.quitting:
            self.state.pending_close = True
            return False
        return True

    # -- lifecycle -------------------------------------------------------------------------------
    def post_init(self) -> None:
        self.viewport.init_gl()

    def before_exit(self) -> None:
        self.state.close_run()
        self.viewport.release()
        if self.limit.frames is not None or not self.state.document.dirty:
            self.state.files.discard_autosave()  # nothing to recover (a scripted session is no crash)
        self.state.files.close()


def _layout(app: EditorApp) -> tuple[list[Any], list[Any]]:
    split = hello_imgui.DockingSplit
    splits = [
        # the curve editor is where an animator works: at 1280x720 its plot was 580x140 px
        split("MainDockSpace", "LeftSpace", imgui.Dir.left, 0.2),
        split("MainDockSpace", "RightSpace", imgui.Dir.right, 0.22),
        split("MainDockSpace", "TimelineSpace", imgui.Dir.down, 0.08),
        split("MainDockSpace", "CurveSpace", imgui.Dir.down, 0.54),
    ]

    def window(label: str, space: str, fn: Any) -> Any:
        w = hello_imgui.DockableWindow()
        w.label = label
        w.dock_space_name = space
        w.gui_function = app.backdrop.window(label, fn)
        return w

    windows = [
        window("Hierarchy", "LeftSpace", lambda: gui_hierarchy(app.state)),
        window("Viewport", "MainDockSpace", lambda: app.viewport.gui(app.state)),
        window("Curves", "CurveSpace", lambda: gui_curve_editor(app.state, app.curves)),
        window("Timeline", "TimelineSpace", lambda: gui_timeline(app.state)),
        window("Optimizer", "RightSpace", lambda: gui_optimizer_panel(app.state)),
    ]
    return splits, windows


def window_geometry(
    params: hello_imgui.AppWindowParams, size: tuple[int, int] | None, scripted: bool
) -> None:
    """The window's size: ``size`` where asked for; else the size and place it had when last closed
    (the dock splits are restored in pixels: a smaller window would crush the viewport), at first
    ``DEFAULT_WINDOW``. A scripted run (``--frames``) keeps no state: ``size`` or the default."""
    params.window_geometry.size = size or DEFAULT_WINDOW
    params.restore_previous_geometry = size is None and not scripted


@dataclass
class EditorWindow:
    """The editor and its window's runner, made but not yet shown (:func:`open_editor`): ``run``
    shows it until it closes. Between the two, a caller may chain its own callbacks onto ``runner``'s
    (a test-side driver plays scripted sessions and times frames that way: tests/gui/scripted.py)."""

    app: EditorApp
    runner: hello_imgui.RunnerParams

    def run(self) -> int:
        headless = not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY")
        if headless and sys.platform.startswith("linux"):
            raise InputError(
                "DISPLAY", "", "no display to open the editor on; run it on a desktop (or under xvfb-run), "
                "or use the headless commands: optimo-rt optimize | render | info"
            )  # fmt: skip
        try:
            immapp.run(self.runner, add_ons_params=immapp.AddOnsParams(with_implot=True))
        except RuntimeError as e:
            raise InputError("window", "", f"the editor's window could not be opened: {e}") from None
        screenshot = self.app.limit.screenshot
        if screenshot is not None:
            write_png(screenshot, hello_imgui.final_app_window_screenshot())
        return 0


def open_editor(
    scene: Scene,
    path: Path | None,
    limit: FrameLimit | None = None,
    size: tuple[int, int] | None = None,
    binding: str = "ctypes",
    worker: Worker = DEFAULT_WORKER,
    plugins: tuple[str, ...] = (),
    notes: tuple[str, ...] = (),
    source: Path | None = None,
    worker_nice: int = EDITOR_WORKER_NICE,
    animation: str | None = None,
) -> EditorWindow:
    """The editor on ``scene`` (``notes``: its import's warnings, shown in the window; ``source``: the
    file it was read from, ``animation`` the glTF animation read of it; ``size``: the window's, else as
    it was last closed), ready to run."""
    limit = limit or FrameLimit()
    scripted = limit.frames is not None
    state = EditorState(scene, path, source)
    state.notes.extend(notes)
    state.import_notes = list(notes)
    if source is not None:
        state.animations = Animations.of(source, animation)
    # The solver thread yields to the UI: nicer, and the GIL changes hands every millisecond
    # (the objective's numpy work holds it; MuJoCo and nlopt's C code release it).
    state.options = replace(state.options, binding=binding, worker_nice=worker_nice, plugins=plugins)
    state.worker = worker
    sys.setswitchinterval(0.001)
    recovered = find_autosaves() if not scripted else None
    app = EditorApp(state, limit, recovered)
    rp = hello_imgui.RunnerParams()
    rp.app_window_params.window_title = "optimo-rt"
    window_geometry(rp.app_window_params, size, scripted=scripted)
    rp.imgui_window_params.default_imgui_window_type = (
        hello_imgui.DefaultImGuiWindowType.provide_full_screen_dock_space
    )
    rp.imgui_window_params.show_menu_bar = True
    rp.imgui_window_params.show_status_bar = True
    rp.imgui_window_params.show_status_fps = False  # the status line draws its own, after the message
    rp.imgui_window_params.remember_status_bar_settings = False  # not turned on again by a saved ShowFps
    rp.imgui_window_params.enable_viewports = False
    rp.fps_idling.enable_idling = not scripted  # scripted frames never wait for input
    rp.fps_idling.fps_idle = IDLE_FPS
    rp.renderer_backend_options.open_gl_options.anti_aliasing_samples = 0
    rp.ini_folder_type = hello_imgui.IniFolderType.app_user_config_folder
    rp.ini_filename = "optimo-rt/layout.ini"
    if scripted:
        rp.ini_disable = True
    app.runner = rp
    splits, windows = _layout(app)
    rp.docking_params.docking_splits = splits
    rp.docking_params.dockable_windows = windows
    rp.callbacks.show_gui = app.show_gui
    rp.callbacks.show_menus = app.show_menus
    rp.callbacks.show_status = app.show_status
    rp.callbacks.post_init = app.post_init
    rp.callbacks.before_exit = app.before_exit
    rp.callbacks.confirm_exit = app.confirm_exit
    rp.callbacks.before_imgui_render = app.backdrop.end_frame
    app.backdrop.active = True
    return EditorWindow(app, rp)
