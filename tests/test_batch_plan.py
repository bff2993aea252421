"""optimo-rt batch without a cluster: the plan (command line and plan files), the inputs, the clip's key,
the manifest, resume through the standard ``concurrent.futures`` interface, the report's parts.

The Dask runs themselves are in test_batch.py.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest

from optimo_rt import cli
from optimo_rt.batch.jobs import Clip, run_clip
from optimo_rt.batch.manifest import Manifest
from optimo_rt.batch.plan import Plan, clip_key, expand_inputs, plan_from_args, versions
from optimo_rt.batch.progress import NoProgress
from optimo_rt.batch.report import failure_cause, reduction_percent
from optimo_rt.batch.runner import run_batch
from optimo_rt.errors import InputError


def _run_args(words: Sequence[str]) -> Any:
    return cli.build_parser().parse_args(["batch", "run", *words])


def _plan(words: Sequence[str]) -> Plan:
    args = _run_args(words)
    return plan_from_args(args, args.planned)


def _error_line(words: Sequence[str]) -> str:
    with pytest.raises(InputError) as e:
        _plan(words)
    return e.value.line()


def test_a_plan_holds_the_optimize_options_given_and_convert_steps() -> None:
    plan = _plan(
        ["x", "-o", "o", "--reg", "0.3", "--max-evals", "40", "--term", "jerk:2", "--reduce-keys", "1"]
    )
    assert dict(plan.optimize) == {"reg": 0.3, "max_evals": 40, "term": ["jerk:2"]}
    assert (plan.reduce_keys, plan.export, plan.fps, plan.deadline) == (1.0, None, None, None)
    # options left at optimize's defaults are not in the plan: the optimize code's defaults apply
    assert dict(_plan(["x", "-o", "o"]).optimize) == {}


def test_a_plan_file_in_toml_and_in_json_is_the_same_plan_and_the_command_line_wins(tmp_path: Path) -> None:
    toml = tmp_path / "plan.toml"
    toml.write_text(
        '[optimize]\nreg = 0.2\nmax-evals = 25\nterm = ["jerk:1"]\nalgorithm = "lbfgs"\n'
        '[convert]\nreduce_keys = 0.5\nexport = "bvh"\nfps = 30\n[batch]\ndeadline = 60\n'
    )
    js = tmp_path / "plan.json"
    js.write_text(
        json.dumps(
            {
                "optimize": {"reg": 0.2, "max_evals": 25, "term": ["jerk:1"], "algorithm": "lbfgs"},
                "convert": {"reduce-keys": 0.5, "export": "bvh", "fps": 30},
                "batch": {"deadline": 60},
            }
        )
    )
    from_toml = _plan(["x", "-o", "o", "--plan", str(toml)])
    assert from_toml == _plan(["x", "-o", "o", "--plan", str(js)])
    assert dict(from_toml.optimize) == {"reg": 0.2, "max_evals": 25, "term": ["jerk:1"], "algorithm": "lbfgs"}
    assert (from_toml.reduce_keys, from_toml.export, from_toml.fps, from_toml.deadline) == (
        0.5,
        "bvh",
        30.0,
        60.0,
    )
    over = _plan(["x", "-o", "o", "--plan", str(toml), "--reg", "0.7", "--export", "gltf"])
    assert over.optimize["reg"] == 0.7 and over.optimize["max_evals"] == 25 and over.export == "gltf"


@pytest.mark.parametrize(
    ("text", "place", "says"),
    [
        ("[optimize]\nregg = 1\n", "[optimize] regg", "unknown option"),
        ("[optimize]\nalgorithm = 'simplex'\n", "[optimize] algorithm", "choose from"),
        ("[optimize]\nmax_evals = 'many'\n", "[optimize] max_evals", "not a valid value"),
        ("[convert]\nreduce_keys = -1\n", "[convert] reduce_keys", "degrees > 0"),
        ("[convert]\nfps = 30\n", "[convert] fps", "only sampled exports"),
        ("[convert]\nexport = 'bvh'\nfps = 'fast'\n", "[convert] fps", "expected a number"),
        ("[batch]\ndeadline = 'soon'\n", "[batch] deadline", "expected a number"),
        ("[extra]\nx = 1\n", "extra", "unknown section"),
    ],
)
def test_a_bad_plan_file_is_one_line_naming_the_file_and_the_place(
    tmp_path: Path, text: str, place: str, says: str
) -> None:
    plan = tmp_path / "plan.toml"
    plan.write_text(text)
    line = _error_line(["x", "-o", "o", "--plan", str(plan)])
    assert line.startswith(f"{plan}: {place}: ") and says in line and "\n" not in line


def test_the_export_rate_is_a_number_or_auto_as_convert_takes_it(tmp_path: Path) -> None:
    assert _plan(["x", "-o", "o", "--export", "gltf", "--fps", "auto"]).fps == "auto"
    assert _plan(["x", "-o", "o", "--export", "bvh", "--fps", "48"]).fps == 48.0
    plan = tmp_path / "plan.json"
    plan.write_text('{"convert": {"export": "gltf", "fps": "auto"}}')
    assert _plan(["x", "-o", "o", "--plan", str(plan)]).fps == "auto"
    assert _error_line(["x", "-o", "o", "--export", "bvh", "--fps", "-2"]).startswith(
        "--fps: the rate must be"
    )


def test_a_plan_file_that_is_not_toml_says_where(tmp_path: Path) -> None:
    plan = tmp_path / "plan.toml"
    plan.write_text("[optimize\n")
    line = _error_line(["x", "-o", "o", "--plan", str(plan)])
    assert line.startswith(f"{plan}: not valid TOML") and "line 1" in line


def test_inputs_are_files_folders_and_globs_each_file_once(tmp_path: Path) -> None:
    lib = tmp_path / "lib"
    (lib / "walks").mkdir(parents=True)
    for name in ("a.json", "walks/b.bvh", "walks/c.glb", "notes.txt", ".hidden.json"):
        (lib / name).write_text("{}")
    out = lib / "out"  # the batch's own folder below an input folder is never an input
    (out / "clips").mkdir(parents=True)
    (out / "clips" / "scene.json").write_text("{}")
    found = expand_inputs([str(lib), str(lib / "walks" / "*.bvh"), "builtin:waving"], out)
    assert found == [
        str(lib / "a.json"),
        str(lib / "walks" / "b.bvh"),
        str(lib / "walks" / "c.glb"),
        "builtin:waving",
    ]
    with pytest.raises(InputError, match="no file matches"):
        expand_inputs([str(lib / "*.anim")])
    with pytest.raises(InputError, match="no such file or folder"):
        expand_inputs([str(lib / "missing.json")])


def test_a_clips_key_follows_its_bytes_and_the_plan_not_its_name(tmp_path: Path) -> None:
    a, b, c = tmp_path / "a.json", tmp_path / "b.json", tmp_path / "c.json"
    a.write_text('{"x": 1}')
    b.write_text('{"x": 1}')
    c.write_text('{"x": 2}')
    v = versions()
    plan = Plan({"reg": 0.5})
    assert clip_key(str(a), plan, v) == clip_key(str(b), plan, v)
    assert clip_key(str(a), plan, v) != clip_key(str(c), plan, v)
    assert clip_key(str(a), plan, v) != clip_key(str(a), Plan({"reg": 0.6}), v)
    assert clip_key(str(a), plan, v) != clip_key(str(a), plan, {**v, "source": "changed"})


def test_a_gltf_clips_key_covers_its_buffer_file(tmp_path: Path) -> None:
    gltf = tmp_path / "walk.gltf"
    gltf.write_text(
        json.dumps({"asset": {"version": "2.0"}, "buffers": [{"uri": "walk%20data.bin", "byteLength": 4}]})
    )
    (tmp_path / "walk data.bin").write_bytes(b"\0\0\0\0")
    v = versions()
    before = clip_key(str(gltf), Plan(), v)
    (tmp_path / "walk data.bin").write_bytes(b"\0\0\0\1")  # the same .gltf, another motion
    assert clip_key(str(gltf), Plan(), v) != before


def test_a_torn_last_line_is_skipped_and_the_next_line_starts_on_its_own(tmp_path: Path) -> None:
    manifest = Manifest(tmp_path)
    manifest.append({"key": "k1", "input": "a", "plan": "p", "status": "ok"})
    with open(manifest.path, "ab") as f:
        f.write(b'{"key": "k2", "input": "b", "st')  # a driver killed in the middle of a line
    manifest.append({"key": "k3", "input": "c", "plan": "p", "status": "failed"})
    assert [r["key"] for r in manifest.records()] == ["k1", "k3"]
    assert manifest.done_keys() == {"k1"}
    assert len(manifest.path.read_text().splitlines()) == 3


def _failing_job(clip: Clip, plan: Plan, outdir: str) -> dict[str, Any]:
    raise AssertionError(f"{clip.name} was run again")


def test_resume_through_the_standard_executor_interface_runs_nothing_twice(tmp_path: Path) -> None:
    """The work only needs concurrent.futures: a thread pool stands in for Dask here."""
    plan = Plan({"max_evals": 5})
    v = versions()
    clips = [Clip(s, clip_key(s, plan, v)) for s in ("builtin:waving", "builtin:conductor")]
    out = tmp_path / "out"

    class Quiet(NoProgress):
        def begin(self, total: int, done_before: int, dashboard: str | None) -> None:
            self.done_before = done_before

    with ThreadPoolExecutor(1) as pool:
        counts, stopped = run_batch(clips, plan, out, pool, lambda: 1, Quiet(), stop=lambda: False)
        assert (dict(counts), stopped) == ({"ok": 2}, False)
        progress = Quiet()
        counts, _ = run_batch(
            clips, plan, out, pool, lambda: 1, progress, job=_failing_job, stop=lambda: False
        )
    assert dict(counts) == {} and progress.done_before == 2
    lines = Manifest(out).path.read_text().splitlines()
    assert [json.loads(line)["status"] for line in lines] == ["ok", "ok"]


def test_a_clip_whose_folder_is_complete_is_returned_without_computing(tmp_path: Path) -> None:
    """A driver killed after a clip's folder was published but before its line: the job reuses it."""
    plan = Plan({"max_evals": 5})
    clip = Clip("builtin:waving", clip_key("builtin:waving", plan, versions()))
    first = run_clip(clip, plan, str(tmp_path))
    scene = tmp_path / "clips" / clip.key / "scene.json"
    stamp = scene.stat().st_mtime_ns
    again = run_clip(clip, plan, str(tmp_path))
    assert first["status"] == again["status"] == "ok" and again.get("reused") is True
    assert again["cost_after"] == first["cost_after"] and scene.stat().st_mtime_ns == stamp
    assert not list((tmp_path / "clips").glob(".*"))  # no temporary folder left


