from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from optimo_rt.errors import InputError
from optimo_rt.io.scenes import load_scene, save_scene
from optimo_rt.model.builtin import fox_tail, waving
from optimo_rt.model.pose import pose_angles
from optimo_rt.model.terms import TermSpec, parse_term
from optimo_rt.solver.cost import Evaluator
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.session import SolverOptions, optimize_scene
from tests.conftest import ROOT


def _with(scene, *terms: TermSpec, torque_weight: float = 1.0):  # type: ignore[no-untyped-def]
    return replace(scene, settings=replace(scene.settings, terms=terms, torque_weight=torque_weight))


def test_parse_terms() -> None:
    t = parse_term("range:left_elbow.rot_z:-0.1:1.2:50")
    assert (t.kind, t.channel, t.lo, t.hi, t.weight, t.label) == (
        "range",
        "left_elbow.rot_z",
        -0.1,
        1.2,
        50.0,
        "range(left_elbow.rot_z)",
    )
    assert parse_term("jerk").weight == 1.0 and parse_term("pose:12:0.5").frame == 12.0
    for bad, needle in [
        ("range:elbow:0:1", "JOINT.rot_x"),
        ("range:a.rot_z:1:0", "below"),
        ("spin:1", "unknown term"),
        ("jerk:-1", "finite number >= 0"),
        ("pose", "pose:FRAME"),
    ]:
        with pytest.raises(InputError) as e:
            parse_term(bad)
        assert needle in e.value.message and e.value.source == "--term"


def test_terms_at_the_original_and_their_breakdown() -> None:
    scene = _with(waving(), TermSpec("range", 2.0, channel="left_elbow.rot_z", lo=0.0, hi=1.5), TermSpec("jerk", 0.5),
                  TermSpec("pose", 1.0, frame=1.0))  # fmt: skip
    p = build_problem(scene)
    ev = Evaluator(p)
    assert ev.term_names == ("torque", "param", "traj", "range(left_elbow.rot_z)", "jerk", "pose@1", "limits")
    total, terms = ev.total(p.x0)
    assert terms[3] == 0.0  # inside its range
    assert terms[4] == pytest.approx(0.5)  # jerk is 1 (times its weight) for the original motion
    assert terms[5] > 0 and total == pytest.approx(sum(terms))
    full = ev.evaluate(p.x0)
    # the densities integrate to the timed terms: the heat band and the breakdown agree
    assert float(np.dot(ev.dt, full.density)) == pytest.approx(total - terms[1], rel=1e-12)


def test_range_penalty_grows_outside_the_range() -> None:
    tight = _with(fox_tail(), TermSpec("range", 1.0, channel="tail_01.rot_y", lo=-0.3, hi=0.3))
    p = build_problem(tight)
    value = Evaluator(p).total(p.x0)[1][3]
    # tail_01.rot_y swings to +-0.6: outside by up to 0.3 rad = 3 units of 0.1 rad, part of the time
    assert 0.5 < value < 9.0
    wider = _with(fox_tail(), TermSpec("range", 1.0, channel="tail_01.rot_y", lo=-0.5, hi=0.5))
    assert Evaluator(build_problem(wider)).total(p.x0)[1][3] < value


def test_with_a_range_term_the_motion_stays_inside() -> None:
    options = SolverOptions(max_evaluations=2000)
    free, _, _ = optimize_scene(waving(), options=options)
    ranged, result, session = optimize_scene(
        _with(waving(), TermSpec("range", 100.0, channel="left_shoulder.rot_z", lo=-1.35, hi=1.12)),
        options=options,
    )
    t = np.linspace(1, 48, 500)
    j = waving().rig.index("left_shoulder")
    assert pose_angles(free, t)[:, j, 2].max() > 1.15  # the naive optimization raises the arm past 1.12
    assert pose_angles(ranged, t)[:, j, 2].max() < 1.12 + 0.005
    assert "range(left_shoulder.rot_z)" in session.term_names and result.terms[0] < 0.6


def test_unknown_channel_in_a_range_term() -> None:
    with pytest.raises(InputError) as e:
        Evaluator(build_problem(_with(waving(), TermSpec("range", 1.0, channel="tail.rot_z", lo=0, hi=1))))
    assert "tail.rot_z" in e.value.message and e.value.place == "settings.terms[0]"


