"""optimo-rt batch on Dask: a LocalCluster of 2 worker processes, and a scheduler with two workers on
127.0.0.1 (``--address``). Each batch runs as the command a user types, in its own process.

Expectations come from elsewhere: each clip's output is compared byte for byte with ``optimo-rt optimize``
(after ``convert --reduce-keys`` for the dense clips) run on that clip alone, and a bad clip's reason with
the line ``optimize`` prints for it.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest

from optimo_rt import cli
from tests.conftest import ROOT, SHARED_DATA

pytest.importorskip(
    "distributed", reason="optimo-rt batch needs dask[distributed]: pip install 'optimo-rt[batch]'"
)

EVALS = "10"  # few: the skirt on Levenberg-Marquardt (the default for it) takes a while per evaluation
TOLERANCE = "0.5"  # --reduce-keys: the exported BVH and glTF have a key on every frame
STICK_FIGURE = SHARED_DATA / "optimo-scenes" / "scene-stick-figure.json"
SLOW_TERM = """
import os, time
from pathlib import Path
from optimo_rt.plugins import register_term

EXIT_ONCE = {exit_once}
if EXIT_ONCE:  # the first clip to load this plugin, anywhere, ends its worker process there and then
    try:
        fd = os.open(Path(__file__).with_name("exited-once"), os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        pass
    else:
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        os._exit(3)


def slow(ctx):
    time.sleep(0.01)
    return 0.0 * ctx.times


register_term("slow", slow)
"""


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"}


def _batch(words: Sequence[str], **kw: Any) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "optimo_rt", "batch", *words], env=_env(), capture_output=True, text=True, **kw
    )


def _start_batch(words: Sequence[str]) -> subprocess.Popen[str]:
    """A batch in a session of its own (its workers are its children: one killpg ends them all)."""
    return subprocess.Popen(
        [sys.executable, "-m", "optimo_rt", "batch", *words],
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _start_dask(words: Sequence[str]) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "dask", *words],  # the dask command of this Python
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


def _lines(out: Path) -> list[dict[str, Any]]:
    path = out / "manifest.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def _scene_copy(tmp: Path, builtin: str, name: str) -> Path:
    """A built-in scene as a native file under another name (other bytes: a clip of its own)."""
    path = tmp / f"{name}.json"
    assert cli.main(["convert", f"builtin:{builtin}", str(path)]) == 0
    data = json.loads(path.read_text())
    data["name"] = name
    path.write_text(json.dumps(data, indent=1))
    return path


def _plugin(tmp: Path, exit_once: bool) -> Path:
    path = tmp / ("exit_once_then_slow.py" if exit_once else "slow.py")
    path.write_text(SLOW_TERM.format(exit_once=exit_once))
    return path


def _alone(clip: str, tmp: Path) -> Path:
    """The scene ``optimo-rt optimize`` writes for this clip alone (dense clips reduced by convert first)."""
    out = tmp / f"alone-{abs(hash(clip))}.json"
    source = clip
    if clip.endswith((".bvh", ".glb")):
        source = str(tmp / f"reduced-{abs(hash(clip))}.json")
        assert cli.main(["convert", clip, source, "--reduce-keys", TOLERANCE]) == 0
    assert cli.main(["optimize", source, "-q", "--max-evals", EVALS, "-o", str(out)]) == 0
    return out


def _exported(scene: Path, suffix: str) -> bytes:
    """The scene as ``optimo-rt convert`` exports it."""
    out = scene.with_suffix(suffix)
    assert cli.main(["convert", str(scene), str(out)]) == 0
    return out.read_bytes()


def _document(path: Path) -> Any:
    """A saved scene's JSON with its character's file as an absolute path (each file names it relative
    to its own folder, so two folders write two texts for one scene)."""
    doc = json.loads(path.read_text())
    if doc.get("character"):
        doc["character"]["gltf"] = str((path.parent / doc["character"]["gltf"]).resolve())
    return doc


@pytest.fixture(scope="module")
def library(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, list[str]]]:
    """Mixed formats: the four built-in scenes, the stick figure (where ../shared/data has it), a BVH and a
    glTF (exported from built-in scenes: a key on every frame) and one malformed file."""
    lib = tmp_path_factory.mktemp("library")
    assert cli.main(["convert", "builtin:waving", str(lib / "waving.bvh")]) == 0
    assert cli.main(["convert", "builtin:fox-tail", str(lib / "fox-tail.glb")]) == 0
    (lib / "broken.json").write_text('{"format": "optimo-rt", "joints": [\n')
    if STICK_FIGURE.exists():
        (lib / "stick-figure.json").write_bytes(STICK_FIGURE.read_bytes())
    builtins = [f"builtin:{name}" for name in ("waving", "conductor", "fox-tail", "skirt")]
    yield lib, builtins


@pytest.fixture(scope="module")
def mixed_run(library: tuple[Path, list[str]], tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    lib, builtins = library
    out = tmp_path_factory.mktemp("batch") / "out"
    words = ["run", str(lib), *builtins, "-o", str(out), "--workers", "2", "--max-evals", EVALS]
    done = _batch([*words, "--reduce-keys", TOLERANCE, "--export", "bvh", "--progress", "jsonl"])
    yield lib, builtins, out, done


def test_a_mixed_library_ends_with_one_line_per_clip_the_malformed_one_failed(
    mixed_run: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    lib, builtins, out, done = mixed_run
    assert done.returncode == 1, done.stderr  # one clip failed
    clips = [*builtins, *(str(p) for p in sorted(lib.iterdir()))]
    if not STICK_FIGURE.exists():
        assert len(clips) == 7, "the stick figure is the 8th clip where ../shared/data has it"
    else:
        assert len(clips) == 8
    lines = _lines(out)
    assert sorted(r["input"] for r in lines) == sorted(clips)
    assert cli.main(["optimize", str(lib / "broken.json"), "-q"]) == 2
    expected = capsys.readouterr().err.strip().removeprefix("optimo-rt: error: ")
    by_input = {r["input"]: r for r in lines}
    assert (by_input[str(lib / "broken.json")]["status"], by_input[str(lib / "broken.json")]["reason"]) == (
        "failed",
        expected,
    )
    assert [r["status"] for r in lines].count("ok") == len(clips) - 1
    events = [json.loads(line) for line in done.stdout.splitlines()]
    assert events[0]["event"] == "begin" and events[0]["total"] == len(clips)
    assert sum(e["event"] == "clip" for e in events) == len(clips) and events[-1]["event"] == "end"
    assert events[-1]["counts"] == {"ok": len(clips) - 1, "failed": 1}
    assert done.stderr == ""


def test_each_batch_output_equals_optimize_on_that_clip_alone(mixed_run: Any, tmp_path: Path) -> None:
    out = mixed_run[2]
    ok = [r for r in _lines(out) if r["status"] == "ok"]
    assert len(ok) >= 6
    for record in ok:
        alone = _alone(record["input"], tmp_path)
        batch = out / record["folder"] / "scene.json"
        if json.loads(alone.read_text()).get("character") is None:
            assert batch.read_bytes() == alone.read_bytes(), record["name"]
        assert _document(batch) == _document(alone), record["name"]
        assert record["export"].endswith(".bvh")
        exported = (out / record["folder"] / record["export"]).read_bytes()
        assert exported == _exported(alone, ".bvh"), record["name"]
        summary = json.loads((out / record["folder"] / "summary.json").read_text())
        assert summary["cost_after"] == record["cost_after"] and summary["input"] == record["input"]
        assert record["cost_after_check"] == summary["cost_after_check"] is not None
        assert record["plausible"] == summary["plausibility"]["ok"]  # optimize's plausibility report
        assert record["plausibility"] == summary["plausibility"]["summary"]
        assert record["algorithm"] == summary["algorithm"]


def test_status_and_report_of_a_finished_batch(mixed_run: Any, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("matplotlib")
    out = mixed_run[2]
    n = len(_lines(out))
    assert cli.main(["batch", "status", str(out)]) == 0
    text = capsys.readouterr().out
    assert text.startswith(f"{n} clips: 1 failed, {n - 1} ok\n") and "broken.json" in text
    assert cli.main(["batch", "report", str(out)]) == 0
    page = (out / "report.html").read_text()
    assert page.count("<tr class='ok'>") == n - 1 and page.count("<tr class='failed'>") == 1
    assert page.count("src='data:image/png;base64,") == 4


def test_a_killed_worker_and_a_job_that_exits_its_process_lose_no_clip(tmp_path: Path) -> None:
    clips = [str(_scene_copy(tmp_path, b, f"clip{i}")) for i, b in enumerate(["waving", "conductor"] * 3)]
    plugin = _plugin(tmp_path, exit_once=True)
    out = tmp_path / "out"
    words = ["run", *clips, "-o", str(out), "--workers", "2", "--max-evals", "60"]
    run = _start_batch([*words, "--plugin", str(plugin), "--term", "plugin:slow", "--progress", "jsonl"])
    exited = tmp_path / "exited-once"
    killed: int | None = None
    while run.poll() is None and killed is None:  # kill the worker of a clip that runs (not the exited one)
        for marker in (out / "running").glob("*.json") if (out / "running").is_dir() else []:
            try:
                info = json.loads(marker.read_text())
            except (OSError, ValueError):
                continue
            pid = int(info["pid"])
            gone = exited.exists() and int(exited.read_text() or 0) == pid
            if not gone and time.time() - float(info["started"]) > 0.3:
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    continue
                killed = pid
                break
        time.sleep(0.05)
    stderr = run.communicate(timeout=600)[1]
    assert killed is not None and exited.exists(), stderr
    assert run.returncode == 0, stderr
    lines = _lines(out)
    assert sorted(r["input"] for r in lines) == sorted(clips)
    assert {r["status"] for r in lines} == {"ok"}
    workers = {r["worker"].rsplit(":", 1)[1] for r in lines}
    assert str(killed) not in workers and exited.read_text() not in workers  # no clip ended on them
    for r in lines:
        assert (out / r["folder"] / "summary.json").is_file()


def test_a_killed_driver_resumes_without_recomputing_a_clip(tmp_path: Path) -> None:
    clips = [str(_scene_copy(tmp_path, b, f"clip{i}")) for i, b in enumerate(["waving", "conductor"] * 3)]
    plugin = _plugin(tmp_path, exit_once=False)
    out = tmp_path / "out"
    words = ["run", *clips, "-o", str(out), "--workers", "2", "--max-evals", "60", "--plugin", str(plugin)]
    words += ["--term", "plugin:slow", "--progress", "jsonl"]
    run = _start_batch(words)
    while run.poll() is None and len(_lines(out)) < 2:
        time.sleep(0.05)
    os.killpg(run.pid, signal.SIGKILL)  # the driver and its local workers, mid-run
    run.communicate(timeout=60)
    before = _lines(out)
    assert 2 <= len(before) < len(clips), "the driver was killed mid-run"
    folders = {p.name: p.joinpath("scene.json").stat().st_mtime_ns for p in (out / "clips").iterdir()}
    resumed = _batch([*words, "--resume"], timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    after = _lines(out)
    assert after[: len(before)] == before  # nothing rewritten
    new = after[len(before) :]
    assert {r["key"] for r in before}.isdisjoint(r["key"] for r in new)  # no recorded clip ran again
    assert sorted(r["input"] for r in after) == sorted(clips) and {r["status"] for r in after} == {"ok"}
    for key, stamp in folders.items():  # a folder finished before the kill: reused, not rewritten
        if not key.startswith("."):
            assert (out / "clips" / key / "scene.json").stat().st_mtime_ns == stamp
    reused = {r["key"] for r in new if r.get("reused")}
    assert reused == {k for k in folders if not k.startswith(".")} - {r["key"] for r in before}
    events = [json.loads(line) for line in resumed.stdout.splitlines()]
    assert events[0] == {"event": "begin", "total": len(clips), "done_before": len(before), "dashboard": None}


def test_ctrl_c_stops_at_the_clips_best_and_resume_finishes(tmp_path: Path) -> None:
    clips = [str(_scene_copy(tmp_path, b, f"clip{i}")) for i, b in enumerate(["waving", "conductor"] * 2)]
    plugin = _plugin(tmp_path, exit_once=False)
    out = tmp_path / "out"
    words = ["run", *clips, "-o", str(out), "--workers", "2", "--max-evals", "120", "--plugin", str(plugin)]
    words += ["--term", "plugin:slow", "--progress", "jsonl"]
    run = _start_batch(words)
    while run.poll() is None and not any(
        (out / "running").glob("*.json") if (out / "running").is_dir() else []
    ):
        time.sleep(0.05)
    time.sleep(1.0)
    os.killpg(run.pid, signal.SIGINT)  # a terminal's Ctrl+C reaches the whole group, the workers too
    stderr = run.communicate(timeout=600)[1]
    assert run.returncode == 130, stderr
    lines = _lines(out)
    assert lines and {r["status"] for r in lines} == {"stopped"}
    assert all(r["reason"].startswith("stopped at its best by Ctrl+C") for r in lines)
    assert all(r["stopped_reason"] == "interrupted" and r["evaluations"] < 120 for r in lines)
    resumed = _batch([*words, "--resume"], timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    latest = {r["input"]: r for r in _lines(out)}
    assert sorted(latest) == sorted(clips) and {r["status"] for r in latest.values()} == {"ok"}
    assert all(r["stopped_reason"] == "max_evaluations" for r in latest.values())


def test_a_deadline_stops_at_the_best_and_retry_reruns_only_the_fixed_clip(tmp_path: Path) -> None:
    plugin = _plugin(tmp_path, exit_once=False)
    clip = tmp_path / "clip.json"
    clip.write_text('{"format": ')
    out = tmp_path / "out"
    words = ["run", "builtin:waving", str(clip), "-o", str(out), "--workers", "2", "--max-evals", "100000"]
    words += ["--plugin", str(plugin), "--term", "plugin:slow", "--deadline", "1", "--progress", "jsonl"]
    first = _batch(words, timeout=600)
    assert first.returncode == 1, first.stderr
    lines = {r["input"]: r for r in _lines(out)}
    waving = lines["builtin:waving"]
    assert (waving["status"], waving["stopped_reason"]) == ("ok", "deadline") and waving[
        "evaluations"
    ] < 100000
    assert lines[str(clip)]["status"] == "failed" and lines[str(clip)]["reason"].startswith(f"{clip}: ")
    assert cli.main(["convert", "builtin:conductor", str(clip)]) == 0  # the file fixed
    retried = _batch(["retry", "--failed", str(out), "--workers", "1", "--progress", "jsonl"], timeout=600)
    assert retried.returncode == 0, retried.stderr
    after = _lines(out)
    assert len(after) == 3 and after[2]["input"] == str(clip) and after[2]["status"] == "ok"  # only it ran
    assert after[2]["stopped_reason"] == "deadline"  # with the plan it failed under
    status = subprocess.run(
        [sys.executable, "-m", "optimo_rt", "batch", "status", str(out)],
        env=_env(),
        capture_output=True,
        text=True,
    )
    assert status.stdout.startswith("2 clips: 2 ok\n"), status.stdout


def test_the_same_batch_on_a_scheduler_and_two_workers_by_address(
    library: tuple[Path, list[str]], tmp_path: Path
) -> None:
    lib, builtins = library
    scheduler_file = tmp_path / "scheduler.json"
    where = ["--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(scheduler_file)]
    procs = [_start_dask(["scheduler", *where])]
    try:
        while not scheduler_file.exists():
            assert procs[0].poll() is None, "dask scheduler ended"
            time.sleep(0.1)
        time.sleep(0.2)
        address = json.loads(scheduler_file.read_text())["address"]
        for _ in range(2):
            procs.append(_start_dask(["worker", address, "--nthreads", "1", "--no-dashboard"]))
        out = tmp_path / "out"
        clips = [*builtins[:2], str(lib / "waving.bvh"), str(lib / "broken.json")]
        done = _batch(
            ["run", *clips, "-o", str(out), "--address", address, "--max-evals", EVALS, "--reduce-keys", TOLERANCE,
             "--progress", "jsonl"],
            timeout=600,
        )  # fmt: skip
        assert done.returncode == 1, done.stderr
        lines = _lines(out)
        assert sorted(r["input"] for r in lines) == sorted(clips)
        by_input = {r["input"]: r for r in lines}
        assert by_input[str(lib / "broken.json")]["status"] == "failed"
        for clip in clips[:3]:
            assert by_input[clip]["status"] == "ok"
            scene = out / by_input[clip]["folder"] / "scene.json"
            assert _document(scene) == _document(_alone(clip, tmp_path))
        assert len({r["worker"] for r in lines if r["status"] == "ok"}) >= 1
    finally:
        for p in reversed(procs):
            os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            p.wait(timeout=60)


def _raises_on_the_first_attempt(clip: Any, plan: Any, outdir: str) -> dict[str, Any]:
    """A job whose first attempt at each clip raises (a fault of the moment, not of the input), on
    whichever worker runs it; every attempt leaves a line in ``attempts-KEY``."""
    from optimo_rt.batch.jobs import run_clip

    attempts = Path(outdir) / f"attempts-{clip.key}"
    with attempts.open("a") as f:
        f.write(f"{os.getpid()}\n")
    if len(attempts.read_text().splitlines()) == 1:
        raise RuntimeError("the network share went away")
    return run_clip(clip, plan, outdir)


@pytest.mark.parametrize("retries", [1, 0])
def test_a_job_that_raises_is_retried_by_the_engine_as_many_times_as_asked(retries: int, tmp_path: Path) -> None:
    """``--retries``: an exception other than bad input is the engine's to retry (Dask's own
    ``retries=``); a clip ends ok on its second attempt when one is allowed, and failed with the
    exception's line when none is."""
    import cloudpickle

    from optimo_rt.batch.engine import Engine
    from optimo_rt.batch.jobs import Clip
    from optimo_rt.batch.plan import Plan, clip_key, versions
    from optimo_rt.batch.progress import NoProgress
    from optimo_rt.batch.runner import run_batch

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers need not import the tests
    plan = Plan({"max_evals": 5})
    clip = Clip("builtin:waving", clip_key("builtin:waving", plan, versions()))
    out = tmp_path / "out"
    with Engine(workers=1, retries=retries) as engine:
        counts, stopped = run_batch(
            [clip], plan, out, engine.executor, lambda: engine.slots, NoProgress(),
            job=_raises_on_the_first_attempt, stop=lambda: False,
        )  # fmt: skip
    attempts = (out / f"attempts-{clip.key}").read_text().splitlines()
    (line,) = _lines(out)
    assert not stopped and len(attempts) == 1 + retries
    if retries:
        assert dict(counts) == {"ok": 1} and line["status"] == "ok"
    else:
        assert dict(counts) == {"failed": 1}
        assert line["reason"] == "builtin:waving: RuntimeError: the network share went away"