def test_a_bad_clip_fails_with_the_line_optimize_prints(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "broken.bvh"
    bad.write_text("HIERARCHY\nROOT hips\n{\n")
    assert cli.main(["optimize", str(bad), "-q"]) == 2
    expected = capsys.readouterr().err.strip().removeprefix("optimo-rt: error: ")
    plan = Plan()
    record = run_clip(Clip(str(bad), "k" * 20), plan, str(tmp_path))
    assert (record["status"], record["reason"]) == ("failed", expected)
    assert str(bad) in record["reason"]
    assert not (tmp_path / "clips" / ("k" * 20)).exists()


def test_an_export_never_takes_the_place_of_the_clips_scene_or_summary(tmp_path: Path) -> None:
    source = tmp_path / "scene.json"
    assert cli.main(["convert", "builtin:waving", str(source)]) == 0
    plan = Plan({"max_evals": 5}, export="optimo")
    record = run_clip(Clip(str(source), clip_key(str(source), plan, versions())), plan, str(tmp_path / "out"))
    folder = tmp_path / "out" / record["folder"]
    assert record["export"] == "scene-optimo.json"
    assert sorted(p.name for p in folder.iterdir()) == ["scene-optimo.json", "scene.json", "summary.json"]
    assert json.loads((folder / "scene.json").read_text())["format"] != json.loads(
        (folder / "scene-optimo.json").read_text()
    ).get("format")


def test_an_export_at_the_auto_rate_equals_converts(tmp_path: Path) -> None:
    plan = Plan({"max_evals": 5}, export="bvh", fps="auto")
    record = run_clip(
        Clip("builtin:waving", clip_key("builtin:waving", plan, versions())), plan, str(tmp_path / "out")
    )
    alone = tmp_path / "alone.json"
    assert cli.main(["optimize", "builtin:waving", "--max-evals", "5", "-q", "-o", str(alone)]) == 0
    assert cli.main(["convert", str(alone), str(tmp_path / "alone.bvh"), "--fps", "auto"]) == 0
    folder = tmp_path / "out" / record["folder"]
    assert (folder / "waving.bvh").read_bytes() == (tmp_path / "alone.bvh").read_bytes()
    assert any(w.startswith("sampling at ") for w in record["warnings"])  # the rate it chose, in the line


def test_a_missing_plugin_is_one_line_before_anything_runs(tmp_path: Path) -> None:
    missing = tmp_path / "terms.py"
    assert _error_line(["x", "-o", "o", "--plugin", str(missing)]).startswith(f"{missing}: ")


def test_the_progress_bar_says_each_clip_and_the_summary() -> None:
    pytest.importorskip("rich")
    import io

    from optimo_rt.batch.progress import BarProgress

    stream = io.StringIO()
    bar = BarProgress(stream)
    bar.begin(3, 1, None)
    bar.update([("lib/slow.json", 12.0), ("lib/quick.json", 1.0)])
    bar.finished({"status": "ok", "name": "lib/slow.json", "seconds": 12.5, "cost_before": 2.0, "cost_after": 1.5,
                  "warnings": ["the optimization did not improve"]})  # fmt: skip
    bar.finished(
        {"status": "failed", "name": "lib/bad.bvh", "seconds": 0.1, "reason": "lib/bad.bvh: line 2: no ROOT"}
    )
    bar.end({"ok": 1, "failed": 1}, False)
    lines = [line.rstrip() for line in stream.getvalue().splitlines()]
    assert lines[0] == "1 of 3 clips done before: skipped"
    assert "ok      lib/slow.json: cost 2 -> 1.5 (-25.0 %) 12.5 s" in lines
    assert "        warning: the optimization did not improve" in lines
    assert "failed  lib/bad.bvh: lib/bad.bvh: line 2: no ROOT 0.1 s" in lines
    assert any("3/3" in line and "ok 1  failed 1" in line for line in lines)  # the bar's last state
    assert lines[-1].startswith("done in ") and lines[-1].endswith(
        ": 1 failed, 1 ok; slowest lib/slow.json 12.5 s"
    )


def test_report_parts() -> None:
    assert reduction_percent({"cost_before": 2.0, "cost_after": 1.5}) == 25.0
    assert reduction_percent({"cost_before": None, "cost_after": 1.5}) is None
    record = {
        "input": "/lib/a.json",
        "name": "lib/a.json",
        "reason": "/lib/a.json: line 3 column 1: malformed JSON: x",
    }
    assert failure_cause(record) == "malformed JSON: x"


def test_status_and_report_read_a_manifest(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("matplotlib")
    manifest = Manifest(tmp_path)
    manifest.append({"key": "k1", "input": "/l/a.json", "name": "l/a.json", "plan": "p", "status": "ok",
                     "seconds": 1.5, "cost_before": 1.0, "cost_after": 0.8})  # fmt: skip
    manifest.append({"key": "k2", "input": "/l/b.bvh", "name": "l/b.bvh", "plan": "p", "status": "failed",
                     "seconds": 0.1, "reason": "/l/b.bvh: line 2: no ROOT"})  # fmt: skip
    manifest.append(
        {
            "key": "k3",
            "input": "/l/b.bvh",
            "name": "l/b.bvh",
            "plan": "p",
            "status": "failed",
            "seconds": 0.1,
            "reason": "/l/b.bvh: line 2: no ROOT",
        }
    )  # fmt: skip  (a retry)
    import socket
    import subprocess
    import sys

    gone = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    )
    (tmp_path / "running").mkdir()
    for key, pid in (("k4", int(gone.stdout)), ("k5", os.getpid())):  # a killed batch's marker, a live one
        marker = {"pid": pid, "host": socket.gethostname(), "name": key, "started": 0.0}
        (tmp_path / "running" / f"{key}.json").write_text(json.dumps(marker))
    assert cli.main(["batch", "status", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("2 clips: 1 failed, 1 ok\n1.6 s of clip time; 1 running now\n")
    assert "failed l/b.bvh: /l/b.bvh: line 2: no ROOT" in out
    assert cli.main(["batch", "report", str(tmp_path)]) == 0
    with open(tmp_path / "report.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["name"], r["status"]) for r in rows] == [("l/a.json", "ok"), ("l/b.bvh", "failed")]
    assert float(rows[0]["reduction_percent"]) == pytest.approx(20.0) and rows[1]["reduction_percent"] == ""
    page = (tmp_path / "report.html").read_text()
    assert page.count("<tr class=") == 2 and page.count("src='data:image/png;base64,") == 4
    assert cli.main(["batch", "status", str(tmp_path / "nothing")]) == 2
    assert (
        capsys.readouterr().err
        == f"optimo-rt: error: {tmp_path / 'nothing'}: no batch here (no manifest.jsonl)\n"
    )


def test_a_folder_holding_a_batch_needs_resume(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("distributed")
    Manifest(tmp_path).append({"key": "k1", "input": "a", "plan": "p", "status": "ok"})
    assert cli.main(["batch", "run", "builtin:waving", "-o", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"optimo-rt: error: {tmp_path}: holds a batch already (1 clips done): add --resume")
    assert os.listdir(tmp_path) == ["manifest.jsonl"]


def test_anim_clips_go_onto_the_plans_rig_as_convert_puts_them(tmp_path: Path) -> None:
    """A .anim holds curves without a rig: with ``--onto`` a batch takes them (named or found in a
    folder) onto that scene's rig, and its result is byte for byte what ``convert --onto`` then
    ``optimize`` make of the file alone; without ``--onto`` naming one is convert's own one-line error."""
    lib = tmp_path / "lib"
    lib.mkdir()
    anim = lib / "wave.anim"
    assert cli.main(["convert", "builtin:waving", str(anim)]) == 0
    rig = tmp_path / "rig.json"
    assert cli.main(["convert", "builtin:waving", str(rig)]) == 0
    with pytest.raises(InputError) as e:
        expand_inputs([str(anim)])
    assert e.value.line() == f"{anim}: {cli.ANIM_NEEDS_RIG}"
    with pytest.raises(InputError, match="no clip in this folder"):
        expand_inputs([str(lib)])  # a folder's .anim files are clips only with a rig for them
    assert expand_inputs([str(lib)], anim=True) == [str(anim)]

    plan = _plan([str(anim), "-o", "o", "--onto", str(rig), "--max-evals", "5"])
    assert plan.onto == str(rig.resolve())
    plans = tmp_path / "plans"
    plans.mkdir()
    (plans / "plan.json").write_text(json.dumps({"convert": {"onto": "../rig.json"}}))
    assert _plan(["x", "-o", "o", "--plan", str(plans / "plan.json")]).onto == plan.onto  # the file's folder
    record = run_clip(Clip(str(anim), clip_key(str(anim), plan, versions())), plan, str(tmp_path / "out"))
    assert record["status"] == "ok", record
    onto = tmp_path / "onto.json"
    alone = tmp_path / "alone.json"
    assert cli.main(["convert", str(anim), str(onto), "--onto", str(rig)]) == 0
    assert cli.main(["optimize", str(onto), "--max-evals", "5", "-q", "-o", str(alone)]) == 0
    batch = tmp_path / "out" / record["folder"] / "scene.json"
    assert json.loads(batch.read_text()) == json.loads(alone.read_text())

    # the rig is part of the plan: another rig is another plan, so the clip is computed anew
    other = tmp_path / "other.json"
    other.write_text(json.dumps({**json.loads(rig.read_text()), "name": "another rig"}))
    again = _plan([str(anim), "-o", "o", "--onto", str(other), "--max-evals", "5"])
    assert again.digest() != plan.digest()
