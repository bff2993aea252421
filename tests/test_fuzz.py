"""Bad input never crashes, hangs or writes garbage (issue #12).

A seeded fuzz run per format (the engine of ``benchmarks/fuzz_formats.py``: mutated native, OptiMo,
.anim, glTF and BVH files and mutated options, each through ``info``, ``optimize`` or ``convert`` in a
forked child with a timeout) asserts that every case either exits 0 with outputs our own readers
accept and no non-finite number, or exits 2 with one line naming the file or option and no output.
``OPTIMO_FUZZ_SEED`` / ``OPTIMO_FUZZ_COUNT`` pick another seed or size; a failure prints the seed.
The everyday run takes ``EVERYDAY`` cases per format; the full run (``COUNT``) is marked ``slow``
(``scripts/test.sh --all``, as CI runs it).

Then each defect the issue lists, as a named minimal reproducer.
"""

from __future__ import annotations

import json
import os
import struct
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from optimo_rt.cli import main
from optimo_rt.errors import InputError
from optimo_rt.io.bvh import dumps_bvh, read_bvh
from optimo_rt.io.gltf_export import gltf_bytes
from optimo_rt.io.jsondoc import dumps_json, load_json
from optimo_rt.io.maya_anim import dumps_anim
from optimo_rt.io.native import dumps_native, native_from_scene
from optimo_rt.io.scenes import load_scene
from optimo_rt.model import limits
from optimo_rt.model.builtin import BUILTIN

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks import fuzz_formats as fz

SEED = int(os.environ.get("OPTIMO_FUZZ_SEED", "12"))
COUNT = int(os.environ.get("OPTIMO_FUZZ_COUNT", "100"))
EVERYDAY = min(15, COUNT)  # cases per format in the everyday run (the full run: a third of the suite)
TIMEOUT = 120.0  # seconds before a case counts as a hang (generous: CI machines are shared)


# -- the fuzz run -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def pool() -> dict[str, list[fz.Seed]]:
    seeds = fz.seeds()
    # the glTF Fox optimizes 11,205 parameters: seconds per case, kept for the standalone fuzzer
    seeds["gltf"] = [s for s in seeds["gltf"] if s.name != "Fox.glb"]
    return seeds


@pytest.mark.parametrize(
    "count", [pytest.param(EVERYDAY, id="everyday"), pytest.param(COUNT, id="full", marks=pytest.mark.slow)]
)
@pytest.mark.parametrize("fmt", fz.FORMATS)
def test_fuzzed_inputs_end_in_a_clean_exit(fmt: str, count: int, pool: dict[str, list[fz.Seed]]) -> None:
    batch = fz.cases(fmt, count, SEED, pool)
    outcomes = fz.run_cases(batch, jobs=2, timeout=TIMEOUT, max_evals=3)
    assert len(outcomes) == len(batch)
    bad = [o for o in outcomes if o.cls not in ("a", "b")]
    report = "\n".join(
        f"  [{o.cls}] {o.case.seed} {o.case.mutation[:60]!r}: {' '.join(o.argv[:1])}: {o.detail[:300]}"
        for o in bad[:15]
    )
    assert not bad, f"seed {SEED} ({fmt}, {len(bad)} of {len(batch)} cases):\n{report}"
    # the full run exercised both outcomes, not only rejections (a few cases may all be rejections)
    assert {o.cls for o in outcomes} == {"a", "b"} or fmt == "bvh" or count < COUNT


# -- helpers ------------------------------------------------------------------------------------------
def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def assert_input_error(
    argv: list[str], capsys: pytest.CaptureFixture[str], names: str, says: str, output: Path | None = None
) -> str:
    rc, _, err = run(argv, capsys)
    lines = [ln for ln in err.splitlines() if "warning:" not in ln]
    assert rc == 2, err
    assert len(lines) == 1, err
    assert lines[0].startswith("optimo-rt: error: ") and names in lines[0], lines[0]
    assert says in lines[0], lines[0]
    if output is not None:
        assert not output.exists()
    return lines[0]


def native_doc(name: str = "waving") -> dict:
    return native_from_scene(BUILTIN[name]())


def write_json(path: Path, doc: object) -> Path:
    path.write_text(json.dumps(doc))
    return path


