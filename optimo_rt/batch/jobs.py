"""One clip, one idempotent job: import, reduce keys, optimize, check, export, on a worker.

The job calls the same functions as ``optimo-rt optimize`` and ``convert`` (:func:`cli.optimize_scene`,
:func:`cli.reduce_scene`, :func:`cli.export_scene`). Its outputs (``scene.json``, the export,
``summary.json``) are written into a temporary folder beside ``OUTDIR/clips/KEY/`` and renamed into
place last, so a clip's folder is complete or absent; a job whose folder is already complete returns
its summary without computing anything. Only the small record (the manifest's line) travels back.

Bad input, a failed optimization or an export the format cannot hold end the clip as ``failed`` with
the one line the command line would print (no retry: it would fail the same way); anything else is
raised, for the engine to retry. ``OUTDIR/running/KEY.json`` says which process runs a clip since when
(the progress display and the tests read it), and ``OUTDIR/STOP`` (written by the driver on Ctrl+C)
ends a running clip's optimization with its best so far, as the clip's deadline does.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import socket
import sys
import time
import uuid
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from optimo_rt.batch.plan import EXPORT_SUFFIX, Plan, clip_name
from optimo_rt.errors import ExportError, InputError, SolverError

SUMMARY = "summary.json"
SCENE = "scene.json"
STOP_FILE = "STOP"
SUMMARY_FIELDS = (
    "cost_before", "cost_after", "cost_after_check", "check_relative_error", "stopped_reason",
    "evaluations", "parameters", "keys", "algorithm",
)  # fmt: skip


@dataclass(frozen=True)
class Clip:
    """One input of a batch: ``source`` a file's absolute path or ``builtin:NAME``, ``key`` its
    identity (:func:`plan.clip_key`)."""

    source: str
    key: str

    @property
    def name(self) -> str:
        return clip_name(self.source)


def clip_folder(outdir: str | Path, key: str) -> Path:
    return Path(outdir) / "clips" / key


def running_marker(outdir: str | Path, key: str) -> Path:
    return Path(outdir) / "running" / f"{key}.json"


def run_clip(clip: Clip, plan: Plan, outdir: str) -> dict[str, Any]:
    """Run one clip (on a worker) and return its manifest record."""
    start = time.perf_counter()
    final = clip_folder(outdir, clip.key)
    done = _finished_summary(final)
    if done is not None:  # computed before (a driver killed before it wrote the line): nothing to do
        return _record(clip, plan, "ok", None, time.perf_counter() - start, done, reused=True)
    if (Path(outdir) / STOP_FILE).exists():
        return _record(clip, plan, "stopped", "the batch was stopped before this clip began", 0.0, None)
    marker = running_marker(outdir, clip.key)
    marker.parent.mkdir(parents=True, exist_ok=True)
    _write_json(
        marker, {"pid": os.getpid(), "host": socket.gethostname(), "name": clip.name, "started": time.time()}
    )
    temp = final.parent / f".{clip.key}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    try:
        try:
            summary = _compute(clip, plan, Path(outdir), temp, start)
        except (InputError, ExportError, SolverError, OSError) as e:
            return _record(clip, plan, "failed", failure_line(e, clip), time.perf_counter() - start, None)
        _publish(temp, final)
        status = "stopped" if summary["interrupted"] else "ok"
        reason = "stopped at its best by Ctrl+C (rerun with --resume)" if summary["interrupted"] else None
        return _record(clip, plan, status, reason, time.perf_counter() - start, summary)
    finally:
        shutil.rmtree(temp, ignore_errors=True)
        with contextlib.suppress(OSError):
            marker.unlink()


def failure_line(e: BaseException, clip: Clip) -> str:
    """The one line ``optimo-rt`` prints for this failure (without ``optimo-rt: error:``)."""
    if isinstance(e, InputError):
        return e.line()
    if isinstance(e, ExportError):
        return f"{clip.name}: the export cannot hold this scene: {e}"
    if isinstance(e, SolverError):
        first = str(e).splitlines()[0] if str(e) else "the optimization failed"
        return f"{clip.name}: the optimization failed: {first}"
    if isinstance(e, OSError):
        return f"{getattr(e, 'filename', None) or clip.name}: {e.strerror or e}"
    text = str(e).splitlines()[0] if str(e) else ""
    return f"{clip.name}: {type(e).__name__}" + (f": {text}" if text else "")


def export_name(source: str, fmt: str) -> str:
    """The export's file name in the clip's folder: the input's stem with the format's suffix (never
    the folder's own ``scene.json`` or ``summary.json``)."""
    stem = Path(source.removeprefix("builtin:")).stem or "clip"
    name = f"{stem}{EXPORT_SUFFIX[fmt]}"
    return f"{stem}-{fmt}{EXPORT_SUFFIX[fmt]}" if name in (SCENE, SUMMARY) else name


def _compute(clip: Clip, plan: Plan, outdir: Path, temp: Path, start: float) -> dict[str, Any]:
    from optimo_rt import cli
    from optimo_rt.io.scenes import dumps_scene, load_scene
    from optimo_rt.model.key_reduction import dense_curves

    notes: list[str] = []
    args = cli.build_parser().parse_args(["optimize", clip.source])
    for dest, value in plan.optimize.items():
        setattr(args, dest, value)
    args.quiet = True
    args.plugin = _load_plugins_once(args.plugin or [])
    stopped_by: list[str] = []

    def stop() -> bool:
        if plan.deadline is not None and time.perf_counter() - start > plan.deadline:
            stopped_by.append("deadline")
        elif (outdir / STOP_FILE).exists():
            stopped_by.append("interrupted")
        return bool(stopped_by)

    # a print anywhere in the steps goes to stderr: a local worker shares the driver's stdout, where
    # --progress jsonl writes its lines
    with warnings.catch_warnings(record=True) as held, contextlib.redirect_stdout(sys.stderr):
        warnings.simplefilter("default")
        up = cli.up_axis(args)
        if cli.is_anim(clip.source):
            scene = cli.load_anim_onto(clip.source, plan.onto, args.animation, notes.append, up)
        else:
            scene = load_scene(clip.source, args.animation, notes.append, up)
        reduction = None
        if plan.reduce_keys is not None and dense_curves(scene):
            keys_before = scene.key_count()
            scene, report = cli.reduce_scene(scene, plan.reduce_keys)
            reduction = {
                "tolerance_deg": plan.reduce_keys,
                "keys_before": keys_before,
                "keys_after": scene.key_count(),
                "worst_rotation_deg": report.worst_rotation_deg,
            }
        out_scene, summary = cli.optimize_scene(args, scene, notes.append, io.StringIO(), stop)
        temp.mkdir(parents=True)
        # the scene names its character relative to its folder: temp and the clip's folder are siblings
        _write_bytes(temp / SCENE, dumps_scene(out_scene, "native", temp).encode("utf-8"))
        export = None
        if plan.export is not None:
            export = export_name(clip.source, plan.export)
            cli.export_scene(out_scene, temp / export, plan.export, plan.fps, notes.append, say=notes.append)
    notes.extend(f"{w.category.__name__}: {w.message}" for w in held)
    if stopped_by:
        summary["stopped_reason"] = stopped_by[0]
    summary.update(
        {
            "input": clip.source,
            "key": clip.key,
            "reduction": reduction,
            "scene_file": SCENE,
            "export": export,
            "warnings": list(dict.fromkeys(notes)),
            "interrupted": stopped_by[:1] == ["interrupted"],
            "plan": plan.as_dict(),
        }
    )
    _write_bytes(temp / SUMMARY, (json.dumps(summary, indent=2) + "\n").encode("utf-8"))
    return summary


_LOADED_PLUGINS: dict[str, bytes] = {}  # the plugins this worker process has run: path -> bytes' hash


def _load_plugins_once(paths: list[str]) -> list[str]:
    """Run the plan's plugins that this process has not run yet (a worker runs many clips; a plugin
    registers its terms once per process); the paths left for the optimize code to load: none."""
    import hashlib

    from optimo_rt.plugins import load_plugin

    for path in paths:
        try:
            digest = hashlib.sha256(Path(path).read_bytes()).digest()
        except OSError as e:
            raise InputError(path, "", e.strerror or str(e)) from None
        if _LOADED_PLUGINS.get(path) != digest:
            load_plugin(path)
            _LOADED_PLUGINS[path] = digest
    return []


def _record(
    clip: Clip, plan: Plan, status: str, reason: str | None, seconds: float, summary: dict[str, Any] | None,
    reused: bool = False,
) -> dict[str, Any]:  # fmt: skip
    record: dict[str, Any] = {
        "key": clip.key,
        "input": clip.source,
        "name": clip.name,
        "plan": plan.digest(),
        "status": status,
        "reason": reason,
        "seconds": round(seconds, 4),
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    }
    if summary is not None:
        record.update({k: summary.get(k) for k in SUMMARY_FIELDS})
        record["optimize_seconds"] = summary.get("seconds")
        record["warnings"] = summary.get("warnings", [])
        record["keys_reduced"] = (summary.get("reduction") or {}).get("keys_after")
        record["folder"] = f"clips/{clip.key}"
        record["export"] = summary.get("export")
        plausibility = summary.get("plausibility")  # optimize's plausibility report, where it makes one
        if isinstance(plausibility, dict):
            record["plausible"] = plausibility.get("ok")
            record["plausibility"] = plausibility.get("summary")
    if reused:
        record["reused"] = True
    return record


def _finished_summary(folder: Path) -> dict[str, Any] | None:
    try:
        summary = json.loads((folder / SUMMARY).read_text("utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(summary, dict) or summary.get("interrupted"):
        return None
    return summary


def _publish(temp: Path, final: Path) -> None:
    """The finished folder into place in one rename (a stopped clip's folder, rerun, is replaced)."""
    _fsync_dir(temp)
    if final.exists():
        if _finished_summary(final) is not None:
            return  # another attempt of this clip (a worker thought lost) finished it first
        old = final.parent / f".{final.name}.old-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        os.rename(final, old)
        shutil.rmtree(old, ignore_errors=True)
    os.rename(temp, final)
    _fsync_dir(final.parent)


def _write_bytes(path: Path, data: bytes) -> None:
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def _write_json(path: Path, data: dict[str, Any]) -> None:
    temp = path.with_name(f".{path.name}.{os.getpid()}")
    _write_bytes(temp, json.dumps(data).encode("utf-8"))
    os.replace(temp, path)


def _fsync_dir(path: Path) -> None:
    if sys.platform == "win32":
        return
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
