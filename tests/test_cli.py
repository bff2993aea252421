from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from optimo_rt.cli import main
from optimo_rt.io.optimo_json import dumps_optimo
from optimo_rt.io.scenes import load_scene
from optimo_rt.model.builtin import waving


def test_optimize_writes_scene_and_summary(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, summary = tmp_path / "out.json", tmp_path / "summary.json"
    code = main(
        [
            "optimize",
            "builtin:fox-tail",
            "-o",
            str(out),
            "--summary-json",
            str(summary),
            "--reg",
            "0.5",
            "--kernel",
            "18:3",
            "--joint-reg",
            "tail_03=4",
            "--max-evals",
            "400",
        ]
    )
    assert code == 0
    s = json.loads(summary.read_text())
    for field in (
        "parameters",
        "evaluations",
        "seconds",
        "cost_before",
        "cost_after",
        "terms_before",
        "terms_after",
        "stopped_reason",
    ):
        assert field in s
    # 3 tail channels x 4 keys x (theta, t_b, t_f), less the first key's backward and the last key's
    # forward handle of each channel (nothing lies beyond them inside the range)
    assert s["parameters"] == 3 * 4 * 3 - 3 * 2
    assert set(s["terms_after"]) == {"torque", "param", "traj", "limits"}
    assert s["terms_before"]["limits"] == 0.0  # the keyed motion lies inside its (widened) limits
    assert s["cost_after"] < s["cost_before"]
    assert 1 <= s["evaluations"] <= 402
    scene = load_scene(out)
    assert scene.settings.weights.regularization == 0.5
    assert scene.settings.weights.joint_regularization["tail_03"] == 4.0
    assert scene.settings.weights.kernels[0].center == 18.0
    original = load_scene("builtin:fox-tail")
    for a, b in zip(original.rig.joints, scene.rig.joints, strict=True):
        for ca, cb in zip(a.channels, b.channels, strict=True):
            assert np.array_equal(ca.keys[:, :2], cb.keys[:, :2])
    assert "evaluations" in capsys.readouterr().out


def test_optimize_writes_optimo_format(tmp_path: Path) -> None:
    out = tmp_path / "out.json"
    assert (
        main(
            ["optimize", "builtin:fox-tail", "-q", "--max-evals", "80", "-o", str(out), "--format", "optimo"]
        )
        == 0
    )
    assert "joints" in json.loads(out.read_text())


def test_info_lists_the_scene(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["info", "builtin:conductor", "--cost"]) == 0
    text = capsys.readouterr().out
    # 3 target channels x 6 keys x 3, less per channel the outer handles (nothing lies beyond them) and
    # the last key's angle (key 31 < frame 36: the curve holds beyond it)
    assert f"{3 * 6 * 3 - 3 * 3} parameters" in text and "IK left_arm_ik: left_shoulder -> left_hand" in text
    assert "left_elbow (IK)" in text and "torque integral" in text


def _bad_scene(tmp_path: Path) -> Path:
    text = dumps_optimo(waving())
    p = tmp_path / "broken.json"
    p.write_text(text[:500])
    return p


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["optimize", "{bad}"], "broken.json: line"),
        (["optimize", "{missing}"], "missing.json: no such file"),
        (
            ["optimize", "builtin:waving", "--joint-reg", "elbow=3"],
            "--joint-reg: elbow=3: no joint or IK handle",
        ),
        (["optimize", "builtin:waving", "--joint-reg", "left_elbow"], "expected NAME=WEIGHT"),
        (["optimize", "builtin:waving", "--joint-reg", "left_elbow=-1"], "finite number >= 0"),
        (["optimize", "builtin:waving", "--kernel", "20"], "--kernel: 20: expected CENTER:SIGMA"),
        (["optimize", "builtin:waving", "--kernel", "20:0"], "--kernel: 20:0: expected CENTER:SIGMA"),
        (["optimize", "builtin:waving", "--reg", "nan"], "--reg"),
        (
            ["optimize", "builtin:jump", "--friction", "11"],
            "--friction: 11.0: a friction coefficient is from 0",
        ),
        (
            ["optimize", "builtin:jump", "--residual-kernel", "3"],
            "--residual-kernel: 3: expected CENTER:SIGMA",
        ),
        (["optimize", "builtin:jump", "--residual-weight", "-1"], "--residual-weight"),
        (["info", "builtin:walking"], "builtin:walking: no such built-in scene"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_no_output(tmp_path: Path, args: list[str], needle: str) -> None:
    out = tmp_path / "out.json"
    argv = [a.format(bad=_bad_scene(tmp_path), missing=tmp_path / "missing.json") for a in args]
    if argv[0] == "optimize":
        argv += ["-o", str(out), "--summary-json", str(tmp_path / "s.json")]
    proc = subprocess.run(
        [sys.executable, "-m", "optimo_rt", *argv], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert lines[0].startswith("optimo-rt: error: ") and needle in lines[0], lines[0]
    assert not out.exists() and not (tmp_path / "s.json").exists()


def test_nan_in_a_curve_is_named(tmp_path: Path) -> None:
    doc = json.loads(dumps_optimo(waving()))
    doc["joints"]["children"][0]["rot_z"]["curve"][2][1] = 1e999  # JSON "Infinity" is rejected by the parser
    p = tmp_path / "inf.json"
    p.write_text(json.dumps(doc).replace("Infinity", "NaN"))
    proc = subprocess.run([sys.executable, "-m", "optimo_rt", "info", str(p)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "inf.json: line " in proc.stderr and "NaN" in proc.stderr


def test_bobyqa_refuses_problems_too_large_for_it(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from optimo_rt.solver import session

    monkeypatch.setattr(session, "BOBYQA_MAX_PARAMETERS", 20)
    assert main(["optimize", "builtin:fox-tail", "--algorithm", "bobyqa", "-q"]) == 2
    err = capsys.readouterr().err
    assert (
        f"{3 * 4 * 3 - 3 * 2} tangent parameters are too many for BOBYQA" in err
        and "--algorithm lbfgs" in err
    )
    assert main(["optimize", "builtin:fox-tail", "-q", "--algorithm", "lbfgs", "--max-evals", "20"]) == 0


def test_the_editor_is_the_default_command(monkeypatch: pytest.MonkeyPatch) -> None:
    from optimo_rt import cli

    seen: list[object] = []
    monkeypatch.setattr(cli, "cmd_gui", lambda args: seen.append((args.scene, args.frames)) or 0)
    assert main([]) == 0 and main(["builtin:conductor", "--frames", "3"]) == 0
    assert seen == [("builtin:waving", None), ("builtin:conductor", 3)]


def test_a_free_root_run_reports_its_physics_before_and_after(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--root free on the waving figure (it stands on the ground): contacts detected, the summary holds
    the residual, support, sliding and torque before and after on the checked integral."""
    summary = tmp_path / "s.json"
    argv = ["optimize", "builtin:waving", "--root", "free", "--friction", "0.6", "--max-evals", "3"]
    assert main([*argv, "--summary-json", str(summary), "-q"]) == 0
    s = json.loads(summary.read_text())
    assert {"residual", "sliding", "ground"} <= set(s["terms_before"])
    before, after = s["physics_before"], s["physics_after"]
    assert before["stances"] == 8 and before["support"] == pytest.approx(1.0, abs=0.02)  # it stands
    assert before["residual_force"] < 0.01 and after["torque_rms"] < before["torque_rms"]
    # without contacts the ground would have to be the residual: the weight, all of it
    assert main([*argv, "--contacts", "off", "--summary-json", str(summary), "-q"]) == 0
    off = json.loads(summary.read_text())["physics_before"]
    assert off["residual_force"] == pytest.approx(1.0, abs=0.02) and "stances" not in off  # arms wave


def test_a_clip_too_long_for_its_free_roots_physics_runs_with_the_root_held_unless_asked(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A free root set by the scene (an imported clip's default) on a clip whose free physics would take
    minutes an evaluation: the run holds the root, says so, and the saved scene keeps its free root and
    its translations bit for bit; ``--root free`` asked for is refused in one line instead."""
    from optimo_rt.solver import free_cost

    jump = load_scene("builtin:jump")
    assert jump.settings.root == "free"
    passes, _, _ = free_cost.derivative_passes(free_cost.build_problem(jump))
    monkeypatch.setattr(free_cost, "MAX_DERIVATIVE_PASSES", passes - 1)  # the jump is now "too long"
    out, summary = tmp_path / "out.json", tmp_path / "s.json"
    assert (
        main(
            [
                "optimize",
                "builtin:jump",
                "--max-evals",
                "3",
                "-q",
                "-o",
                str(out),
                "--summary-json",
                str(summary),
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    assert "root free, held for this run" in err and f"{passes:,} MuJoCo passes" in err
    s = json.loads(summary.read_text())
    assert s["root"] == "fixed" and s["root_held"] and "physics_before" not in s
    assert "residual" not in s["terms_before"]  # the paper's model: joint torques
    saved = load_scene(str(out))
    assert saved.settings.root == "free"
    moved = list(jump.translation_refs())
    assert moved  # the jump's root travels: its translation curves, which a free root's run would shape
    for ref in moved:
        assert np.array_equal(saved.channel(ref).keys, jump.channel(ref).keys)  # held: not optimized
    assert main(["optimize", "builtin:jump", "--root", "free", "--max-evals", "3", "-q"]) == 2
    line = capsys.readouterr().err.strip()
    assert line.startswith("optimo-rt: error: builtin:jump: a free root's derivatives here take")
    assert "--root fixed" in line and "\n" not in line
