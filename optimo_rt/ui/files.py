"""The file controller: open, save, autosave and crash recovery, each tied to its document.

Every editor autosaves into a file of its own, named after its document (the file's stem and a hash
of its absolute path, or "untitled" and the time the document began) and its process, so several
editors autosave side by side. The autosave holds the document's current state: it is rewritten
shortly after every change (an undo included) and removed when the document equals its file again.
An autosave whose editor is no longer running is offered for recovery, named by its document; one
that cannot be read is reported and kept, never deleted. Recovering makes the autosave's document
the editor's document (its path included), so Save writes where the work came from.

UI thread only, except the autosave writer (a thread that only serializes immutable scenes).
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import os
import re
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from optimo_rt.errors import InputError
from optimo_rt.io.atomic import write_text_atomic
from optimo_rt.io.jsondoc import load_json
from optimo_rt.io.native import native_from_scene, scene_from_native
from optimo_rt.io.scenes import load_scene, native_path, save_scene
from optimo_rt.model.key_reduction import reduction_hint
from optimo_rt.model.scene import Scene
from optimo_rt.pids import pid_alive as _pid_alive  # tests stand in for it as files._pid_alive
from optimo_rt.ui.document_controller import DocumentController

AUTOSAVE_FORMAT = "optimo-rt-autosave"
AUTOSAVE_DELAY = 1.5  # seconds after the last change: the autosave follows the document closely
AUTOSAVE_SUFFIX = ".autosave.json"
_SERIALS = itertools.count(1)


def autosave_dir() -> Path:
    base = os.environ.get("XDG_STATE_HOME") or os.path.join(os.path.expanduser("~"), ".local", "state")
    return Path(base) / "optimo-rt" / "autosave"



def import_note(path: Path | str, line: str) -> str:
    """An import warning as the editor lists it: the file's name once, then what was found (a reader's
    warning that begins with the path it read is not prefixed again)."""
    path = Path(path)
    for named in (str(path), str(path.resolve()), path.name):
        if line.startswith(named + ": "):
            line = line[len(named) + 2 :]
            break
    return f"{path.name}: {line}"


@dataclass(frozen=True)
class Autosave:
    """An autosave left by an editor that did not close cleanly."""

    file: Path  # the autosave itself
    document: Path | None  # the document it belongs to (None: untitled)
    title: str  # how the prompt names it: the document's path, or "untitled: SCENE (started ...)"
    written: str  # when it was last written (local time)
    scene: Scene | None  # None: it cannot be read (see error)
    error: str = ""
    source: Path | None = None  # the file an untitled document was imported from


class FileController:
    """Files of one editor's document: open, save, its autosave, and the recovery of others."""

    def __init__(self, doc: DocumentController, warn: Callable[[str], None] | None = None) -> None:
        self.doc = doc
        self.warn = warn or (lambda _: None)
        self.began = time.time()
        self.serial = next(_SERIALS)  # tells apart untitled documents begun in one second
        self._autosave_file: Path | None = None
        self._autosaved: Scene | None = doc.scene  # what the autosave holds (or the file, when clean)
        self._changed_at = time.monotonic()
        self._pending = False  # a change not yet in the autosave
        self._writer = _Writer()

    # -- open and save -----------------------------------------------------------------------------
    def load(self, path: Path, animation: str | None = None) -> tuple[Scene, Path | None, list[str]]:
        """Read a scene (InputError on failure; ``animation``: a glTF's, else its first); its warnings;
        the path Save may write back to."""
        warnings: list[str] = []
        scene = load_scene(path, animation, warn=warnings.append)
        hint = reduction_hint(scene)
        if hint:
            warnings.append(hint)
        return scene, native_path(path), warnings

    def open(self, path: Path) -> list[str]:
        """Make the scene in ``path`` the document (its own history); returns the import's warnings."""
        scene, target, warnings = self.load(path)
        self.take(path, scene, target)
        return warnings

    def take(self, path: Path, scene: Scene, target: Path | None) -> None:
        """Make ``scene``, read from ``path`` (by :meth:`load`, any thread), the document."""
        self.discard_autosave()
        self.doc.replace_document(scene, target, source=path.resolve())
        self.began = time.time()
        self._autosaved = scene

    def new(self, scene: Scene) -> None:
        """Make ``scene`` a new, untitled document (no file: Save asks for a name)."""
        self.discard_autosave()
        self.doc.replace_document(scene, None)
        self.began = time.time()
        self.serial = next(_SERIALS)
        self._autosaved = scene

    def save(self, path: Path | None = None) -> Path:
        """Write the document (atomically) to ``path`` or its own file; OSError / ValueError on failure."""
        target = path or self.doc.document.path
        if target is None:
            raise ValueError("no file name yet: use Save As")
        scene = self.doc.scene
        save_scene(scene, target)
        self.doc.saved_as(scene, Path(target))
        self.discard_autosave()
        self._autosaved = scene
        return Path(target)

    # -- autosave ----------------------------------------------------------------------------------
    def autosave_file(self) -> Path:
        """This editor's autosave for its current document."""
        path = self.doc.document.path
        if path is not None:
            absolute = str(Path(path).resolve())
            digest = hashlib.sha1(absolute.encode()).hexdigest()[:10]
            stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", Path(path).stem)[:40] or "scene"
            name = f"{stem}-{digest}"
        else:
            began = time.strftime("%Y%m%d-%H%M%S", time.localtime(self.began))
            name = f"untitled-{began}-{self.serial}"
        return autosave_dir() / f"{name}-{os.getpid()}{AUTOSAVE_SUFFIX}"

    def autosave(self, force: bool = False) -> bool:
        """Keep the autosave equal to the document: rewritten after a change (``AUTOSAVE_DELAY`` after
        the last one, or now with ``force``), removed when the document equals its file."""
        document = self.doc.document
        scene = document.scene
        now = time.monotonic()
        if scene is not self._autosaved:
            self._autosaved = scene
            self._changed_at = now
            self._pending = True
        if not self._pending or document.in_gesture:
            return False
        if not force and now - self._changed_at < AUTOSAVE_DELAY:
            return False
        self._pending = False
        target = self.autosave_file()
        if self._autosave_file is not None and self._autosave_file != target:
            self._writer.remove(self._autosave_file)  # the document was renamed (Save as)
        self._autosave_file = target
        if not document.dirty:
            self._writer.remove(target)
            if force:
                self._writer.flush()
            return False
        started = time.strftime("%Y-%m-%d %H:%M", time.localtime(self.began))
        absolute = str(Path(document.path).resolve()) if document.path is not None else None
        # an unsaved document (a new one, or an import that has no native file yet) is named by its scene
        title = absolute or f"untitled: {scene.name} (started {started})"
        source = self.doc.source
        meta = {
            "format": AUTOSAVE_FORMAT,
            "version": 1,
            "document": absolute,
            "source": str(Path(source).resolve()) if source is not None else None,  # an import's file
            "title": title,
            "pid": os.getpid(),
            "written": time.strftime("%Y-%m-%d %H:%M:%S"),
        }
        self._writer.write(target, meta, scene, self.warn)
        if force:
            self._writer.flush()
        return True

    def discard_autosave(self) -> None:
        """Remove this editor's autosave (the work is saved, or the animator discarded it)."""
        self._pending = False
        for f in {self._autosave_file, self.autosave_file()}:
            if f is not None:
                self._writer.remove(f)
        self._writer.flush()
        self._autosave_file = None

    def close(self) -> None:
        self._writer.flush()

    # -- recovery ----------------------------------------------------------------------------------
    def recover(self, found: Autosave) -> None:
        """Make ``found`` the document: its own path (Save writes there), unsaved, undo back to the
        file on disk where that file can still be read."""
        assert found.scene is not None
        self.discard_autosave()
        on_disk: Scene | None = None
        if found.document is not None and found.document.exists():
            with contextlib.suppress(InputError):
                on_disk = load_scene(found.document)
        if on_disk is not None:
            self.doc.replace_document(on_disk, found.document)
            self.doc.push(found.scene, "recover autosave")
        else:
            self.doc.replace_document(found.scene, found.document, saved=False, source=found.source)
        self._autosaved = None  # the recovered work is autosaved under this editor's name at once
        self.autosave(force=True)
        with contextlib.suppress(OSError):
            found.file.unlink()


