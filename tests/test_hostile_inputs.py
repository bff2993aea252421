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


# -- glTF fields that lie ----------------------------------------------------------------------------
def _first(doc: dict, kind: int) -> dict:
    return next(a for a in doc["accessors"] if a["componentType"] == kind)


def _joint_past_skin(doc: dict, blob: bytearray) -> None:
    """The first vertex's first influence names a joint past the skin's."""
    prim = doc["meshes"][0]["primitives"][0]
    a = doc["accessors"][prim["attributes"]["JOINTS_0"]]
    v = doc["bufferViews"][a["bufferView"]]
    at = v.get("byteOffset", 0) + a.get("byteOffset", 0)
    width = {5121: 1, 5123: 2}[a["componentType"]]
    blob[at : at + width] = (len(doc["skins"][0]["joints"]) + 5).to_bytes(width, "little")


def _ibm_not_affine(doc: dict, blob: bytearray) -> None:
    """The first inverse bind matrix's last row (column-major: element 3) is not 0 0 0 1."""
    a = doc["accessors"][doc["skins"][0]["inverseBindMatrices"]]
    at = doc["bufferViews"][a["bufferView"]].get("byteOffset", 0) + a.get("byteOffset", 0) + 3 * 4
    blob[at : at + 4] = np.float32(0.5).tobytes()


def _factor(doc: dict, blob: bytearray) -> None:
    doc["materials"] = [{"pbrMetallicRoughness": {"baseColorFactor": [1e400, 1, 1, 1]}}]
    for mesh in doc["meshes"]:
        for prim in mesh["primitives"]:
            prim["material"] = 0


GLTF_LIES = {
    "count-true": (lambda d, b: d["accessors"][0].__setitem__("count", True), "count must be a whole number"),
    "count-negative": (
        lambda d, b: d["accessors"][0].__setitem__("count", -1),
        "count must be a whole number",
    ),
    # pygltflib reads a count written as a string as its number: the export writes the number
    "count-string": (
        lambda d, b: d["accessors"][0].__setitem__("count", str(d["accessors"][0]["count"])),
        None,
    ),
    "joint-index-past-skin": (_joint_past_skin, "JOINTS_0 names joint"),
    "ibm-last-row": (_ibm_not_affine, "not an affine transform"),
    "view-offset-negative": (lambda d, b: d["bufferViews"][0].__setitem__("byteOffset", -8), "byteOffset"),
    "accessor-offset-negative": (lambda d, b: d["accessors"][1].__setitem__("byteOffset", -4), "byteOffset"),
    "path-null": (
        lambda d, b: d["animations"][0]["channels"][0]["target"].__setitem__("path", None),
        "target.path",
    ),
    "dev-zero": (lambda d, b: d["buffers"][0].__setitem__("uri", "/dev/zero"), "not a regular file"),
    "huge-buffer": (lambda d, b: d["buffers"][0].__setitem__("byteLength", 4 << 30), "byteLength"),
    "normalized-float": (
        lambda d, b: _first(d, 5126).__setitem__("normalized", True),
        "normalized is only for 8- and 16-bit",
    ),
    "ibm-not-mat4": (lambda d, b: d["skins"][0].__setitem__("inverseBindMatrices", 0), "must be float MAT4"),
    "min-max-lie": (
        lambda d, b: [a.__setitem__("min", [1e9] * len(a["min"])) for a in d["accessors"] if "min" in a],
        None,
    ),
    "factor-1e400": (_factor, "baseColorFactor"),
}


