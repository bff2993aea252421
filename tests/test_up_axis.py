"""``--up y|z|auto`` on every command that reads a BVH file: y reads it as it is, z turns it to Y up
((x, y, z) read as (x, z, -y)), auto turns it when the skeleton stands along Z (as before).

The expected offsets and root positions are the file's numbers, turned by hand below."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from optimo_rt.cli import main
from optimo_rt.io.scenes import load_scene

# a figure standing along Z (Blender's exporter): spine and head above the hips on z
Z_UP = """HIERARCHY
ROOT hips
{
  OFFSET 1 2 3
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT spine
  {
    OFFSET 0.5 0 10
    CHANNELS 3 Zrotation Yrotation Xrotation
    JOINT head
    {
      OFFSET 0 1 8
      CHANNELS 3 Zrotation Yrotation Xrotation
      End Site
      {
        OFFSET 0 0 4
      }
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.04
1 2 3 0 0 0 0 0 0 0 0 0
4 5 6 5 10 15 20 25 30 35 40 45
7 8 9 0 0 0 0 0 0 0 0 0
"""
FILE_OFFSETS = {"spine": (0.5, 0.0, 10.0), "head": (0.0, 1.0, 8.0)}
FILE_ROOT = [(1.0, 2.0, 3.0), (4.0, 5.0, 6.0), (7.0, 8.0, 9.0)]


def _turned(v: tuple[float, float, float]) -> tuple[float, float, float]:
    x, y, z = v
    return (x, z, -y)


def _offsets(path: Path, up: str, capsys: pytest.CaptureFixture[str]) -> tuple[dict[str, np.ndarray], str]:
    out = path.with_name(f"up_{up}.json")
    assert main(["convert", str(path), str(out), "--up", up]) == 0
    err = capsys.readouterr().err
    scene = load_scene(out)
    return {j.name: np.array(j.offset) for j in scene.rig.joints}, err


@pytest.mark.parametrize("up", ["auto", "y", "z"])
def test_up_chooses_how_a_bvh_is_read(tmp_path: Path, up: str, capsys: pytest.CaptureFixture[str]) -> None:
    src = tmp_path / "z_up.bvh"
    src.write_text(Z_UP)
    offsets, err = _offsets(src, up, capsys)
    turn = up in ("auto", "z")  # auto: this figure stands along Z
    for name, v in FILE_OFFSETS.items():
        np.testing.assert_allclose(offsets[name], _turned(v) if turn else v, atol=1e-12)
    # auto says what it did; an explicit choice is not second-guessed
    assert ("stands along Z" in err) == (up == "auto"), err


def test_up_z_turns_a_y_up_file_and_its_root_positions(tmp_path: Path) -> None:
    """--up z on a file that stands along Y (auto would leave it): the root's position channels turn
    too, sample for sample."""
    y_up = Z_UP.replace("OFFSET 0.5 0 10", "OFFSET 0.5 10 0").replace("OFFSET 0 1 8", "OFFSET 0 8 1")
    src = tmp_path / "y_up.bvh"
    src.write_text(y_up)
    scene = load_scene(src, up="z")
    spine = next(j for j in scene.rig.joints if j.name == "spine")
    np.testing.assert_allclose(spine.offset, _turned((0.5, 10.0, 0.0)), atol=1e-12)
    as_is = load_scene(src)  # auto: it stands along Y, nothing turned
    np.testing.assert_allclose(next(j for j in as_is.rig.joints if j.name == "spine").offset, (0.5, 10, 0))
    root = scene.rig.joints[0]
    frames = np.array([1.0, 2.0, 3.0])
    track = np.stack([root.translation[a].evaluate(frames)[0] for a in range(3)], axis=1)
    np.testing.assert_allclose(track, [_turned(p) for p in FILE_ROOT], atol=1e-9)


def test_optimize_reads_a_bvh_as_up_says(tmp_path: Path) -> None:
    src = tmp_path / "z_up.bvh"
    src.write_text(Z_UP)
    out = tmp_path / "o.json"
    assert main(["optimize", str(src), "--up", "y", "--max-evals", "1", "-q", "-o", str(out)]) == 0
    spine = next(j for j in load_scene(out).rig.joints if j.name == "spine")
    np.testing.assert_allclose(spine.offset, FILE_OFFSETS["spine"], atol=1e-12)


@pytest.mark.parametrize(
    "words",
    [["info", "x.bvh"], ["render", "x.bvh", "-o", "x.png"], ["gui", "x.bvh"], ["batch", "run", "x.bvh", "-o", "out"]],
)
def test_the_other_commands_that_read_a_bvh_take_up(words: list[str]) -> None:
    from optimo_rt.cli import build_parser

    assert build_parser().parse_args([*words, "--up", "z"]).up == "z"
    assert build_parser().parse_args(words).up == "auto"


def test_up_on_a_file_without_an_up_axis_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scene = tmp_path / "s.json"
    assert main(["convert", "builtin:waving", str(scene)]) == 0
    capsys.readouterr()
    assert main(["info", str(scene), "--up", "z"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--up" in err and "only a BVH file" in err, err
    json.loads(scene.read_text())  # the input untouched and readable
