"""Atomic file writes: a crash or a full disk never leaves a half-written document.

The data goes to a temporary file beside the target (``.NAME.optimo-tmp-PID-XXXXXXXX``), is flushed to
disk, given the mode the old file had (or the usual one), and renamed over the target. A symbolic link
is written through: its target is replaced, the link stays. A target that is not a regular file (a
terminal, a pipe, ``/dev/stdout``, ``/proc/self/fd/1``) is written directly, since it cannot be renamed
over. Temporary files that a killed process left beside the target are removed on the next write.
Errors name the path the caller gave, never the temporary file.
"""

from __future__ import annotations

import contextlib
import os
import re
import stat
import tempfile
from dataclasses import dataclass
from pathlib import Path

TEMP_MARK = ".optimo-tmp-"
_TEMP = re.compile(r"^\.(?P<name>.+)\.optimo-tmp-(?P<pid>\d+)-[A-Za-z0-9_]+$")


def write_target(path: str | os.PathLike[str]) -> tuple[Path, bool]:
    """Where a write of ``path`` lands, and whether it is written directly (not a regular file).

    A symbolic link resolves to its target (which may not exist yet). An existing path that is no
    regular file, or a link whose target cannot be named (``/proc/self/fd/1`` of a pipe or of a deleted
    file), is written directly."""
    given = Path(path)
    try:
        st = os.stat(given)
    except FileNotFoundError:
        return Path(os.path.realpath(given)), False
    except OSError:
        return given, False  # unreadable (a permission problem): the write reports it
    if stat.S_ISDIR(st.st_mode):
        return given, False
    real = Path(os.path.realpath(given))
    try:
        same = os.path.samefile(given, real)
    except OSError:
        same = False
    if not same or not stat.S_ISREG(st.st_mode):
        return given, True
    return real, False


def temp_name(target: Path) -> str:
    return f".{target.name}{TEMP_MARK}{os.getpid()}-"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's process
    return True


def remove_stale_temps(target: Path) -> list[Path]:
    """Remove the temporary files of ``target`` whose writing process is gone; the paths removed."""
    directory = target.parent
    removed: list[Path] = []
    try:
        names = os.listdir(directory)
    except OSError:
        return removed
    for name in names:
        m = _TEMP.match(name)
        if m is None or m.group("name") != target.name or _alive(int(m.group("pid"))):
            continue
        with contextlib.suppress(OSError):
            os.unlink(directory / name)
            removed.append(directory / name)
    return removed


def _named(e: OSError, path: str | os.PathLike[str]) -> OSError:
    """The same error, naming the path the caller gave (not a temporary file)."""
    return type(e)(e.errno, e.strerror or str(e), os.fspath(path))


@dataclass
class StagedWrite:
    """A write prepared on disk but not yet visible: :meth:`commit` makes it the file, :meth:`discard`
    drops it. Several outputs are staged first and committed together, so that one failing to write
    leaves none of them written."""

    path: str  # as the caller gave it
    target: Path
    data: bytes
    temp: Path | None  # None: written directly at commit

    def commit(self) -> None:
        try:
            if self.temp is None:
                with open(self.target, "wb") as f:
                    f.write(self.data)
            else:
                os.replace(self.temp, self.target)
                self.temp = None
        except OSError as e:
            self.discard()
            raise _named(e, self.path) from None

    def discard(self) -> None:
        if self.temp is not None:
            with contextlib.suppress(OSError):
                os.unlink(self.temp)
            self.temp = None


def stage_bytes(path: str | os.PathLike[str], data: bytes) -> StagedWrite:
    """Write ``data`` to a temporary file beside where ``path`` lands (see :func:`write_target`)."""
    target, direct = write_target(path)
    if direct:
        return StagedWrite(os.fspath(path), target, data, None)
    directory = target.parent if str(target.parent) else Path(".")
    remove_stale_temps(target)
    try:
        fd, tmp = tempfile.mkstemp(prefix=temp_name(target), suffix="", dir=directory)
    except OSError as e:
        raise _named(e, path) from None
    try:
        with os.fdopen(fd, "wb") as f:
            # mkstemp makes the file private; give it the mode the old file had, or the usual one
            try:
                mode = os.stat(target).st_mode & 0o7777
            except OSError:
                umask = os.umask(0)
                os.umask(umask)
                mode = 0o666 & ~umask
            os.fchmod(f.fileno(), mode)
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    except OSError as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise _named(e, path) from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return StagedWrite(os.fspath(path), target, data, Path(tmp))


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see the module's notes)."""
    stage_bytes(path, data).commit()


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    write_bytes_atomic(path, text.encode("utf-8"))
