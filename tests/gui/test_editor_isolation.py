"""The real editor, started the way the ``optimo-rt`` script starts it (a script in another folder; here
the test-side driver's, tests/gui/scripted.py), in a scene folder full of booby-trapped modules: pressing
Optimize (``--optimize``) runs the solver process, and no trap fires."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from tests.conftest import ROOT
from tests.gui.test_window import display  # noqa: F401  (the Xvfb fixture)
from tests.test_worker_isolation import TRAP, TRAPPED

RUNNER = "import sys\nsys.path.insert(1, {root!r})\nfrom tests.gui.scripted import main\nsys.exit(main())\n"


def test_optimize_in_the_editor_runs_no_code_from_the_scene_folder(display: str, tmp_path: Path) -> None:  # noqa: F811
    scene_dir, runner_dir, markers = tmp_path / "scene", tmp_path / "runner", tmp_path / "markers"
    for d in (scene_dir, runner_dir, markers):
        d.mkdir()
    for name in TRAPPED:
        (scene_dir / f"{name}.py").write_text(TRAP.format(markers=str(markers)))
    (runner_dir / "optimo-rt.py").write_text(RUNNER.format(root=str(ROOT)))
    report = tmp_path / "report.json"
    env = dict(os.environ, DISPLAY=display, HOME=str(tmp_path), XDG_STATE_HOME=str(tmp_path / "state"))
    proc = subprocess.run(
        [sys.executable, str(runner_dir / "optimo-rt.py"), "gui", "builtin:waving", "--frames", "120",
         "--optimize", "--worker", "process", "--report", str(report)],
        cwd=scene_dir, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert json.loads(report.read_text())["evaluations"] > 0  # the solver process did run
    assert sorted(p.name for p in markers.iterdir()) == []