def chain_doc(links: int) -> dict:
    doc = native_doc("fox-tail")
    base = doc["joints"][0]["name"]
    for k in range(links):
        doc["joints"].append(
            {"name": f"link{k}", "parent": base if k == 0 else f"link{k - 1}", "offset": [0, 0.01, 0]}
        )
    return doc


def glb_parts(scene_name: str = "fox-tail") -> tuple[dict, bytearray]:
    data = gltf_bytes(BUILTIN[scene_name](), binary=True)
    doc, blob = fz._glb_split(data)
    return doc, bytearray(blob)


def write_glb(path: Path, doc: dict, blob: bytes) -> Path:
    path.write_bytes(fz._glb_join(doc, bytes(blob)))
    return path


# -- deep input ---------------------------------------------------------------------------------------
def test_json_depth_bomb_is_one_line_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bomb = tmp_path / "bomb.json"
    bomb.write_text("[" * 100_000 + "]" * 100_000)
    line = assert_input_error(["info", str(bomb)], capsys, str(bomb), "nested deeper than")
    assert "line 1 column 10001" in line  # where the nesting passes the limit


def test_deep_but_bounded_json_reads_like_json_loads() -> None:
    text = "[" * 3000 + '{"a": [1, 2.5e3, "x\\"y", null, true]}' + "]" * 3000
    doc = load_json("deep.json", text)
    for _ in range(3000):
        doc = doc[0]
    assert doc == {"a": [1, 2500.0, 'x"y', None, True]}
    with pytest.raises(InputError, match="line 1 column"):
        load_json("deep.json", "[" * 3000 + "1,]" + "]" * 2999)


def test_iterative_json_writer_matches_json_dumps() -> None:
    doc = {"b": [1, 2.5, {"x": [], "é": "\u4e2d"}], "a": {}, "c": [[]], "d": None, "e": True, "f": -0.0}
    for sort_keys in (False, True):
        for indent in (None, 3):
            assert dumps_json(doc, indent, sort_keys) == json.dumps(doc, indent=indent, sort_keys=sort_keys)


