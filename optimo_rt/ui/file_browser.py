"""Choosing files: the desktop's own dialog where one exists (zenity, kdialog...), else an in-app file
browser (a path field, the folder's listing, filters for the formats the tool reads), so Open and
Save always work. Neither blocks a frame: a native dialog is polled, the browser is a modal window.
Errors (no such folder, a folder that cannot be read, a missing file) are shown in the browser.
UI thread only.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from imgui_bundle import imgui

from optimo_rt.io.scenes import BUILTIN_PREFIX
from optimo_rt.model.builtin import BUILTIN

# (label, extensions); an empty tuple shows every file
Filter = tuple[str, tuple[str, ...]]
OPEN_FILTERS: list[Filter] = [
    ("Scenes, characters and motion capture (*.json *.glb *.gltf *.bvh)", (".json", ".glb", ".gltf", ".bvh")),
    ("optimo-rt and OptiMo scenes (*.json)", (".json",)),
    ("glTF characters (*.glb *.gltf)", (".glb", ".gltf")),
    ("BVH motion capture (*.bvh)", (".bvh",)),
    ("All files", ()),
]
SAVE_FILTERS: list[Filter] = [("optimo-rt scene (*.json)", (".json",))]
NATIVE_BACKENDS = ("zenity", "kdialog", "matedialog", "qarma")  # what portable-file-dialogs drives


def native_dialogs_available() -> bool:
    """Whether the desktop offers a file dialog portable-file-dialogs can drive (Linux: a helper
    program; elsewhere the system's own)."""
    if os.environ.get("OPTIMO_RT_NO_NATIVE_DIALOGS"):
        return False
    if not sys.platform.startswith("linux"):
        return True
    return any(shutil.which(b) for b in NATIVE_BACKENDS)


def _native_filters(filters: list[Filter]) -> list[str]:
    out: list[str] = []
    for label, exts in filters:
        out += [label, " ".join(f"*{e}" for e in exts) or "*"]
    return out


class HelperDialog:
    """A Linux desktop's file dialog run as its helper program (zenity and its clones, or kdialog), polled
    each frame. Run here rather than through portable-file-dialogs, whose poll can close the pipe of a
    helper that printed its answer and exited between two reads, losing the answer (seen in the tests)."""

    def __init__(self, mode: str, title: str, start: str, filters: list[Filter]) -> None:
        backend = next(b for b in NATIVE_BACKENDS if shutil.which(b))
        patterns = [(label, " ".join(f"*{e}" for e in exts) or "*") for label, exts in filters]
        if backend == "kdialog":
            kind = "--getopenfilename" if mode == "open" else "--getsavefilename"
            argv = [backend, "--title", title, kind, start, "\n".join(f"{p}|{lb}" for lb, p in patterns)]
        else:
            argv = [backend, "--file-selection", f"--title={title}", f"--filename={start}"]
            argv += ["--save", "--confirm-overwrite"] if mode == "save" else []
            argv += [f"--file-filter={lb} | {p}" for lb, p in patterns]
        self._proc = subprocess.Popen(
            argv, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL, text=True
        )

    def ready(self, _timeout: int = 0) -> bool:
        return self._proc.poll() is not None

    def result(self) -> str:
        """The chosen path ("" when cancelled); the pipe is read to its end after the helper exited."""
        out = self._proc.stdout.read() if self._proc.stdout is not None else ""
        return out.strip() if self._proc.returncode == 0 else ""


def writable(folder: Path) -> bool:
    """Whether new files can be made in ``folder`` (its permissions, as the system reports them)."""
    return os.access(folder, os.W_OK)


def documents_folder() -> Path:
    """Where a save goes when the document's own folder is read-only: the user's Documents (or the
    XDG documents directory), else the home folder."""
    xdg = os.environ.get("XDG_DOCUMENTS_DIR")
    for candidate in (Path(xdg) if xdg else None, Path.home() / "Documents"):
        if candidate is not None and candidate.is_dir() and writable(candidate):
            return candidate.resolve()
    return Path.home().resolve()


@dataclass
class Request:
    mode: str  # "open" or "save"
    title: str
    filters: list[Filter]
    on_chosen: Callable[[Path], None]
    native: Any = None  # a pending portable-file-dialogs dialog


@dataclass
class FileBrowser:
    """Asks for a file name; calls the request's ``on_chosen`` with it (nothing when cancelled)."""

    directory: Path = field(default_factory=Path.cwd)
    use_native: bool = field(default_factory=native_dialogs_available)
    request: Request | None = None
    text: str = ""  # the path field
    filter_index: int = 0
    error: str = ""
    notice: str = ""  # why the browser starts where it does (a read-only folder for Save as)
    _opened: bool = False
    _focus_path: bool = False

    def ask(
        self,
        mode: str,
        title: str,
        on_chosen: Callable[[Path], None],
        suggested: Path | None = None,
        folder: Path | None = None,
    ) -> None:
        """``suggested``: the file proposed (Save as: its name, in its folder); ``folder``: where to start
        otherwise (the open document's folder)."""
        filters = OPEN_FILTERS if mode == "open" else SAVE_FILTERS
        self.request = Request(mode, title, filters, on_chosen)
        if folder is not None and folder.is_dir():
            self.directory = folder.resolve()
        if suggested is not None:
            if suggested.parent.is_dir() and str(suggested.parent) not in ("", "."):
                self.directory = suggested.parent.resolve()
            self.text = suggested.name if mode == "save" else ""
        else:
            self.text = "scene.json" if mode == "save" else ""
        self.filter_index = 0
        self.error = ""
        self.notice = ""
        if mode == "save" and not writable(self.directory):  # said before a name is typed
            fallback = documents_folder()
            self.notice = f"{self.directory} is read-only: this saves in {fallback} (or choose a folder)"
            self.directory = fallback
        self._opened = False
        self._focus_path = True
        if self.use_native:
            from imgui_bundle import portable_file_dialogs as pfd

            start = str(self.directory / self.text)
            native = _native_filters(filters)
            if sys.platform.startswith("linux"):
                self.request.native = HelperDialog(mode, title, start, filters)
            else:
                ask = pfd.open_file if mode == "open" else pfd.save_file
                self.request.native = ask(title, start, native)

    @property
    def active(self) -> bool:
        return self.request is not None

    def gui(self) -> None:
        """Each frame: poll a native dialog, or draw the browser while a request is open."""
        req = self.request
        if req is None:
            return
        if req.native is not None:
            if not req.native.ready(0):
                return
            picked = req.native.result()
            self.request = None
            path = picked[0] if isinstance(picked, list) and picked else picked
            if path:
                req.on_chosen(Path(path))
            return
        popup = req.title + "##file-browser"
        if not self._opened:
            imgui.open_popup(popup)
            self._opened = True
        imgui.set_next_window_size(imgui.ImVec2(640, 440), imgui.Cond_.appearing)
        if not imgui.begin_popup_modal(popup, None)[0]:
            return
        self._folder_line()
        entries = self._listing()
        imgui.begin_child("##listing", imgui.ImVec2(-1, -110), imgui.ChildFlags_.borders)
        imgui.push_id(str(self.directory))  # each folder's rows are its own (no highlight carried over)
        for name, is_dir in entries:
            label = ".. (parent folder)" if name == ".." else f"{name}/" if is_dir else name
            clicked = imgui.selectable(
                f"{label}##e", not is_dir and self.text == name, imgui.SelectableFlags_.allow_double_click
            )[0]
            if clicked:
                if is_dir and (imgui.is_mouse_double_clicked(0) or name == ".."):
                    self._enter(self.directory / name)
                elif not is_dir:
                    self.text = name
                    if imgui.is_mouse_double_clicked(0):
                        self.submit()
        imgui.pop_id()
        imgui.end_child()
        imgui.set_next_item_width(-1)
        if self._focus_path:  # typing goes to the path field as soon as the browser opens
            imgui.set_keyboard_focus_here()
            self._focus_path = False
        entered, self.text = imgui.input_text("##path", self.text, imgui.InputTextFlags_.enter_returns_true)
        if entered:
            self.submit()
        imgui.set_next_item_width(-1)
        dropdown_esc = self._filter_combo([label for label, _ in req.filters])
        if self.error:
            imgui.text_colored(imgui.ImVec4(1.0, 0.45, 0.45, 1.0), self.error)
        elif self.notice:
            imgui.text_colored(imgui.ImVec4(1.0, 0.75, 0.35, 1.0), self.notice)
        else:
            builtin = f", or {BUILTIN_PREFIX}NAME ({', '.join(BUILTIN)})" if req.mode == "open" else ""
            imgui.text_disabled(f"a name, a path relative to this folder, or an absolute path{builtin}")
        if imgui.button("Open" if req.mode == "open" else "Save", imgui.ImVec2(100, 0)):
            self.submit()
        imgui.same_line()
        escape = imgui.is_key_pressed(imgui.Key.escape, False) and not dropdown_esc
        if imgui.button("Cancel", imgui.ImVec2(100, 0)) or escape:
            self.request = None
        if self.request is None:
            imgui.close_current_popup()
        imgui.end_popup()

    def _filter_combo(self, labels: list[str]) -> bool:
        """The file-type filter; whether Esc closed its open dropdown (and only that) this frame."""
        current = labels[min(self.filter_index, len(labels) - 1)] if labels else ""
        opened = imgui.begin_combo("##filter", current)
        if not opened:
            return False
        for k, label in enumerate(labels):
            if imgui.selectable(label, k == self.filter_index)[0]:
                self.filter_index = k
        escaped = imgui.is_key_pressed(imgui.Key.escape, False)
        if escaped:
            imgui.close_current_popup()
        imgui.end_combo()
        return escaped

    def _folder_line(self) -> None:
        if imgui.small_button("up"):
            self._enter(self.directory.parent)
        imgui.same_line()
        imgui.text(str(self.directory))

    def _listing(self) -> list[tuple[str, bool]]:
        """The folder's sub-folders, then its files that pass the filter (hidden ones left out)."""
        req = self.request
        exts = req.filters[min(self.filter_index, len(req.filters) - 1)][1] if req is not None else ()
        try:
            items = list(os.scandir(self.directory))
        except OSError as e:
            self.error = f"{self.directory}: {e.strerror or e}"
            return [("..", True)]
        dirs, files = [], []
        for item in items:
            if item.name.startswith("."):
                continue
            try:
                is_dir = item.is_dir()
            except OSError:
                continue
            if is_dir:
                dirs.append(item.name)
            elif not exts or item.name.lower().endswith(exts):
                files.append(item.name)
        return (
            [("..", True)]
            + [(d, True) for d in sorted(dirs, key=str.lower)]
            + [(f, False) for f in sorted(files, key=str.lower)]
        )

    def _enter(self, directory: Path) -> None:
        directory = directory.resolve()
        if not directory.is_dir():
            self.error = f"{directory}: no such folder"
            return
        if not os.access(directory, os.R_OK | os.X_OK):
            self.error = f"{directory}: permission denied"
            return
        if directory != self.directory and self.request is not None and self.request.mode == "open":
            self.text = ""  # a file picked in the folder left is not one of this folder's
        self.directory, self.error, self.notice = directory, "", ""

    def submit(self) -> None:
        """Take the path field: a folder is entered; a file is checked, then handed to the request."""
        req = self.request
        if req is None:
            return
        text = self.text.strip()
        if not text:
            self.error = "type a file name or pick one from the list"
            return
        if req.mode == "open" and text.startswith(BUILTIN_PREFIX):  # a scene embedded in the package
            if text[len(BUILTIN_PREFIX) :] not in BUILTIN:
                self.error = f"{text}: no such built-in scene; choose from {', '.join(sorted(BUILTIN))}"
                return
            self.request, self.error = None, ""
            req.on_chosen(Path(text))
            return
        path = Path(os.path.expanduser(text))
        if not path.is_absolute():
            path = self.directory / path
        if path.is_dir():
            self._enter(path)
            self.text = ""
            return
        if req.mode == "open":
            if not path.is_file():
                self.error = f"{path}: no such file"
                return
        else:
            if not path.suffix:
                path = path.with_suffix(".json")
            if not path.parent.is_dir():
                self.error = f"{path.parent}: no such folder"
                return
            if not writable(path.parent):
                self.error = f"{path.parent}: permission denied (the folder is read-only)"
                return
        self.request = None
        self.error = ""
        self.directory = path.parent
        req.on_chosen(path)
