"""Recently opened and saved files (File > Open recent): newest first, at most ``RECENT_MAX``, kept in
the state folder beside the autosaves. A file no longer there is left out; a list that cannot be read
or written is no list (never an error: it only saves a trip through the browser)."""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path

from optimo_rt.ui.document_controller import is_builtin
from optimo_rt.ui.files import autosave_dir

RECENT_MAX = 8


def recent_file() -> Path:
    return autosave_dir().parent / "recent.json"


def recent() -> list[Path]:
    """The recent files that still exist, newest first."""
    try:
        names = json.loads(recent_file().read_text())
    except (OSError, ValueError):
        return []
    if not isinstance(names, list):
        return []
    return [Path(n) for n in names if isinstance(n, str) and Path(n).is_file()][:RECENT_MAX]


def remember(path: Path) -> None:
    """``path`` was opened or saved: first in the list (a built-in scene is no file, and stays out)."""
    if is_builtin(path):
        return
    path = path.resolve()
    names = [str(p) for p in [path, *(p for p in recent() if p != path)]][:RECENT_MAX]
    target = recent_file()
    with contextlib.suppress(OSError):
        target.parent.mkdir(parents=True, exist_ok=True)
        temporary = target.with_name(f".{target.name}.{os.getpid()}")
        temporary.write_text(json.dumps(names))
        temporary.replace(target)  # whole or not at all: two editors never leave half a list
