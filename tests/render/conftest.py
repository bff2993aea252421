from __future__ import annotations

import os
from collections.abc import Iterator
from typing import Any

import pytest


@pytest.fixture(scope="session")
def gl() -> Iterator[Any]:
    """One offscreen EGL context for the render tests (llvmpipe here); no DISPLAY is needed."""
    os.environ.pop("DISPLAY", None)
    from optimo_rt.render.context import standalone_context

    ctx = standalone_context()
    yield ctx
    ctx.release()
