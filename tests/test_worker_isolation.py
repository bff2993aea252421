"""The editor's solver process imports only the installed package and the plugins the user named.

A scene folder from someone else holds booby-trapped modules named like standard-library and
third-party modules; each writes a marker file when imported. The parent (run the way the
``optimo-rt`` console script runs: from a script outside that folder) optimizes through the process
worker with that folder as its working directory and a foreign folder on PYTHONPATH. No trap may
fire, and the child's ``sys.path`` (reported by a plugin loaded in the child) holds neither folder.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

TRAPPED = ("selectors", "signal", "numpy", "socket", "pickle", "threading", "mujoco")

TRAP = """
import os, pathlib
pathlib.Path({markers!r}, __name__ + "-" + str(os.getpid())).touch()
raise ImportError("booby trap " + __name__)
"""

PROBE = """
import json, os, sys
import numpy as np
import optimo_rt
from optimo_rt.plugins import register_term
with open(os.path.join({reports!r}, "probe-%d.json" % os.getpid()), "w") as f:
    json.dump({{"path": sys.path, "numpy": np.__file__, "package": optimo_rt.__file__}}, f)
register_term("probe", lambda ctx: np.zeros(len(ctx.times)))
"""

RUNNER = """
import json, os, sys
from dataclasses import replace
from optimo_rt.model.builtin import waving
from optimo_rt.model.terms import TermSpec
from optimo_rt.plugins import load_plugin
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.process import ProcessSession
from optimo_rt.solver.session import SolverOptions

plugin = sys.argv[1]
load_plugin(plugin)
scene = waving()
scene = replace(scene, settings=replace(scene.settings, terms=(TermSpec("plugin", 1.0, name="probe"),)))
session = ProcessSession(build_problem(scene), options=SolverOptions(max_evaluations=40, plugins=(plugin,)))
try:
    session.start()
    result = session.wait(timeout=120)
finally:
    session.close()
print(json.dumps({"pid": os.getpid(), "evaluations": result.evaluations, "terms": list(session.term_names)}))
"""


def _folders(tmp_path: Path) -> tuple[Path, Path, Path, Path, Path]:
    scene_dir, injected, runner_dir, markers, reports = (
        tmp_path / n for n in ("scene", "injected", "runner", "markers", "reports")
    )
    for d in (scene_dir, injected, runner_dir, markers, reports):
        d.mkdir()
    for name in TRAPPED:
        (scene_dir / f"{name}.py").write_text(TRAP.format(markers=str(markers)))
    (injected / "optimo_injected.py").write_text("")
    (runner_dir / "run.py").write_text(RUNNER)
    (tmp_path / "probe.py").write_text(PROBE.format(reports=str(reports)))
    return scene_dir, injected, runner_dir, markers, reports


def test_the_traps_fire_when_the_working_directory_is_on_the_path(tmp_path: Path) -> None:
    """The test's own check: a plain ``python -c`` in the scene folder does run the trap."""
    scene_dir, _, _, markers, _ = _folders(tmp_path)
    subprocess.run([sys.executable, "-c", "import selectors"], cwd=scene_dir, capture_output=True)
    assert [p.name.split("-")[0] for p in markers.iterdir()] == ["selectors"]


def _run_and_check(tmp_path: Path, python: str, pythonpath: list[str]) -> None:
    scene_dir, injected, runner_dir, markers, reports = _folders(tmp_path)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([*pythonpath, str(injected)]))
    done = subprocess.run(
        [python, str(runner_dir / "run.py"), str(tmp_path / "probe.py")],
        cwd=scene_dir,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    run = json.loads(done.stdout.splitlines()[-1])
    assert run["evaluations"] >= 2 and "plugin(probe)" in run["terms"]
    assert sorted(p.name for p in markers.iterdir()) == []  # no trap ran, in the parent or the child
    probes = {int(p.stem.split("-")[1]): json.loads(p.read_text()) for p in reports.iterdir()}
    assert len(probes) == 2 and run["pid"] in probes  # the parent loaded the plugin, and the child did
    parent = probes[run["pid"]]
    assert str(injected) in parent["path"]  # PYTHONPATH did reach the parent
    (child,) = (v for pid, v in probes.items() if pid != run["pid"])
    forbidden = {scene_dir.resolve(), injected.resolve(), runner_dir.resolve()}
    assert "" not in child["path"] and "." not in child["path"]
    assert not forbidden & {Path(p).resolve() for p in child["path"]}, child["path"]
    assert child["package"] == parent["package"]  # the same optimo_rt, wherever it lives
    # numpy came from the installed package, not from a folder the user did not name
    assert not any(v["numpy"].startswith(str(tmp_path)) for v in probes.values())


def test_the_solver_process_runs_no_code_from_the_scene_folder(tmp_path: Path) -> None:
    _run_and_check(tmp_path, sys.executable, [])


def test_a_source_tree_on_pythonpath_is_the_package_the_child_runs(tmp_path: Path) -> None:
    """The package not installed in the interpreter (or another copy installed there): the child runs
    the copy the parent imported through PYTHONPATH, and PYTHONPATH's other folders stay out."""
    base = getattr(sys, "_base_executable", sys.executable)
    probe = "import numpy, mujoco, nlopt"
    if base == sys.executable or subprocess.run([base, "-I", "-c", probe], capture_output=True).returncode:
        pytest.skip("needs a base interpreter outside this virtualenv that has numpy, mujoco and nlopt")
    _run_and_check(tmp_path, base, [str(Path(__file__).resolve().parents[1])])
