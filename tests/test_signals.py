"""Ctrl+C, SIGTERM and SIGHUP end ``optimize`` like a first Ctrl+C: best result kept, valid output,
``stopped_reason: stopped``, no traceback; also at start-up and twice in a row.

Signals at a known moment come from a plugin (loaded during start-up, or a cost term called by the
solver); signals from outside are sent once the run is seen to be under way (a marker file its cost
term writes), and that term holds the run open until the signal has arrived, so no timing is assumed.
The term logs every call with its thread and whether the signal had come: after it, no evaluation of
the run (thread ``optimo-solver``) and no result check (``optimo-check``) may begin, also inside a
long evaluation (a gradient by differences: hundreds of costs), so the process ends within one.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from optimo_rt import stopping
from optimo_rt.io.scenes import load_scene

PLUGIN = """
import os, signal, threading, time
import numpy as np
from optimo_rt import stopping
from optimo_rt.plugins import register_term

MODE = os.environ["OPTIMO_TEST_SIGNALS"]
LOG = os.environ["OPTIMO_TEST_LOG"]
if MODE == "load":
    os.kill(os.getpid(), signal.SIGINT)
if MODE == "load-twice":
    os.kill(os.getpid(), signal.SIGINT)
    os.kill(os.getpid(), signal.SIGINT)
calls = [0]

def term(ctx):
    calls[0] += 1
    with open(LOG, "a") as log:
        log.write(f"{threading.current_thread().name} {int(stopping.requested())}\\n")
    if MODE == "run-twice" and calls[0] == 5:  # the second once the first was handled, within 20 ms
        os.kill(os.getpid(), signal.SIGINT)
        soon = time.monotonic() + 0.02
        while not stopping.requested() and time.monotonic() < soon:
            time.sleep(0.001)
        os.kill(os.getpid(), signal.SIGINT)
    if (MODE == "wait" and calls[0] == 3) or (MODE == "wait-in-gradient" and calls[0] == 20):
        open(os.environ["OPTIMO_TEST_MARK"], "w").close()
        give_up = time.monotonic() + 120  # a guard against a hung test, not a measurement
        while not stopping.requested() and time.monotonic() < give_up:
            time.sleep(0.002)
    if (MODE == "block" and calls[0] == 3) or (MODE == "block-start" and calls[0] == 1):  # native code
        # that never reaches a checkpoint (in the run, or in its set-up: the start's cost)
        open(os.environ["OPTIMO_TEST_MARK"], "w").close()
        never = os.environ["OPTIMO_TEST_MARK"] + ".never"  # no one writes it
        give_up = time.monotonic() + 200  # a guard against a hung test, not a measurement
        while not os.path.exists(never) and time.monotonic() < give_up:
            time.sleep(0.01)
        with open(LOG, "a") as log:
            log.write("returned\\n")
    return np.zeros(len(ctx.times))

register_term("signals", term)
"""


def _command(tmp_path: Path, *more: str) -> list[str]:
    plugin = tmp_path / "signals.py"
    plugin.write_text(PLUGIN)
    return [
        sys.executable, "-m", "optimo_rt", "optimize", "builtin:waving", "--plugin", str(plugin),
        "--term", "plugin:signals:1", "--max-evals", "100000",
        "-o", str(tmp_path / "out.json"), "--summary-json", str(tmp_path / "summary.json"), *more,
    ]  # fmt: skip


def _env(mode: str, tmp_path: Path) -> dict[str, str]:
    return dict(
        os.environ,
        OPTIMO_TEST_SIGNALS=mode,
        OPTIMO_TEST_MARK=str(tmp_path / "running"),
        OPTIMO_TEST_LOG=str(tmp_path / "calls.log"),
    )


def _calls_after_the_signal(tmp_path: Path) -> list[str]:
    """The threads of the term's calls that began once the signal had come."""
    lines = (tmp_path / "calls.log").read_text().split("\n")
    return [line.split()[0] for line in lines if line.endswith(" 1")]


