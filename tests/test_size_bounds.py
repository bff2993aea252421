"""Sizes are bounded up front (optimo_rt.model.limits): joints, frames, samples x joints, keys, pixels.

A scene past a bound is refused when it is read, before any work (the problem is never built; a
BVH's header is enough, its frames are not parsed), with one line naming the file, what exceeded
and the bound. Expected figures are counted here from the documents the tests write.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from optimo_rt import cli
from optimo_rt.errors import InputError
from optimo_rt.io.scenes import load_scene
from optimo_rt.model import limits
from tests.conftest import shared_file
from tests.test_fuzz import assert_input_error, native_doc, write_json


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    """Any command that gets as far as building the optimization problem fails the test."""

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("the work began before the size was checked")

    monkeypatch.setattr(cli, "build_problem", refuse)


def _star_bvh(joints: int, frames: int, rows: int) -> str:
    """A root with ``joints - 1`` children (no end sites), ``frames`` announced, ``rows`` written."""
    lines = ["HIERARCHY", "ROOT root", "{", "  OFFSET 0 0 0", "  CHANNELS 3 Zrotation Yrotation Xrotation"]
    for k in range(joints - 1):
        lines += [f"  JOINT j{k}", "  {", "    OFFSET 0 1 0", "    CHANNELS 3 Zrotation Yrotation Xrotation"]
        lines += ["    End Site", "    {", "      OFFSET 0 0 0", "    }", "  }"]  # zero: no bone
    lines += ["}", "MOTION", f"Frames: {frames}", "Frame Time: 0.01"]
    lines += [" ".join([f"{10 * (-1) ** r}"] * (3 * joints)) for r in range(rows)]  # a key on every frame
    return "\n".join(lines) + "\n"


def test_a_million_frames_of_one_joint_are_refused_before_the_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], no_work: None
) -> None:
    """It ended after 40 s in a MemoryError."""
    doc = native_doc()
    doc["joints"] = doc["joints"][:1]
    doc["joints"][0]["channels"]["rot_z"]["keys"] = [[0.0, 0.0, 0.0, -1.0, 1.0], [1e6, 1.0, 0.0, -1.0, 1.0]]
    doc["frames"].update(min=0.0, max=1e6)
    doc["ik_handles"] = []
    src = write_json(tmp_path / "long.json", doc)
    says = f"1,000,000 frames; the bound is {limits.MAX_FRAMES:,} frames"
    assert_input_error(["info", str(src)], capsys, str(src), says)


def test_a_bvh_past_the_keys_is_refused_from_its_header(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], no_work: None
) -> None:
    """200 joints x 10,000 frames: `info` took 198 s and 5.2 GB. The file here announces its frames
    and holds none: the refusal comes from the header (parsing the frames would say 0 values)."""
    src = tmp_path / "big.bvh"
    src.write_text(_star_bvh(200, 10_000, 0))
    says = f"{200 * 3 * 10_000:,} keys; the bound is {limits.MAX_KEYS:,} keys"
    assert_input_error(["info", str(src)], capsys, str(src), says)
    assert_input_error(["optimize", str(src)], capsys, str(src), says)


def test_samples_x_joints_are_the_quadratures_nodes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], no_work: None
) -> None:
    """A key on every frame (mocap): each frame gets pieces of Gauss-Legendre nodes; the product is
    counted from the nodes the cost integral holds, not from the frames (30x fewer here)."""
    from optimo_rt.io.bvh import scene_from_bvh
    from optimo_rt.model.sampling import scene_quadrature

    joints = 40
    frames = limits.MAX_JOINT_SAMPLES // joints // 20  # frames x joints is 1/20 of the bound
    src = tmp_path / "long.bvh"
    src.write_text(_star_bvh(joints, frames, frames))
    scene, _ = scene_from_bvh(src)  # the reader alone, without the bounds
    samples = len(scene_quadrature(scene).times)
    assert samples * joints > limits.MAX_JOINT_SAMPLES >= frames * joints
    says = f"{samples:,} samples x {joints} joints = {samples * joints / 1e6:.3g}M joint samples"
    assert_input_error(["info", str(src)], capsys, str(src), says)


def test_a_bvh_within_the_bounds_reads_as_before(tmp_path: Path) -> None:
    src = tmp_path / "small.bvh"
    src.write_text(_star_bvh(5, 3, 3))
    scene = load_scene(src)
    assert len(scene.rig.joints) == 5 and scene.max_frame - scene.min_frame == 2


def test_too_many_joints_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str], no_work: None) -> None:
    doc = native_doc()
    root = doc["joints"][0]["name"]
    extra = limits.MAX_JOINTS + 1 - len(doc["joints"])
    doc["joints"] += [{"name": f"x{k}", "parent": root, "offset": [0, 0.1, 0]} for k in range(extra)]
    src = write_json(tmp_path / "many.json", doc)
    says = f"{limits.MAX_JOINTS + 1:,} joints; the bound is {limits.MAX_JOINTS:,} joints"
    assert_input_error(["info", str(src)], capsys, str(src), says)


@pytest.mark.parametrize(
    ("sizes", "says"),
    [
        ((10.0, 3, limits.MAX_KEYS + 1, 11), f"{limits.MAX_KEYS + 1:,} keys; the bound is"),
        ((10.0, 3, limits.MAX_KEYS, 11), ""),
        ((1000.0, 500, 10, 8001), "8,001 samples x 500 joints = 4M joint samples"),
        ((999.0, 500, 10, 8000), ""),  # exactly the bound
    ],
)
def test_each_bound_is_inclusive(sizes: tuple[float, int, int, int], says: str) -> None:
    if not says:
        limits.check_size("x.json", "size", *sizes)
        return
    with pytest.raises(InputError) as e:
        limits.check_size("x.json", "size", *sizes)
    assert e.value.line().startswith("x.json: size: ") and says in e.value.line()


@pytest.mark.parametrize("clip", ["131_01", "131_03"])
def test_the_cmu_clips_stay_within_every_bound(clip: str) -> None:
    """Unreduced, with room: 3x for samples x joints (key reduction halves it), 10x for the others."""
    from optimo_rt.model.sampling import scene_quadrature

    path = shared_file(f"bvh/cmu_via_bvh11/{clip}.bvh")
    text = path.read_text()
    frames = int(text.split("Frames:")[1].split()[0])
    joints = text.count("JOINT") + 1 + text.count("End Site")  # at most: zero end sites are dropped
    scene = load_scene(path)
    assert len(scene.rig.joints) <= joints
    assert 3 * len(scene_quadrature(scene).times) * joints <= limits.MAX_JOINT_SAMPLES
    assert 10 * frames <= limits.MAX_FRAMES
    assert 10 * scene.key_count() <= limits.MAX_KEYS and 10 * joints <= limits.MAX_JOINTS