def find_autosaves() -> list[Autosave]:
    """Autosaves of editors that are not running any more, newest first (unreadable ones included)."""
    found: list[Autosave] = []
    directory = autosave_dir()
    if not directory.is_dir():
        return found
    for f in sorted(directory.glob("*" + AUTOSAVE_SUFFIX), key=_mtime, reverse=True):
        pid = _pid_of(f.name)
        if pid == os.getpid() or _pid_alive(pid):
            continue  # an editor running now, side by side with this one
        found.append(read_autosave(f))
    return found


def read_autosave(f: Path) -> Autosave:
    written = time.strftime("%Y-%m-%d %H:%M", time.localtime(_mtime(f)))
    try:
        doc = load_json(f)
        if not isinstance(doc, dict) or doc.get("format") != AUTOSAVE_FORMAT:
            raise InputError(str(f), "(top level)", "not an optimo-rt autosave")
        document, source = doc.get("document"), doc.get("source")
        title = doc.get("title") if isinstance(doc.get("title"), str) else f.name
        scene = scene_from_native(doc.get("scene"), str(f))
        return Autosave(
            f, Path(document) if isinstance(document, str) else None, str(title), written, scene,
            source=Path(source) if isinstance(source, str) else None,
        )  # fmt: skip
    except InputError as e:
        return Autosave(f, None, f.name, written, None, e.line())


