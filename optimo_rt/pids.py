"""Whether a process of this machine still runs (an editor's autosave, a batch clip's running marker)."""

from __future__ import annotations

import os


def pid_alive(pid: int) -> bool:
    """True where ``pid`` names a running process (one of another user's counts: it cannot be signalled)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
