"""A process that optimizes ends with its own exit status and all of its output, even when it exits while
the solver is still evaluating (a script that ends early, the editor quitting mid-run, Ctrl+C).

Before the solver's threads were joined at exit, such a process crashed in the interpreter's teardown
(SIGSEGV, status 139, buffered output lost) in about 7 runs of 10: see :mod:`optimo_rt.solver.workers`.
"""

from __future__ import annotations

import subprocess
import sys
import threading

from optimo_rt.solver import workers

LINES = 2000
STATUS = 3

# Leaves two solvers running and exits: a ThreadSession of its own (the command line's and a script's
# way) and an editor run closed on a thread of its own (the editor quitting). It first routes a MuJoCo
# warning through the tool's handler, and prints block-buffered lines (stdout is a pipe) that only the
# interpreter's teardown flushes.
EXITING = f"""
import sys, time, warnings
import mujoco
from optimo_rt.model.builtin import fox_tail, waving
from optimo_rt.model.scene import Weights
from optimo_rt.solver.dynamics import DofLayout  # installs the MuJoCo warning handler
from optimo_rt.solver.mujoco_warnings import MujocoWarning
from optimo_rt.solver.problem import build_problem
from optimo_rt.solver.session import SolverOptions, ThreadSession
from optimo_rt.ui.run_view import OptimizerRun, dispose

model = mujoco.MjModel.from_xml_string(
    '<mujoco><worldbody><body><joint type="hinge"/><geom size="0.1" mass="1"/></body></worldbody></mujoco>'
)
data = mujoco.MjData(model)
data.qpos[:] = 1e300
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    mujoco.mj_step(model, data)
assert any(issubclass(w.category, MujocoWarning) for w in caught)

endless = SolverOptions(max_evaluations=100_000)
session = ThreadSession(build_problem(waving()), Weights(), endless)
session.start()
run = OptimizerRun(fox_tail(), endless)
while session.status().evaluations < 3 or run.session is None or run.status().evaluations < 3:
    time.sleep(0.005)
dispose(run)
assert session.status().state == "running"
for i in range({LINES}):
    print("line", i)
sys.exit({STATUS})
"""


def test_a_process_exiting_mid_optimization_keeps_its_status_and_output() -> None:
    outcomes = []
    for _ in range(8):  # the crash came in about 7 runs of 10: 8 clean runs are no luck
        proc = subprocess.run([sys.executable, "-c", EXITING], capture_output=True, text=True, timeout=300)
        outcomes.append(proc.returncode)
        assert proc.returncode == STATUS, (outcomes, proc.stderr[-2000:])
        assert proc.stdout.splitlines() == [f"line {i}" for i in range(LINES)]


def test_end_all_stops_and_joins_workers_and_those_they_start() -> None:
    """The exit hook's own work, in this process: each worker is stopped and joined, also one that a
    worker starts while the hook waits for it (the editor's run setup starts its solver)."""
    stops = [threading.Event(), threading.Event()]
    ended: list[str] = []

    def solver() -> None:
        stops[1].wait()
        ended.append("solver")

    def setup() -> None:
        stops[0].wait()
        workers.spawn("test-solver", solver, stops[1].set)
        ended.append("setup")

    first = workers.spawn("test-setup", setup, stops[0].set)
    assert first in workers.running() and first.daemon
    workers.end_all()
    assert ended == ["setup", "solver"]
    assert not any(t.name.startswith("test-") for t in workers.running())
    assert not any(t.name.startswith("test-") and t.is_alive() for t in threading.enumerate())