@pytest.mark.parametrize("name", sorted(GLTF_LIES))
def test_a_gltf_whose_fields_lie_is_refused_or_exported_valid(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Each lie ends in a one-line error naming the field, or (min/max, which the export writes anew)
    an export the Khronos validator accepts; never a traceback, a 4 GB read or an export it rejects."""
    from tests.gltf_validator import problems, validate
    from tests.test_fuzz import glb_parts, write_glb

    doc, blob = glb_parts()
    change, says = GLTF_LIES[name]
    change(doc, blob)
    src = write_glb(tmp_path / "lie.glb", doc, blob)
    out = tmp_path / "out.glb"
    if says is not None:
        error_line(["convert", str(src), str(out)], capsys, str(src), says)
        assert not out.exists()
        return
    assert main(["convert", str(src), str(out)]) == 0
    assert problems(validate(out)) == []


# -- rotations near 90 deg of pitch -------------------------------------------------------------------
def _zyx(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Rz Ry Rx (degrees) by scipy, a rotation library nobody here wrote."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("ZYX", np.stack([z, y, x], axis=-1), degrees=True).as_matrix()


PITCHES = np.array([-90.0, -90 + 1e-7, -89.999, 89.99, 90 - 1e-9, 90.0, 90 + 1e-6, 90.01, 91.0])


def test_euler_angles_across_the_pitch_singularity_rebuild_the_rotation() -> None:
    """At and near rot_y = +-90 deg (rot_x and rot_z turn about one axis), the angles read from a matrix
    rebuild it, by scipy's composition, to 1e-7 (Ry(90) Rx(30) read as Ry(90) was 30 deg off)."""
    from scipy.spatial.transform import Rotation

    from optimo_rt.model.ik import euler_xyz_from_matrix, euler_xyz_track

    rng = np.random.default_rng(7)
    y = np.repeat(PITCHES, 8)
    x, z = rng.uniform(-180, 180, len(y)), rng.uniform(-180, 180, len(y))
    x[0], z[0] = 30.0, 0.0  # the Ry(90) Rx(30), at -90 here and at +90 below
    x[5 * 8], z[5 * 8] = 30.0, 0.0
    r = _zyx(x, y, z)
    for near in (np.zeros((len(y), 3)), rng.uniform(-3, 3, (len(y), 3))):
        angles = euler_xyz_from_matrix(r, near)
        back = Rotation.from_euler("ZYX", angles[:, ::-1]).as_matrix()
        assert np.abs(back - r).max() < 1e-7
    angles = euler_xyz_track(r, np.zeros(3))
    back = Rotation.from_euler("ZYX", angles[:, ::-1]).as_matrix()
    assert np.abs(back - r).max() < 1e-7
    # along a track through the lock, the angles stay continuous (no jump of the split between x and z)
    sweep = np.linspace(80.0, 100.0, 201)  # passes 90 exactly
    r = _zyx(np.full_like(sweep, 30.0), sweep, np.full_like(sweep, 10.0))
    track = euler_xyz_track(r, np.zeros(3))
    assert np.abs(np.diff(np.degrees(track), axis=0)).max() < 5.0


def test_a_gltf_key_at_90_deg_of_pitch_converts_to_glb_and_back_unchanged(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A joint's keys sweeping its pitch through 90 deg (Ry(90) Rx(30) among them) come back out of
    ``convert`` x.glb y.glb as the same rotations (quaternions read with numpy, compared by angle)."""
    from scipy.spatial.transform import Rotation

    from tests.test_fuzz import glb_parts, write_glb

    doc, blob = glb_parts()
    sampler = doc["animations"][0]["samplers"][0]
    out = doc["accessors"][sampler["output"]]
    count = out["count"]
    y = np.linspace(80.0, 100.0, count)
    y[count // 2] = 90.0
    x = np.full(count, 30.0)
    z = np.where(np.arange(count) == count // 2, 0.0, 10.0)
    quats = Rotation.from_matrix(_zyx(x, y, z)).as_quat().astype("<f4")  # x, y, z, w as glTF
    at = doc["bufferViews"][out["bufferView"]].get("byteOffset", 0) + out.get("byteOffset", 0)
    blob[at : at + quats.nbytes] = quats.tobytes()
    src = write_glb(tmp_path / "pitch.glb", doc, blob)
    dst = tmp_path / "back.glb"
    assert main(["convert", str(src), str(dst)]) == 0, capsys.readouterr().err
    import pygltflib

    g = pygltflib.GLTF2().load(str(dst))
    anim = g.animations[0]
    channel = next(c for c in anim.channels if c.target.node == 0 and c.target.path == "rotation")
    acc = g.accessors[anim.samplers[channel.sampler].output]
    view = g.bufferViews[acc.bufferView]
    raw = g.binary_blob()[view.byteOffset + (acc.byteOffset or 0) :][: acc.count * 16]
    got = np.frombuffer(raw, dtype="<f4").reshape(-1, 4).astype(np.float64)
    assert len(got) == count
    diff = (Rotation.from_quat(got) * Rotation.from_quat(quats.astype(np.float64)).inv()).magnitude()
    assert np.degrees(diff).max() < 1e-3  # float32 quaternions


# -- BVH ----------------------------------------------------------------------------------------------
BVH = """HIERARCHY
ROOT hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT knee
  {
    OFFSET 0 -1 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 -1 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.04
0 0 0 0 0 0 0 0 0
0 0 0 0 0 0 10 0 0
"""

BVH_BREAKS = {
    "channels-negative": (("CHANNELS 3 Zrotation", "CHANNELS -2 Zrotation"), "-2 channels (0 to 6)"),
    "channels-too-many": (("CHANNELS 3 Zrotation", "CHANNELS 7 Zrotation"), "7 channels (0 to 6)"),
    "end-site-holds-a-joint": (
        (
            "      OFFSET 0 -1 0\n    }",
            "      OFFSET 0 -1 0\n      JOINT toe\n      {\n        OFFSET 0 0 1\n      }\n    }",
        ),
        "a JOINT inside the End Site of knee",
    ),
    "end-site-for-the-root": (("ROOT hips", "End Site"), "an End Site outside a joint"),
    "end-site-with-channels": (
        ("      OFFSET 0 -1 0\n    }", "      OFFSET 0 -1 0\n      CHANNELS 1 Xrotation\n    }"),
        "channels outside a joint",
    ),
}


def test_the_bvh_reproducer_reads() -> None:
    """The unbroken file reads (so each break below is what the error is about)."""
    import tempfile

    from optimo_rt.io.bvh import read_bvh

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "ok.bvh"
        path.write_text(BVH)
        motion = read_bvh(path)
    assert motion.names == ["hips", "knee", "knee_end"] and motion.frames.shape == (2, 9)


@pytest.mark.parametrize("name", sorted(BVH_BREAKS))
def test_a_broken_bvh_hierarchy_is_a_one_line_error(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A negative CHANNELS count hung the reader; an End Site holding a joint was a KeyError."""
    (old, new), says = BVH_BREAKS[name]
    assert old in BVH
    src = tmp_path / "broken.bvh"
    src.write_text(BVH.replace(old, new, 1))
    error_line(["info", str(src)], capsys, str(src), says)


# -- sizes ----------------------------------------------------------------------------------------------
def test_a_render_past_the_pixels_it_holds_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``render --size 8192x8192`` (8 frames: 537 million pixels) ran out of memory in the PNG encoder;
    the bound is stated before anything is drawn."""
    out = tmp_path / "sheet.png"
    error_line(
        ["render", "builtin:waving", "-o", str(out), "--size", "8192x8192"], capsys, "--size", "past the"
    )
    assert not out.exists()


def test_png_encoding_in_blocks_of_rows_reads_back_with_pillow() -> None:
    """The encoder compresses a few MB of rows at a time (no whole-image copies); Pillow reads back
    every pixel, across block boundaries, for grey, RGB and RGBA."""
    import io

    from PIL import Image

    from optimo_rt.io.png import encode_png

    rng = np.random.default_rng(3)
    for shape in ((1500, 2100), (1100, 2100, 3), (700, 1900, 4), (1, 17, 3)):
        image = rng.integers(0, 256, shape, dtype=np.uint8)
        back = np.asarray(Image.open(io.BytesIO(encode_png(image))))
        np.testing.assert_array_equal(back, image)