def test_terms_are_stored_in_the_scene(tmp_path: Path) -> None:
    scene = _with(waving(), TermSpec("range", 3.0, channel="spine.rot_z", lo=-0.2, hi=0.2), TermSpec("plugin", 2.0, name="style"),
                  torque_weight=0.5)  # fmt: skip
    path = tmp_path / "s.json"
    save_scene(scene, path)
    assert load_scene(path).settings.terms == scene.settings.terms
    assert load_scene(path).settings.torque_weight == 0.5


PLUGIN = """
import numpy as np
from optimo_rt.plugins import register_term

def elbow_bent(ctx):
    return np.maximum(ctx.angles[:, ctx.joint("left_elbow"), 2] - 0.5, 0.0) ** 2

register_term("elbow_bent", elbow_bent)
"""


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "optimo_rt", *args], capture_output=True, text=True, cwd=ROOT, timeout=300
    )


def test_plugin_terms(tmp_path: Path) -> None:
    plugin = tmp_path / "style.py"
    plugin.write_text(PLUGIN)
    summary = tmp_path / "s.json"
    proc = _run("optimize", "builtin:waving", "--plugin", str(plugin), "--term", "plugin:elbow_bent:5", "--max-evals", "300",
                "-q", "--summary-json", str(summary))  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    s = json.loads(summary.read_text())
    assert s["terms_before"]["plugin(elbow_bent)"] > 0
    assert s["terms_after"]["plugin(elbow_bent)"] < s["terms_before"]["plugin(elbow_bent)"]


@pytest.mark.parametrize(
    ("source", "needle"),
    [
        ("def broken(:\n    pass\n", "line 1: syntax error"),
        (
            "import numpy\nraise RuntimeError('no licence')\n",
            "line 2: the plugin failed to load: RuntimeError: no licence",
        ),
        ("x = 1\n", "registered no term"),
    ],
)
def test_a_plugin_that_fails_to_load(tmp_path: Path, source: str, needle: str) -> None:
    plugin = tmp_path / "bad.py"
    plugin.write_text(source)
    out = tmp_path / "out.json"
    proc = _run("optimize", "builtin:waving", "--plugin", str(plugin), "-o", str(out))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and needle in proc.stderr and str(plugin) in proc.stderr
    assert not out.exists()


def test_a_plugin_term_that_raises_leaves_the_scene_as_it_was(tmp_path: Path) -> None:
    plugin = tmp_path / "raising.py"
    plugin.write_text(
        PLUGIN.replace("return np.maximum", "raise ZeroDivisionError('oops')\n    return np.maximum")
    )
    scene_path = tmp_path / "scene.json"
    save_scene(waving(), scene_path)
    before = scene_path.read_bytes()
    out = tmp_path / "out.json"
    proc = _run(
        "optimize",
        str(scene_path),
        "--plugin",
        str(plugin),
        "--term",
        "plugin:elbow_bent",
        "-o",
        str(out),
        "-q",
    )
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    assert "elbow_bent" in proc.stderr and "oops" in proc.stderr
    assert not out.exists() and scene_path.read_bytes() == before
    # a scene that names a plugin term without --plugin: a clear error
    proc = _run("optimize", "builtin:waving", "--term", "plugin:elbow_bent", "-o", str(out))
    assert proc.returncode == 2 and "--plugin" in proc.stderr and not out.exists()


@pytest.mark.parametrize("where", ["term", "result"])
def test_a_plugin_term_that_calls_sys_exit_ends_the_run_with_one_line(tmp_path: Path, where: str) -> None:
    """sys.exit in a term, or in the conversion of what it returns (the result check), hung the run for
    120 s: it is the user's code, but the tool stays in charge of its process."""
    plugin = tmp_path / "leaving.py"
    body = "sys.exit(3)" if where == "term" else "return Leaving()"
    plugin.write_text(
        "import sys\nfrom optimo_rt.plugins import register_term\n\n"
        "class Leaving:\n    def __array__(self, *args, **kwargs):\n        sys.exit(3)\n\n"
        f"def elbow_bent(ctx):\n    {body}\n\nregister_term('elbow_bent', elbow_bent)\n"
    )
    out = tmp_path / "out.json"
    proc = _run(
        "optimize",
        "builtin:waving",
        "--plugin",
        str(plugin),
        "--term",
        "plugin:elbow_bent",
        "-o",
        str(out),
        "-q",
    )
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "elbow_bent" in lines[0] and "sys.exit(3)" in lines[0]
    assert not out.exists()
