"""Every failure is one line on stderr: no warning before it, no argparse usage block, and a value that
starts with '-' is read as the option's value."""

from __future__ import annotations

from pathlib import Path

import pytest

from optimo_rt.cli import main
from optimo_rt.io.maya_anim import dumps_anim
from optimo_rt.model.builtin import waving


def _one_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and err.startswith("optimo-rt: error: "), err
    return err.strip()


def _exit_code(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as e:  # argparse ends through SystemExit
        return int(e.code or 0)


def test_numpy_warnings_do_not_print_before_the_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Non-weighted spline keys, two at one time: the slope computation divides by zero on the way to
    the error (numpy prints a RuntimeWarning, with its source line, for each)."""
    lines, in_keys, n = [], False, 0
    for line in dumps_anim(waving()).replace("weighted 1", "weighted 0").splitlines():
        line = line.replace(" fixed fixed ", " spline spline ")
        if line.strip() in ("keys {", "}"):
            in_keys, n = line.strip() == "keys {", 0
        elif in_keys:
            n += 1
            if n == 2:  # the second key at the first key's time
                line = "    " + " ".join([lines[-1].split()[0], *line.split()[1:]])
        lines.append(line)
    bad = tmp_path / "two-keys-at-one-time.anim"
    bad.write_text("\n".join(lines) + "\n")
    assert _exit_code(["convert", str(bad), str(tmp_path / "out.json"), "--onto", "builtin:waving"]) == 2
    assert _one_line(capsys).startswith(f"optimo-rt: error: {bad}: line ")


def test_a_warning_is_held_back_behind_an_error_and_shown_after_success(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    warns = "import warnings\nwarnings.warn('plugin overflow', RuntimeWarning)\n"
    failing = tmp_path / "failing.py"
    failing.write_text(warns)  # registers no term: an error
    assert _exit_code(["optimize", "--plugin", str(failing), "-q"]) == 2
    assert "registered no term" in _one_line(capsys)
    working = tmp_path / "working.py"
    working.write_text(
        warns + "from optimo_rt.plugins import register_term\nregister_term('w', lambda c: 0 * c.times)\n"
    )
    assert _exit_code(["optimize", "--plugin", str(working), "-q", "--max-evals", "5"]) == 0
    assert capsys.readouterr().err.splitlines() == ["optimo-rt: warning: RuntimeWarning: plugin overflow"]


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["render", "--frames"], "argument --frames: expected one argument"),
        (["optimize", "--bogus"], "unrecognized arguments: --bogus"),
        (["optimize", "--algorithm", "nope"], "argument --algorithm: invalid choice: 'nope'"),
        (["info"], "the following arguments are required: scene"),
        (["gui", "--frames", "-1e308"], "argument --frames: invalid int value: '-1e308'"),
    ],
)
def test_usage_errors_take_one_line(argv: list[str], needle: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert _exit_code(argv) == 2
    assert needle in _one_line(capsys)


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (
            ["render", "--frames", "-1e308", "-o", "x.png"],
            "--frames: -1e308: frames must lie in the scene's range",
        ),
        (["render", "--size", "-640x360", "-o", "x.png"], "--size: -640x360: expected WIDTHxHEIGHT"),
        (["optimize", "--reg", "-1e308"], "--reg: -1e+308: a weight must be a finite number >= 0"),
        (["optimize", "--kernel", "-5:-1"], "--kernel: -5:-1: expected CENTER:SIGMA"),
    ],
)
def test_values_that_start_with_a_dash_are_values(
    argv: list[str], line: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [str(tmp_path / w) if w == "x.png" else w for w in argv]
    assert _exit_code(argv) == 2
    assert _one_line(capsys).startswith(f"optimo-rt: error: {line}")
    assert not (tmp_path / "x.png").exists()
