"""``optimo-rt batch``: a library of clips through "import, reduce keys, optimize, check, export" on Dask.

One concern per module: :mod:`.plan` (what is done to every clip, and which clips), :mod:`.jobs` (one
clip, one idempotent job, run on a worker), :mod:`.manifest` (one JSON line per finished clip, resume),
:mod:`.engine` (Dask distributed behind ``concurrent.futures``), :mod:`.runner` (submitting, faults,
Ctrl+C), :mod:`.progress` (a progress bar or JSON lines), :mod:`.report` (HTML and CSV) and
:mod:`.commands` (the command line). Only :mod:`.engine`, :mod:`.progress` and :mod:`.report` import the
optional dependencies, through :func:`require`.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from optimo_rt.errors import InputError

EXTRA = "pip install 'optimo-rt[batch]'"
PACKAGES = {"distributed": "distributed", "rich": "rich", "matplotlib": "matplotlib", "bokeh": "bokeh"}


def require(module: str, what: str = "batch") -> ModuleType:
    """The module, or a one-line error that says what to install."""
    try:
        return importlib.import_module(module)
    except ImportError:
        package = PACKAGES.get(module.split(".")[0], module.split(".")[0])
        raise InputError(
            what, "", f"needs the Python package {package!r}, which is not installed: {EXTRA}"
        ) from None
