"""A plugin that allocates without bound is contained: its code runs under a memory budget
(``OPTIMO_PLUGIN_MEMORY_MB``), past which its MemoryError ends that run with one line naming the
plugin term; no output is written and the scene is untouched. The child processes run under an
outer address-space cap far above the budget, so a guard that failed could not take the machine
down, and would show as the plain "raised MemoryError" line instead of the budget's."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from optimo_rt import plugins

HOG = """
import numpy as np
from optimo_rt.plugins import register_term

if {at_load}:
    keep = [np.ones(2**20) for _ in range(10**6)]  # 8 MB a step, touched: 8 TB if nothing stops it

calls = [0]

def hog(ctx):
    calls[0] += 1
    if calls[0] >= 3:  # the start and a first step are fine, then it grows without end
        keep = []
        while True:
            keep.append(np.ones(2**20))
    return np.zeros(len(ctx.times))

register_term("hog", hog)
"""
BUDGET_MB = 256
OUTER_CAP = 16 << 30  # bytes of address space the child may have at all


def _outer_cap() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (OUTER_CAP, OUTER_CAP))


def _run(tmp_path: Path, at_load: bool) -> tuple[subprocess.CompletedProcess[str], Path, bytes]:
    plugin = tmp_path / "hog.py"
    plugin.write_text(HOG.format(at_load=at_load))
    scene = tmp_path / "scene.json"
    assert subprocess.run(
        [sys.executable, "-m", "optimo_rt", "convert", "builtin:waving", str(scene)], capture_output=True
    ).returncode == 0
    before = scene.read_bytes()
    out = tmp_path / "out.json"
    done = subprocess.run(
        [sys.executable, "-m", "optimo_rt", "optimize", str(scene), "--plugin", str(plugin),
         "--term", "plugin:hog:1", "--algorithm", "bobyqa", "-o", str(out)],
        capture_output=True, text=True, timeout=600, preexec_fn=_outer_cap,
        env=dict(os.environ, OPTIMO_PLUGIN_MEMORY_MB=str(BUDGET_MB)),
    )  # fmt: skip
    return done, out, before


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the guard is Linux's RLIMIT_AS")
def test_a_term_that_allocates_without_bound_ends_its_run_with_one_line(tmp_path: Path) -> None:
    done, out, before = _run(tmp_path, at_load=False)
    errors = [line for line in done.stderr.splitlines() if "error" in line]
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr and len(errors) == 1, done.stderr
    assert "plugin term 'hog'" in errors[0] and f"{BUDGET_MB} MiB" in errors[0], errors[0]
    assert not out.exists()
    assert (tmp_path / "scene.json").read_bytes() == before


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the guard is Linux's RLIMIT_AS")
def test_a_plugin_that_allocates_without_bound_as_it_loads_is_refused(tmp_path: Path) -> None:
    done, out, before = _run(tmp_path, at_load=True)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert "hog.py" in lines[0] and "failed to load" in lines[0] and f"{BUDGET_MB} MiB" in lines[0]
    assert not out.exists() and (tmp_path / "scene.json").read_bytes() == before


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the guard is Linux's RLIMIT_AS")
def test_the_guard_holds_while_plugin_code_runs_and_gives_the_limit_back(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("OPTIMO_PLUGIN_MEMORY_MB", "64")
    before = resource.getrlimit(resource.RLIMIT_AS)
    with plugins.memory_guard():
        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
        with plugins.memory_guard():  # a second term at once (another thread) shares the one limit
            assert resource.getrlimit(resource.RLIMIT_AS)[0] == soft
        assert resource.getrlimit(resource.RLIMIT_AS)[0] == soft
        assert soft != resource.RLIM_INFINITY
        with pytest.raises(MemoryError):
            bytearray(128 << 20)  # twice the budget
        bytearray(16 << 20)  # within it
    assert resource.getrlimit(resource.RLIMIT_AS) == before
