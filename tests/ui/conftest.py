"""Fixtures of the headless editor tests."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.ui.headless import HeadlessImGui


@pytest.fixture
def gui() -> Iterator[HeadlessImGui]:
    """A headless imgui context (no window) for one test."""
    h = HeadlessImGui()
    yield h
    h.close()
