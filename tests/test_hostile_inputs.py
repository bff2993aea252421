"""Inputs that cannot hurt (issue 23, the third fuzz campaign): each kind it found, as a named minimal
reproducer. Every case ends in a clean exit: 0 with a right output, or 2 with one line naming the file
or option and the place, never a traceback, a hang or a memory blow-up. Bounds are the tool's stated ones
(:mod:`optimo_rt.model.limits`)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from optimo_rt.cli import main
from optimo_rt.io.native import native_from_scene
from optimo_rt.model import limits
from optimo_rt.model.builtin import BUILTIN


def error_line(argv: list[str], capsys: pytest.CaptureFixture[str], *says: str) -> str:
    rc = main(argv)
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if "warning:" not in ln]
    assert rc == 2, err
    assert len(lines) == 1 and lines[0].startswith("optimo-rt: error: "), err
    for s in says:
        assert s in lines[0], lines[0]
    return lines[0]


def write_json(path: Path, doc: object) -> Path:
    path.write_text(json.dumps(doc))
    return path


def keyed_channel(doc: dict) -> dict:
    return next(c for j in doc["joints"] for c in j["channels"].values() if len(c["keys"]) >= 3)


# -- handle lengths ----------------------------------------------------------------------------------
@pytest.mark.parametrize("length", [5e-324, 1e-300, 1e-9])
@pytest.mark.parametrize("command", ["info", "optimize"])
def test_a_handle_shorter_than_the_shortest_is_one_line_error(
    length: float, command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A 5e-324-frame handle made the quadrature's graded pieces endless (info and optimize hung; optimize
    grew to 22 GB): below limits.MIN_HANDLE it is refused, naming the key."""
    doc = native_from_scene(BUILTIN["waving"]())
    keyed_channel(doc)["keys"][1][4] = length
    src = write_json(tmp_path / "short.json", doc)
    argv = [command, str(src)] + (["--cost"] if command == "info" else ["--max-evals", "3", "-q"])
    error_line(argv, capsys, str(src), "key 1", "t_f", f"{limits.MIN_HANDLE:g} frames")


def test_a_handle_at_the_shortest_is_evaluated_in_bounded_work(tmp_path: Path) -> None:
    from optimo_rt.io.scenes import load_scene
    from optimo_rt.model.sampling import _graded, scene_quadrature

    assert len(_graded(0.0, 2.0, 1.0)) <= 61 and len(_graded(5e-324, 2.0, 1e7)) <= 61
    doc = native_from_scene(BUILTIN["waving"]())
    keyed_channel(doc)["keys"][1][4] = limits.MIN_HANDLE
    scene = load_scene(write_json(tmp_path / "at.json", doc))
    plain = scene_quadrature(load_scene("builtin:waving"))
    q = scene_quadrature(scene)
    assert len(plain.times) < len(q.times) < len(plain.times) + 6 * 2 * 61
    np.testing.assert_allclose(q.weights.sum(), scene.max_frame - scene.min_frame, rtol=1e-12)


# -- numbers and text JSON can hold that a scene cannot ----------------------------------------------
@pytest.mark.parametrize(
    ("token", "says"),
    [
        ("10000000000000000", "fps is outside the range"),  # an integer: 1e16 fps
        ("2" + "0" * 308, "an integer too large"),  # past any float: OverflowError before
        ("1" + "0" * 400, "401 digits is too large"),
        ("1" + "0" * 5000, "5001 digits is too large"),  # past Python's own digit limit
    ],
)
def test_integers_too_large_for_a_float_are_one_line_errors(
    token: str, says: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = json.dumps(native_from_scene(BUILTIN["waving"]())).replace('"fps": 24.0', f'"fps": {token}')
    assert token in text
    src = tmp_path / "big.json"
    src.write_text(text)
    for argv in (["info", str(src)], ["convert", str(src), str(tmp_path / "o.anim")]):
        error_line(argv, capsys, str(src), says)


@pytest.mark.parametrize("where", ["joint", "scene", "gltf-node", "gltf-animation"])
def test_lone_surrogates_in_names_are_one_line_errors(
    where: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A JSON escape "\\ud800" decodes to text no UTF-8 file can hold (UnicodeEncodeError in info)."""
    from tests.test_fuzz import glb_parts, write_glb

    if where.startswith("gltf"):
        doc, blob = glb_parts()
        doc["nodes" if where == "gltf-node" else "animations"][0]["name"] = "a\ud800"
        src = write_glb(tmp_path / "s.glb", doc, blob)
    else:
        native = native_from_scene(BUILTIN["waving"]())
        if where == "joint":
            native["joints"][-1]["name"] = "a\ud800"
        else:
            native["name"] = "a\ud800"
        src = write_json(tmp_path / "s.json", native)
    for argv in (["info", str(src)], ["convert", str(src), str(tmp_path / "o.bvh")]):
        error_line(argv, capsys, str(src), "lone surrogate")
