"""kill -9 while ``optimize -o`` or ``convert`` writes onto an existing output: the output is always the
old complete file or the new complete file (issue #12, faults).

The kill lands at known moments of the write, not after guessed delays: a driver runs the real command
line with ``os.fsync`` / ``os.replace`` wrapped so that the process writes a marker file and waits at
that moment (before the temporary is flushed, after it is flushed but not renamed, after the rename);
the test kills it there with SIGKILL. One more kill lands while the work is still under way.
SIGINT during an optimization is covered by tests/test_signals.py (best kept, valid output).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from optimo_rt.io.bvh import read_bvh
from optimo_rt.io.scenes import load_scene

DRIVER = """
import os, sys, time
mode, mark = os.environ["FAULT_MODE"], os.environ["FAULT_MARK"]
real_fsync, real_replace = os.fsync, os.replace

def hold():
    open(mark, "w").close()
    time.sleep(600)  # until killed

def fsync(fd):
    if mode == "before-flush":
        hold()
    real_fsync(fd)
    if mode == "after-flush":
        hold()

def replace(src, dst):
    real_replace(src, dst)
    if mode == "after-rename":
        hold()

os.fsync, os.replace = fsync, replace
if mode == "mid-run":
    open(mark, "w").close()
from optimo_rt.cli import main
sys.exit(main(sys.argv[1:]))
"""

OLD = "the old output, complete\n"


def _kill_at(mode: str, argv: list[str], tmp_path: Path) -> None:
    """Run the command and SIGKILL it at ``mode``. "mid-run" kills it a while after it starts; a command
    that finished before that (a fast machine, a warm cache) is run again and killed sooner, so the kill
    always lands inside the run."""
    delays = (0.3, 0.1, 0.03, 0.01, 0.0) if mode == "mid-run" else (0.0,)
    for delay in delays:
        mark = tmp_path / "mark"
        mark.unlink(missing_ok=True)
        if _killed_after(mode, argv, tmp_path, mark, delay):
            return
    raise AssertionError(f"{argv} always finished before it could be killed")


def _killed_after(mode: str, argv: list[str], tmp_path: Path, mark: Path, delay: float) -> bool:
    driver = tmp_path / "driver.py"
    driver.write_text(DRIVER)
    env = dict(os.environ, FAULT_MODE=mode, FAULT_MARK=str(mark))
    proc = subprocess.Popen(
        [sys.executable, str(driver), *argv], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    try:
        give_up = time.monotonic() + 240  # a guard against a hung test, not a measurement
        while not mark.exists() and proc.poll() is None and time.monotonic() < give_up:
            time.sleep(0.005)
        assert mark.exists(), proc.communicate()[1].decode()
        time.sleep(delay)  # mid-run: somewhere inside loading, compiling or solving
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    if proc.returncode == 0 and mode == "mid-run":
        return False  # it finished first: the old-or-new check would not test a kill
    assert proc.returncode == -signal.SIGKILL
    return True


def _check_old_or_new(out: Path, mode: str) -> None:
    text = out.read_text(encoding="utf-8")
    if mode in ("before-flush", "after-flush"):
        assert text == OLD  # the new file was not yet in place: the old one stays whole
    elif mode == "after-rename":
        assert text != OLD
    if text != OLD:  # the new file, complete: our reader takes it
        if out.suffix == ".bvh":
            motion = read_bvh(out)
            assert len(motion.frames) > 0
        else:
            assert load_scene(out).rig.names == load_scene("builtin:waving").rig.names


MODES = ["mid-run", "before-flush", "after-flush", "after-rename"]


@pytest.mark.parametrize("mode", MODES)
def test_kill_9_during_optimize_onto_an_existing_output(mode: str, tmp_path: Path) -> None:
    out = tmp_path / "out.json"
    out.write_text(OLD)
    argv = ["optimize", "builtin:waving", "--max-evals", "3", "-q", "-o", str(out)]
    _kill_at(mode, argv, tmp_path)
    _check_old_or_new(out, mode)


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("ext", [".json", ".bvh"])
def test_kill_9_during_convert_onto_an_existing_output(mode: str, ext: str, tmp_path: Path) -> None:
    out = tmp_path / f"out{ext}"
    out.write_text(OLD)
    _kill_at(mode, ["convert", "builtin:waving", str(out)], tmp_path)
    _check_old_or_new(out, mode)