def test_1100_joint_chain_loads_and_exports(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = write_json(tmp_path / "chain.json", chain_doc(1100))
    scene = load_scene(src)
    assert len(scene.rig.joints) == len(native_doc("fox-tail")["joints"]) + 1100
    optimo, bvh, anim = tmp_path / "chain_optimo.json", tmp_path / "chain.bvh", tmp_path / "chain.anim"
    assert run(["convert", str(src), str(optimo), "--format", "optimo"], capsys)[0] == 0
    assert run(["convert", str(src), str(bvh)], capsys)[0] == 0
    assert run(["convert", str(src), str(anim)], capsys)[0] == 0
    assert optimo.stat().st_size < 5 * src.stat().st_size  # no indentation growing with the depth
    back = load_scene(optimo)  # the nested OptiMo tree, 2,200 levels deep, read back
    assert back.rig.names == scene.rig.names
    assert back.rig.parents().tolist() == scene.rig.parents().tolist()
    motion = read_bvh(bvh)  # the BVH reader: joints and end sites, parents by index
    parent_name = {
        n: motion.names[p] if p >= 0 else None for n, p in zip(motion.names, motion.parents, strict=True)
    }
    rig = scene.rig
    assert set(rig.names) <= set(parent_name)
    for j in rig.joints:
        assert parent_name[j.name] == (rig.joints[j.parent].name if j.parent >= 0 else None)


# -- glTF hierarchy and fields ------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["cycle", "self-child"])
def test_gltf_node_cycle_is_rejected_naming_the_node(
    kind: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    doc, blob = glb_parts()
    joints = doc["skins"][0]["joints"]
    last = joints[-1]
    doc["nodes"][last].setdefault("children", []).append(joints[0] if kind == "cycle" else last)
    path = write_glb(tmp_path / f"{kind}.glb", doc, blob)
    for argv in (["info", str(path)], ["convert", str(path), str(tmp_path / "out.json")]):
        line = assert_input_error(argv, capsys, str(path), "node", tmp_path / "out.json")
        if kind == "cycle":  # any node of the cycle names it
            assert "a cycle" in line and any(f"nodes[{n}]" in line for n in joints)
        else:
            assert f"nodes[{last}]" in line and "itself" in line


def _mutated_glb(tmp_path: Path, name: str, change: object) -> Path:
    doc, blob = glb_parts()
    change(doc, blob)  # type: ignore[operator]
    return write_glb(tmp_path / f"{name}.glb", doc, blob)


def _node(doc: dict) -> dict:
    return doc["nodes"][doc["skins"][0]["joints"][-1]]


def _nan_in_rotations(doc: dict, blob: bytearray) -> None:
    sampler = doc["animations"][0]["samplers"][0]
    acc = doc["accessors"][sampler["output"]]
    view = doc["bufferViews"][acc["bufferView"]]
    at = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    blob[at : at + 4] = struct.pack("<f", float("nan"))


GLTF_FIELDS = {
    "sampler-index": (lambda d, b: d["animations"][0]["channels"][0].update(sampler=99), "no sampler 99"),
    "matrix-length": (lambda d, b: _node(d).update(matrix=[1.0, 0.0, 0.0]), "matrix needs 16 numbers"),
    "rotation-length": (lambda d, b: _node(d).update(rotation=[0.0, 1.0]), "rotation needs 4 numbers"),
    "rotation-zero": (lambda d, b: _node(d).update(rotation=[0.0, 0.0, 0.0, 0.0]), "zero length"),
    "skin-joint": (lambda d, b: d["skins"][0]["joints"].append(10_000), "no node 10000"),
    "accessor-count": (lambda d, b: d["accessors"][0].update(count=10**9), "accessors[0]"),
    "buffer-index": (lambda d, b: d["bufferViews"][0].update(buffer=7), "no buffer 7"),
    "nan-buffer": (_nan_in_rotations, "not a finite number"),
    "huge-translation": (lambda d, b: _node(d).update(translation=[1e300, 0.0, 0.0]), "outside the range"),
}


@pytest.mark.parametrize("name", sorted(GLTF_FIELDS))
def test_gltf_field_out_of_range_is_one_line_error(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    change, says = GLTF_FIELDS[name]
    path = _mutated_glb(tmp_path, name, change)
    out = tmp_path / "out.glb"
    assert_input_error(["convert", str(path), str(out)], capsys, str(path), says, out)


def test_gltf_export_of_unicode_and_repeated_names(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    doc = native_doc()
    doc["joints"][-1]["name"] = 'é中 "<&>😀'
    src = write_json(tmp_path / "unicode.json", doc)
    out = tmp_path / "unicode.glb"
    assert run(["convert", str(src), str(out)], capsys)[0] == 0
    assert load_scene(out).rig.names[-1] == 'é中 "<&>😀'
    # a glTF whose nodes all share one name converts back onto itself (names made unique on import)
    gdoc, blob = glb_parts()
    for n in gdoc["nodes"]:
        n["name"] = "same"
    same = write_glb(tmp_path / "same.glb", gdoc, blob)
    again = tmp_path / "again.glb"
    assert run(["convert", str(same), str(again)], capsys)[0] == 0
    assert len(set(load_scene(again).rig.names)) == len(load_scene(same).rig.names)


# -- non-finite numbers -------------------------------------------------------------------------------
def _huge_offset(doc: dict) -> None:
    doc["joints"][-1]["offset"] = [1e300, 0.0, 0.0]


def _huge_key(doc: dict) -> None:
    keyed = next(j for j in doc["joints"] if any(c["keys"] for c in j["channels"].values()))
    channel = next(c for c in keyed["channels"].values() if c["keys"])
    channel["keys"][0][1] = 1e300


def _bad_fps(doc: dict) -> None:
    doc["frames"]["fps"] = 1e-300


@pytest.mark.parametrize(
    ("name", "change", "says"),
    [
        ("huge-offset", _huge_offset, "offset x"),
        ("huge-key", _huge_key, "key value"),
        ("bad-fps", _bad_fps, "fps"),
    ],
)
def test_non_finite_scene_numbers_are_refused_before_any_output(
    name: str, change: object, says: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    doc = native_doc()
    change(doc)  # type: ignore[operator]
    src = write_json(tmp_path / f"{name}.json", doc)
    out = tmp_path / "out.json"
    assert_input_error(
        ["optimize", str(src), "--max-evals", "3", "-o", str(out)], capsys, str(src), says, out
    )
    for ext in (".anim", ".glb", ".bvh"):
        out = tmp_path / f"out{ext}"
        assert_input_error(["convert", str(src), str(out)], capsys, str(src), says, out)


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("--kernel", "1e308:1e308"),
        ("--kernel", "5:1e-300"),
        ("--torque-weight", "1e308"),
        ("--term", "jerk:1e308"),
        ("--reg", "1e308"),
        ("--max-evals", "2147483648"),
        ("--max-evals", "0"),
    ],
)
def test_extreme_options_are_refused(
    option: str, value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out.json"
    argv = ["optimize", "builtin:waving", "--max-evals", "3", "-o", str(out), option, value]
    assert_input_error(argv, capsys, option, "", out)


def test_a_non_finite_start_cost_names_what_made_it() -> None:
    from dataclasses import replace

    from optimo_rt.solver.cost import Evaluator
    from optimo_rt.solver.problem import build_problem
    from optimo_rt.solver.start_check import check_start

    scene = BUILTIN["waving"]()
    ref = next(r for r in scene.channel_refs() if len(scene.channel(r).keys) >= 2)
    keys = scene.channel(ref).keys.copy()
    keys[1, 1] = 1e200  # past the readers' bounds: built in code, as a plugin or a script could
    scene = scene.with_channel(ref, replace(scene.channel(ref), keys=keys))
    problem = build_problem(scene)
    with pytest.raises(InputError) as e:
        check_start(Evaluator(problem), problem.x0, "made.json")
    assert e.value.source == "made.json" and "not finite" in e.value.message
    assert "torque" in e.value.message


# -- sizes --------------------------------------------------------------------------------------------
def test_huge_frame_range_is_refused_before_allocating(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    doc = native_doc()
    doc["frames"]["max"] = 1e7
    doc["settings"]["samples_per_frame"] = 100
    src = write_json(tmp_path / "long.json", doc)
    out = tmp_path / "out.glb"
    frames = f"{1e7 - doc['frames']['min']:,.0f} frames; the bound is {limits.MAX_FRAMES:,} frames"
    assert_input_error(["convert", str(src), str(out)], capsys, str(src), frames, out)


@pytest.mark.parametrize(
    ("option", "value"), [("--frames", "1:1e308:1e-300"), ("--columns", "-1"), ("--columns", "2147483648")]
)
def test_render_sizes_are_checked_first(
    option: str, value: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out.png"
    assert_input_error(["render", "builtin:waving", "-o", str(out), option, value], capsys, option, "", out)


# -- bones, offsets -----------------------------------------------------------------------------------
def test_zero_length_bones_get_a_character(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    doc = native_doc()
    for j in doc["joints"][1:]:
        j["offset"] = [0.0, 0.0, 0.0]
    src = write_json(tmp_path / "zero.json", doc)
    out = tmp_path / "zero.glb"
    assert run(["convert", str(src), str(out)], capsys)[0] == 0
    from optimo_rt.io.gltf import character_from_gltf

    scene = load_scene(out)
    mesh, _ = character_from_gltf(out, scene.rig)
    assert len(mesh.positions) > 0 and np.isfinite(mesh.positions).all()
    assert set(mesh.joints[:, 0].tolist()) == set(range(len(scene.rig.joints)))  # a ball on every joint


def test_huge_offset_is_our_error_not_mujocos(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    doc = native_doc()
    doc["joints"][3]["offset"] = [9.2e18, 0.0, 0.0]
    src = write_json(tmp_path / "far.json", doc)
    line = assert_input_error(["info", str(src), "--cost"], capsys, str(src), "outside the range")
    assert doc["joints"][3]["name"] in line


# -- .anim --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("edit", "says"),
    [
        (lambda lines: [*lines[:3], ";", *lines[3:]], "empty statement"),
        (lambda lines: [ln.replace("timeUnit film", "timeUnit infps") for ln in lines], "unknown time unit"),
        (lambda lines: [ln.replace("animVersion 1.1", "animVersion nan") for ln in lines], "animVersion"),
        (
            lambda lines: [ln if not ln.startswith("startTime") else "startTime inf;" for ln in lines],
            "startTime",
        ),
        (
            lambda lines: [ln if not ln.startswith("endTime") else "endTime 1e309fps;" for ln in lines],
            "endTime",
        ),
    ],
)
def test_anim_empty_statements_and_garbage_headers(
    edit: object, says: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lines = dumps_anim(BUILTIN["waving"]()).splitlines()
    assert "timeUnit film;" in lines and "animVersion 1.1;" in lines
    path = tmp_path / "bad.anim"
    path.write_text("\n".join(edit(lines)) + "\n")  # type: ignore[operator]
    line = assert_input_error(["info", str(path)], capsys, str(path), says)
    assert "line " in line
    out = tmp_path / "out.json"
    assert_input_error(
        ["convert", str(path), str(out), "--onto", "builtin:waving"], capsys, str(path), says, out
    )


# -- options, plugins, two roots ----------------------------------------------------------------------
@pytest.mark.parametrize("body", ["raise KeyboardInterrupt", "import sys\nsys.exit(3)", "raise SystemExit"])
def test_plugin_ending_the_tool_at_import_is_an_error(
    body: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plugin = tmp_path / "plugin.py"
    plugin.write_text(body + "\n")
    out = tmp_path / "out.json"
    argv = ["optimize", "builtin:waving", "--plugin", str(plugin), "-o", str(out)]
    assert_input_error(argv, capsys, str(plugin), "failed to load", out)


@pytest.mark.parametrize("ext", [".bvh", ".json"])
def test_two_root_scene_export_names_the_output(
    ext: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    doc = native_doc()
    doc["joints"][-1]["parent"] = None
    src = write_json(tmp_path / "two.json", doc)
    out = tmp_path / f"out{ext}"
    argv = ["convert", str(src), str(out), *(["--format", "optimo"] if ext == ".json" else [])]
    assert_input_error(argv, capsys, str(out), "root joint", out)


# -- MuJoCo warnings ----------------------------------------------------------------------------------
def test_mujoco_warnings_are_python_warnings_not_a_log_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import mujoco

    from optimo_rt.solver import dynamics  # noqa: F401  (installs the handler)
    from optimo_rt.solver.mujoco_warnings import MujocoWarning

    monkeypatch.chdir(tmp_path)
    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint type="hinge"/><geom size="0.1" mass="1"/></body></worldbody></mujoco>'
    )
    data = mujoco.MjData(model)
    data.qpos[:] = 1e300  # MuJoCo warns: "Nan, Inf or huge value in QPOS"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mujoco.mj_step(model, data)
    assert any(issubclass(w.category, MujocoWarning) and "QPOS" in str(w.message) for w in caught)
    assert list(tmp_path.iterdir()) == []  # no MUJOCO_LOG.TXT


def test_repository_holds_no_mujoco_log() -> None:
    root = Path(__file__).resolve().parents[1]
    assert not (root / "MUJOCO_LOG.TXT").exists()
    assert "MUJOCO_LOG.TXT" in (root / ".gitignore").read_text().split()


def test_bvh_export_of_a_chain_is_iterative() -> None:
    doc = chain_doc(1500)
    from optimo_rt.io.native import scene_from_native

    scene = scene_from_native(doc, "chain.json")
    text = dumps_bvh(scene)
    assert text.count("JOINT ") == len(scene.rig.joints) - 1
    assert text.count("End Site") == sum(1 for i in range(len(scene.rig.joints)) if not scene.rig.children(i))
    del text
    native = dumps_native(scene)
    assert len(json.loads(native)["joints"]) == len(scene.rig.joints)


# -- the third campaign's generators (issue 23), each kind once through the engine ---------------------
GLTF_LIES = ("count-bool", "count-negative", "count-huge-int", "offset-negative", "path-null", "uri-device",
             "normalized-float", "ibm-not-mat4", "minmax-lie", "factor-huge", "surrogate-name", "pitch-90")  # fmt: skip
NATIVE_KINDS = ("fps-huge-int", "handle-subnormal", "surrogate-name", "frames-million", "joints-many")
BVH_KINDS = ("channels-negative", "end-site-joint", "z-up", "frames-huge-header")


class _Pick:
    """A generator whose choices are fixed: ``choice`` returns ``kind``, ``random`` ``r``."""

    def __init__(self, kind: str, r: float = 0.5) -> None:
        self.kind, self.r = kind, r

    def choice(self, options: list[str]) -> str:
        assert self.kind in options
        return self.kind

    def random(self) -> float:
        return self.r

    def integers(self, low: int, high: int) -> int:
        return low


def _third_campaign_cases(pool: dict[str, list[fz.Seed]]) -> list[fz.Case]:
    out = []
    for k, kind in enumerate(GLTF_LIES):
        seed = pool["gltf"][k % 2]  # fox-tail .glb and .gltf in turn
        label, data = fz._mutate_gltf(seed, _Pick(kind, 0.5))  # type: ignore[arg-type]
        for cmd in ("info", "convert"):
            out.append(fz.Case("gltf", seed.name, label, seed.suffix, data, command=cmd))
    for kind in NATIVE_KINDS:
        seed = pool["native"][0]
        doc = json.loads(seed.data)
        label = fz._native_special(doc, _Pick(kind))  # type: ignore[arg-type]
        for cmd in ("info", "optimize", "convert"):
            out.append(fz.Case("native", seed.name, label, seed.suffix, fz._dumps(doc), command=cmd))
    for kind in BVH_KINDS:
        seed = next(s for s in pool["bvh"] if s.name == "waving")
        label, data = fz._mutate_bvh(seed, _Pick(kind, 0.5))  # type: ignore[arg-type]
        for cmd in ("info", "convert"):
            out.append(fz.Case("bvh", seed.name, label, seed.suffix, data, command=cmd))
    seed = pool["options"][0]
    for value in ("5e-324", "10000000000000000", "auto", "nan", "-1"):
        out.append(fz.Case("options", seed.name, f"--fps {value}", seed.suffix, seed.data, options=("--fps", value), command="convert"))  # fmt: skip
    return out


def test_the_third_campaigns_generators_end_in_a_clean_exit(pool: dict[str, list[fz.Seed]]) -> None:
    """Every kind the third fuzz campaign found (glTF fields that lie, numeric extremes, odd names, a
    rotation at the Euler singularity, broken BVH hierarchies, a Z-up skeleton, --fps extremes), each
    through the fuzz engine: exit 0 with outputs our readers accept, or 2 with one line; no traceback,
    hang, crash or memory blow-up (the engine's child runs under a 3 GB address-space limit)."""
    batch = _third_campaign_cases(pool)
    outcomes = fz.run_cases(batch, jobs=2, timeout=TIMEOUT, max_evals=3)
    bad = [o for o in outcomes if o.cls not in ("a", "b")]
    report = "\n".join(
        f"  [{o.cls}] {o.case.mutation}: {' '.join(o.argv[:1])}: {o.detail[:300]}" for o in bad
    )
    assert not bad, report
    # a valid rotation at the singularity and a Z-up skeleton convert; the lies are refused
    fine = {o.case.mutation for o in outcomes if o.cls == "a"}
    assert {"pitch-90", "z-up", "minmax-lie"} <= fine, fine
    assert "--fps auto" in fine
    # sizes past their bounds are refused by the bound, on every command
    sizes = [o for o in outcomes if o.case.mutation in ("frames-million", "joints-many", "frames-huge-header")]
    assert len(sizes) == 8 and all(o.cls == "b" and "the bound is" in o.detail for o in sizes), sizes


def test_stop_signals_at_random_moments_end_in_a_clean_exit(pool: dict[str, list[fz.Seed]]) -> None:
    """A stop signal somewhere in a command's first second (the engine's child signals itself):
    optimize keeps its best (exit 0, an output our readers accept), the others end with one line
    and nothing written (Ctrl+C: exit 130); no traceback, hang or crash."""
    batch = fz.signal_cases(12, SEED, pool)
    outcomes = fz.run_cases(batch, jobs=2, timeout=TIMEOUT, max_evals=100000)
    bad = [o for o in outcomes if o.cls not in ("a", "b")]
    report = "\n".join(f"  [{o.cls}] {o.case.mutation}: {' '.join(o.argv[:2])}: {o.detail[:300]}" for o in bad)
    assert not bad, report
    assert all(o.cls == "a" for o in outcomes if o.case.command == "optimize"), outcomes