def _pid_of(name: str) -> int:
    m = re.search(r"-(\d+)" + re.escape(AUTOSAVE_SUFFIX) + "$", name)
    return int(m.group(1)) if m else -1


def _mtime(f: Path) -> float:
    try:
        return f.stat().st_mtime
    except OSError:
        return 0.0


class _Writer:
    """Writes autosaves on a thread of its own (a large scene takes a while to serialize)."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._jobs: list[tuple[Path, dict[str, Any] | None, Scene | None, Callable[[str], None]]] = []
        self._busy = False
        self._running = False

    def write(self, path: Path, meta: dict[str, Any], scene: Scene, warn: Callable[[str], None]) -> None:
        self._put((path, meta, scene, warn))

    def remove(self, path: Path) -> None:
        self._put((path, None, None, lambda _: None))

    def _put(self, job: tuple[Path, dict[str, Any] | None, Scene | None, Callable[[str], None]]) -> None:
        with self._cond:
            self._jobs = [j for j in self._jobs if j[0] != job[0]] + [job]  # the latest per file wins
            if not self._running:
                self._running = True
                threading.Thread(target=self._run, name="optimo-autosave", daemon=True).start()
            self._cond.notify_all()

    def flush(self) -> None:
        with self._cond:
            while self._jobs or self._busy:
                self._cond.wait(0.1)

    def _run(self) -> None:
        while True:
            with self._cond:
                if not self._jobs:
                    self._running = False
                    return
                path, meta, scene, warn = self._jobs.pop(0)
                self._busy = True
            try:
                if scene is None or meta is None:
                    with contextlib.suppress(FileNotFoundError):
                        path.unlink()
                else:
                    path.parent.mkdir(parents=True, exist_ok=True)
                    write_text_atomic(path, json.dumps({**meta, "scene": native_from_scene(scene)}))
            except OSError as e:
                warn(f"{path}: autosave failed: {e.strerror or e}")
            finally:
                with self._cond:
                    self._busy = False
                    self._cond.notify_all()
