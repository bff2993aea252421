from __future__ import annotations

import warnings
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest

from optimo_rt.model.scene import Scene, Weights

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"


def shared_file(relative: str) -> Path:
    """A file of ../shared/data, or a skip that says why when the folder is absent."""
    path = SHARED_DATA / relative
    if not path.exists():
        pytest.skip(f"needs the shared test data {path} (absent here: a fresh clone has no ../shared)")
    return path


def paper_world(scene: Scene) -> Scene:
    """The paper's naive optimization: global regularization 0, no joint limits, no keyed extent (the
    setting whose phenomena the paper shows; the defaults keep the motion an animator's)."""
    settings = replace(scene.settings, weights=Weights(0.0), joint_limits=False, keep_keyed_extent=False)
    return replace(scene, settings=settings)


@pytest.fixture(autouse=True)
def _workers_end_with_their_test() -> Iterator[None]:
    """A test's solver threads (a run it closed, a session it left running) end with the test, as they
    end at the process's exit: none runs on into the next test or into pytest's own report (where a
    thread importing alongside pytest's assertion rewriter hits CPython 3.11's shared AST depth counter:
    "SystemError: AST constructor recursion depth mismatch", python/cpython#106905)."""
    yield
    from optimo_rt.solver import workers

    workers.end_all()


@pytest.fixture
def stick_figure_path() -> Path:
    return shared_file("optimo-scenes/scene-stick-figure.json")


@pytest.fixture(autouse=True)
def _no_unchecked_mujoco_warning() -> Iterator[None]:
    """A MuJoCo warning that no test catches fails the test that raised it (a test expecting one
    catches it itself, with ``warnings.catch_warnings``). Not ``filterwarnings = error``: the warning
    is raised from MuJoCo's C callback, where an exception aborts the process. Other warnings go on to
    pytest's summary as before."""
    from optimo_rt.solver.mujoco_warnings import MujocoWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MujocoWarning)
        yield
    said = [str(w.message) for w in caught if issubclass(w.category, MujocoWarning)]
    for w in caught:
        if not issubclass(w.category, MujocoWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if said:
        pytest.fail(f"{len(said)} MuJoCo warning(s) no test checks, the first: {said[0]}")
