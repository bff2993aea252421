from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"


def shared_file(relative: str) -> Path:
    """A file of ../shared/data, or a skip that says why when the folder is absent."""
    path = SHARED_DATA / relative
    if not path.exists():
        pytest.skip(f"needs the shared test data {path} (absent here: a fresh clone has no ../shared)")
    return path


@pytest.fixture
def stick_figure_path() -> Path:
    return shared_file("optimo-scenes/scene-stick-figure.json")


_EXIT_STATUS: list[int] = []


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    _EXIT_STATUS.append(int(exitstatus))


def pytest_unconfigure(config: pytest.Config) -> None:
    """INVESTIGATION ONLY: with OPTIMO_TEST_HARD_EXIT=1 end with os._exit(status)."""
    import os

    if _EXIT_STATUS and os.environ.get("OPTIMO_TEST_HARD_EXIT") == "1":
        import sys

        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT_STATUS[-1])