def _check_stopped(tmp_path: Path, code: int, stderr: str) -> dict[str, object]:
    assert code == 0, stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    assert "stopping: keeping the best result so far" in stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["stopped_reason"] == "stopped"
    assert summary["evaluations"] >= 1
    assert summary["cost_after"] <= summary["cost_before"]  # the best so far, at worst the start
    scene = load_scene(tmp_path / "out.json")  # a valid scene, the reader's full checks passed
    assert scene.rig.names == load_scene("builtin:waving").rig.names
    return summary


@pytest.mark.parametrize("mode", ["load", "load-twice"])
def test_ctrl_c_during_start_up_keeps_the_start_as_the_result(tmp_path: Path, mode: str) -> None:
    done = subprocess.run(
        _command(tmp_path), env=_env(mode, tmp_path), capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    written = load_scene(tmp_path / "out.json")
    if "before the run's first evaluation" in done.stderr:  # the set-up outlasted SETUP_PATIENCE
        summary = json.loads((tmp_path / "summary.json").read_text())
        assert summary["stopped_reason"] == "stopped before the first evaluation"
        assert summary["evaluations"] == 0 and summary["cost_before"] is None
    else:
        summary = _check_stopped(tmp_path, done.returncode, done.stderr)
        assert summary["cost_after"] == summary["cost_before"]  # stopped before the solver moved anything
    original = load_scene("builtin:waving")
    for ref in original.channel_refs():  # either way the motion as it was
        assert np.array_equal(written.channel(ref).keys, original.channel(ref).keys)


def test_two_ctrl_c_at_once_mid_run_end_like_one(tmp_path: Path) -> None:
    done = subprocess.run(
        _command(tmp_path), env=_env("run-twice", tmp_path), capture_output=True, text=True, timeout=300
    )
    summary = _check_stopped(tmp_path, done.returncode, done.stderr)
    assert summary["evaluations"] >= 5
    assert done.stderr.count("stopping:") == 1


def _signal_mid_run(tmp_path: Path, name: str, mode: str, *more: str) -> tuple[dict[str, object], list[str]]:
    """Run until the term says the run is under way, send signal ``name``; the checked summary and
    the threads of the term's calls after the signal."""
    code, stderr = _signal_when_marked(tmp_path, name, mode, *more)
    summary = _check_stopped(tmp_path, code, stderr)
    return summary, _calls_after_the_signal(tmp_path)


def _signal_when_marked(tmp_path: Path, name: str, mode: str, *more: str) -> tuple[int, str]:
    """Run until the term marks its moment, send signal ``name``; the exit code and stderr."""
    proc = subprocess.Popen(
        _command(tmp_path, *more),
        env=_env(mode, tmp_path),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        give_up = time.monotonic() + 240  # a guard against a hung test, not a measurement
        while not (tmp_path / "running").exists() and proc.poll() is None and time.monotonic() < give_up:
            time.sleep(0.01)
        assert (tmp_path / "running").exists(), proc.communicate()[1]
        proc.send_signal(getattr(signal, name))
        _, stderr = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return proc.returncode, stderr


@pytest.mark.parametrize("name", ["SIGTERM", "SIGINT"])
def test_a_signal_during_a_set_up_that_never_ends_writes_the_motion_as_it_was(
    tmp_path: Path, name: str
) -> None:
    """The start's own cost (computed while the run is set up) is held inside a call that never
    returns: the process writes the motion as it was, says so, and exits without waiting for it."""
    code, stderr = _signal_when_marked(tmp_path, name, "block-start")
    assert code == 0 and "Traceback" not in stderr, stderr
    assert "before the run's first evaluation: the motion is written as it was" in stderr
    assert "returned" not in (tmp_path / "calls.log").read_text()  # the exit did not wait for the call
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["stopped_reason"] == "stopped before the first evaluation"
    assert summary["evaluations"] == 0 and summary["cost_before"] is None and summary["check_skipped"]
    written, original = load_scene(tmp_path / "out.json"), load_scene("builtin:waving")
    for ref in original.channel_refs():
        assert np.array_equal(written.channel(ref).keys, original.channel(ref).keys)


@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_signal_from_outside_mid_run_keeps_the_best(tmp_path: Path, name: str) -> None:
    summary, after = _signal_mid_run(tmp_path, name, "wait")
    assert summary["evaluations"] >= 3
    # the evaluation in flight ends the run: no next one, and no result check (the process is ending)
    assert "optimo-solver" not in after and "optimo-check" not in after, after
    assert summary["check_skipped"] is True and summary["cost_after_check"] is None


@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM"])
def test_a_signal_inside_a_long_evaluation_gives_it_up(tmp_path: Path, name: str) -> None:
    """L-BFGS's gradient of a plugin term is 2n + 1 costs (n = 78 here); the signal comes at the 20th
    call, inside the first gradient: it is given up at the next cost, the start is the best so far."""
    summary, after = _signal_mid_run(tmp_path, name, "wait-in-gradient", "--algorithm", "lbfgs")
    assert summary["algorithm"] == "lbfgs"
    assert "optimo-solver" not in after and "optimo-check" not in after, after
    calls = (tmp_path / "calls.log").read_text().split("\n")
    assert sum(line.startswith("optimo-solver") for line in calls) == 19  # the 20th was the main thread's
    assert summary["cost_after"] == summary["cost_before"]


@pytest.mark.parametrize("name", ["SIGTERM", "SIGINT"])
def test_a_signal_ends_the_process_while_the_worker_is_still_blocked(tmp_path: Path, name: str) -> None:
    """The worker is held inside a call that never reaches a checkpoint (SuperLU's solve on a long
    clip, in kind): the process writes the best so far and exits without waiting for it, so the call
    never returns (its log line after the wait never comes), and no result check or plausibility
    report runs (the summary says why)."""
    summary, after = _signal_mid_run(tmp_path, name, "block")
    log = (tmp_path / "calls.log").read_text()
    assert "returned" not in log  # the exit did not wait for the blocked call
    assert log.split("\n")[2].startswith("optimo-solver")  # the third call, the blocked one: the run's
    assert summary["evaluations"] >= 2  # the start and the iterate before the blocked evaluation
    assert "optimo-check" not in after  # no result check began
    assert summary["check_skipped"] is True and summary["cost_after_check"] is None
    assert summary["plausibility"] is None and summary["plausibility_skipped"]


def test_release_gives_a_pending_ctrl_c_its_usual_effect() -> None:
    before = signal.getsignal(signal.SIGINT)
    with stopping.caught():
        os.kill(os.getpid(), signal.SIGINT)
        assert stopping.requested() and stopping.received() == (signal.SIGINT,)
        with pytest.raises(KeyboardInterrupt):
            stopping.release()
        assert not stopping.requested()
    assert signal.getsignal(signal.SIGINT) is before


@pytest.mark.slow
@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM"])
def test_a_signal_in_the_first_milliseconds_never_ends_it_inside_optimo_rt(tmp_path: Path, name: str) -> None:
    """The fuzz's 24 crashes: signals in the first 30 ms. Sent 4 ms later each time: either the
    interpreter had not reached optimo-rt yet (its usual death by the signal, or its own start-up
    traceback, no frame of ours), or the run stopped with its best written, exit 0."""
    command = [
        sys.executable, "-m", "optimo_rt", "optimize", "builtin:waving", "--max-evals", "2", "-q",
        "-o", str(tmp_path / "out.json"), "--summary-json", str(tmp_path / "summary.json"),
    ]  # fmt: skip
    ours = 0
    for delay_ms in range(0, 400, 4):
        if ours == 3:  # three runs reached optimo-rt's handler: the window before it is covered
            break
        for f in tmp_path.iterdir():
            f.unlink()
        proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(delay_ms / 1000)  # where the signal lands varies; every outcome is checked
        proc.send_signal(getattr(signal, name))
        _, stderr = proc.communicate(timeout=240)
        assert "optimo_rt" not in stderr, (delay_ms, stderr)  # no traceback through our code
        if proc.returncode == 0:
            ours += 1
            _check_stopped(tmp_path, 0, stderr + "stopping: keeping the best result so far")
        else:
            assert proc.returncode in (-getattr(signal, name), 1), (delay_ms, proc.returncode, stderr)
            assert not (tmp_path / "out.json").exists()
    assert ours > 0  # the later signals did reach optimo-rt's handler
