"""Fixtures of the headless editor tests."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.ui.driver import Items
from tests.ui.headless import HeadlessImGui


@pytest.fixture
def gui() -> Iterator[HeadlessImGui]:
    """A headless imgui context (no window) for one test."""
    h = HeadlessImGui()
    yield h
    h.close()


@pytest.fixture
def items() -> Iterator[Items]:
    """Where each widget of the test's frames was drawn, by label (see tests/ui/driver.py)."""
    with Items() as recorded:
        yield recorded
