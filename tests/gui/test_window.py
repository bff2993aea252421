"""The real editor in a real window under Xvfb: optimize, scrub, adopt, then look at the screenshot.

Runs the app in its own process (a process that made an EGL context must not open a GLX window), through
the test-side driver tests/gui/scripted.py.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from optimo_rt.io.png import read_png
from tests.conftest import ROOT


@pytest.fixture(scope="module")
def display() -> Iterator[str]:
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("needs Xvfb for a real window (apt-get install xvfb; .ci/run installs it)")
    for n in range(91, 120):
        if not Path(f"/tmp/.X11-unix/X{n}").exists() and not Path(f"/tmp/.X{n}-lock").exists():
            break
    proc = subprocess.Popen([xvfb, f":{n}", "-screen", "0", "1600x1000x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    for _ in range(100):
        if Path(f"/tmp/.X11-unix/X{n}").exists():
            break
        time.sleep(0.05)
    try:
        yield f":{n}"
    finally:
        proc.terminate()
        proc.wait(10)


def _run_app(display: str, tmp_path: Path, *args: str, name: str = "shot") -> tuple[dict, np.ndarray]:  # type: ignore[type-arg]
    shot, report = tmp_path / f"{name}.png", tmp_path / f"{name}.json"
    env = dict(os.environ, DISPLAY=display, HOME=str(tmp_path), XDG_STATE_HOME=str(tmp_path / "state"),
               PYTHONPATH=str(ROOT), OPTIMO_RT_NO_NATIVE_DIALOGS="1")  # fmt: skip
    proc = subprocess.run(
        [sys.executable, "-m", "tests.gui.scripted", *args, "--screenshot", str(shot), "--report", str(report)],
        env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(report.read_text()), read_png(shot)[:, :, :3]


def test_optimize_scrub_adopt_in_the_real_window(display: str, tmp_path: Path) -> None:
    report, img = _run_app(
        display, tmp_path, "builtin:waving", "--frames", "150", "--optimize", "--scrub-and-adopt"
    )
    assert report["script"] == ["optimize", "scrub", "adopt"]
    assert report["evaluations"] > 0 and report["iterates"] == report["evaluations"]
    assert report["undo"].startswith("adopt iterate ") and report["dirty"]
    assert img.shape == (720, 1280, 3)
    h, w = img.shape[:2]
    px = img.astype(int)
    # the viewport: its background fills a large block of the upper middle, with the character in it
    upper = px[60 : h // 2, w // 4 : 3 * w // 4]
    background = np.all(np.abs(upper - [51, 54, 61]) <= 3, axis=2)
    assert background.mean() > 0.3
    character = (upper[:, :, 0] > 110) & (upper[:, :, 0] > upper[:, :, 2] + 25)
    assert character.sum() > 300
    # the curve editor: curves in the plot colours below the viewport
    lower = px[h // 2 :, w // 5 : 4 * w // 5]
    green = (lower[:, :, 1] > 170) & (lower[:, :, 0] < 120) & (lower[:, :, 2] < 140)
    blue = (lower[:, :, 2] > 200) & (lower[:, :, 0] < 140) & (lower[:, :, 1] < 190)
    assert green.sum() > 100 and blue.sum() > 100
    # the heat band: a long run of "hot" colours (dark red to yellow) across one row of the curve editor
    # (in its own strip above the plot, right of the curve editor's legend)
    strip = lower[:, lower.shape[1] // 3 :]
    hot = (strip[:, :, 0] > 60) & (strip[:, :, 2] < 40) & (strip[:, :, 0] > strip[:, :, 1] + 30)
    assert hot.sum(axis=1).max() > 0.5 * strip.shape[1]


def _heat_row(img: np.ndarray) -> np.ndarray:  # type: ignore[type-arg]
    """The heat band's pixels: the row of the curve editor with the longest run of hot colours."""
    h, w = img.shape[:2]
    lower = img[h // 2 :, w // 5 : 4 * w // 5].astype(int)
    strip = lower[:, lower.shape[1] // 3 :]  # its own strip above the plot, right of the legend
    hot = (strip[:, :, 0] > 60) & (strip[:, :, 2] < 40) & (strip[:, :, 0] > strip[:, :, 1] + 30)
    row = int(np.argmax(hot.sum(axis=1)))
    assert hot[row].sum() > 0.5 * strip.shape[1]
    return strip[row][hot[row]]


def test_a_scripted_session_open_optimize_stop_scrub_adopt_save_reopen(display: str, tmp_path: Path) -> None:
    from optimo_rt.io.scenes import load_scene, save_scene
    from optimo_rt.model.builtin import waving
    from optimo_rt.solver.problem import build_problem

    scene_file, saved = tmp_path / "waving.json", tmp_path / "take.json"
    save_scene(waving(), scene_file)
    steps = [f"open:{scene_file}", "optimize", "evaluations:250", "stop", "finished", "scrub:0.6", "frames:3",
             "adopt", f"save-as:{saved}", "frames:3"]  # fmt: skip
    report, img = _run_app(
        display,
        tmp_path,
        "builtin:fox-tail",
        "--frames",
        "1500",
        "--session",
        ";".join(steps),
        name="session",
    )
    assert report["script"] == steps  # every step took effect, in order, before the frame limit
    assert report["path"] == str(saved) and not report["dirty"]  # saved through the in-app browser
    assert report["undo"].startswith("adopt iterate ")
    assert 0 < report["evaluations"] <= 300  # stopped soon after the 250th
    original, adopted = load_scene(scene_file), load_scene(saved)
    x0, x1 = build_problem(original).x0, build_problem(adopted.with_weights(original.settings.weights)).x0
    assert x0.shape == x1.shape and not np.allclose(x0, x1)  # the file holds the adopted tangents
    px = img.astype(int)
    h, w = px.shape[:2]
    # the optimizer panel (right quarter) marks the adopted iterate on its cost plot in yellow
    right = px[: h * 5 // 6, 3 * w // 4 :]  # above the status bar (the panel's lines wrap to its width)
    marker = (right[:, :, 0] > 200) & (right[:, :, 1] > 170) & (right[:, :, 2] < 110)
    assert np.any(marker.sum(axis=0) > 20)  # a vertical line, not a speck
    band_before = _heat_row(img)
    # reopen the saved file in a new editor: the document, its band and its scale come back as they were
    report2, img2 = _run_app(display, tmp_path, str(saved), "--frames", "30", name="reopened")
    assert report2["path"] == str(saved) and not report2["dirty"] and report2["undo"] is None
    band_after = _heat_row(img2)
    n = min(len(band_before), len(band_after))
    assert n > 0.5 * w * 0.4
    # one scale per scene (its original motion's): the same colours after the reopen
    assert np.abs(band_before[:n] - band_after[:n]).mean() < 12
