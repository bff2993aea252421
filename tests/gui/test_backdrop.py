"""The real window: the docked area painted by the clear looks as ImGui's own blending of the two
background layers made it (the same screenshot, pixel for pixel, but for the status bar's FPS)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from optimo_rt.io.png import read_png
from tests.conftest import ROOT
from tests.gui.test_window import display  # noqa: F401  (the Xvfb fixture)

CHILD = """
import sys
from optimo_rt.ui import backdrop
backdrop.CLEAR_PAINTS = {clear_paints}
from tests.gui.scripted import main
sys.exit(main(sys.argv[1:]))
"""


def _shot(screen: str, tmp_path: Path, clear_paints: bool) -> np.ndarray:  # type: ignore[type-arg]
    shot, report = tmp_path / f"{clear_paints}.png", tmp_path / f"{clear_paints}.json"
    env = dict(os.environ, DISPLAY=screen, HOME=str(tmp_path), XDG_STATE_HOME=str(tmp_path / "state"),
               PYTHONPATH=str(ROOT), OPTIMO_RT_NO_NATIVE_DIALOGS="1")  # fmt: skip
    code = CHILD.format(clear_paints=clear_paints)
    args = ["gui", "builtin:waving", "--frames", "20", "--screenshot", str(shot), "--report", str(report)]
    proc = subprocess.run([sys.executable, "-c", code, *args], env=env, capture_output=True, text=True,
                          timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert json.loads(report.read_text())["frames"] >= 20
    return read_png(shot)[:, :, :3].astype(int)


def test_the_docked_area_looks_as_imgui_blended_it(display: str, tmp_path: Path) -> None:  # noqa: F811
    painted, blended = _shot(display, tmp_path, True), _shot(display, tmp_path, False)
    docked = slice(21, 690)  # below the menu bar, above the status bar (its FPS figure differs)
    diff = np.abs(painted[docked] - blended[docked]).max(axis=2)
    # the same but for rounding, and for the rounded outer corners of the dock space, where the
    # windows' rounding showed one background layer (a few pixels)
    ys, xs = np.nonzero(diff > 1)
    h, w = diff.shape
    near_corner = (np.minimum(ys, h - 1 - ys) <= 3) & (np.minimum(xs, w - 1 - xs) <= 3)
    assert len(ys) <= 16 and near_corner.all()
    # and it is the theme's background: darcula-darker's WindowBg (35, 36, 38, alpha 221/255) twice
    # over black, as hand-computed in tests/ui/test_backdrop.py
    assert np.all(painted[660, 1100] == [34, 35, 37])  # the optimizer panel's empty lower part
