"""``optimo-rt batch run | status | retry | report``: the command line of a batch.

``run`` takes the optimize command's own options (copied from its parser, so a new optimize option is
a batch option too) and convert's steps (``--reduce-keys``, ``--export``, ``--fps``), or a ``--plan``
file. Exit codes: 0 every clip ok (or skipped), 1 some clip failed, 2 bad input or options (one line),
130 stopped by Ctrl+C (the folder resumes with ``--resume``).
"""

from __future__ import annotations

import argparse
import json
import socket
from collections import Counter
from pathlib import Path
from typing import Any

from optimo_rt.errors import InputError
from optimo_rt.pids import pid_alive

EXPORT_FORMATS = ("native", "optimo", "anim", "gltf", "bvh")


def add_batch_parser(sub: Any, optimize: argparse.ArgumentParser) -> None:
    from optimo_rt.batch.plan import planned_actions
    from optimo_rt.cli import fps_option

    b = sub.add_parser("batch", help="run a library of clips through optimize (and convert) on Dask")
    steps = b.add_subparsers(dest="batch_command", metavar="run|status|retry|report")
    b.set_defaults(func=lambda args: _usage(b))
    r = steps.add_parser("run", help="import, reduce keys, optimize, check and export every clip")
    r.add_argument("inputs", nargs="+", metavar="INPUT", help="files, folders, globs or builtin:NAME")
    r.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="the batch's folder")
    r.add_argument("--plan", metavar="FILE", help="the steps' settings as TOML or JSON (options override)")
    r.add_argument(
        "--resume", action="store_true", help="continue the batch in OUTDIR: done clips are skipped"
    )
    convert = r.add_argument_group("convert steps")
    convert.add_argument(
        "--reduce-keys", type=float, metavar="DEG", help="refit clips with dense keys within DEG degrees"
    )
    convert.add_argument("--export", choices=EXPORT_FORMATS, help="also export each result in this format")
    convert.add_argument(
        "--fps", type=fps_option, help="glTF / BVH export: samples per second, or auto (as convert)"
    )
    convert.add_argument(
        "--onto", metavar="SCENE", help="the scene whose rig takes the curves of .anim inputs (as convert)"
    )
    convert.add_argument(
        "--deadline", type=float, metavar="SECONDS", help="each clip's optimization stops at its best then"
    )
    _engine_options(r)
    group = r.add_argument_group("optimization (as optimize)")
    for action in planned_actions(optimize):
        group._add_action(action)
    r.set_defaults(func=cmd_run, keeps_stop_signals=True, planned=planned_actions(optimize))
    s = steps.add_parser("status", help="what is done, failed and left in a batch's folder")
    s.add_argument("outdir", metavar="OUTDIR")
    s.set_defaults(func=cmd_status)
    t = steps.add_parser("retry", help="run a batch's failed (and stopped) clips again")
    t.add_argument("outdir", metavar="OUTDIR")
    t.add_argument("--failed", action="store_true", required=True, help="the failed and stopped clips")
    _engine_options(t)
    t.set_defaults(func=cmd_retry, keeps_stop_signals=True)
    p = steps.add_parser("report", help="write OUTDIR/report.html (plots) and report.csv")
    p.add_argument("outdir", metavar="OUTDIR")
    p.set_defaults(func=cmd_report)


def _engine_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("engine (Dask distributed)")
    where = g.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: the cores)")
    where.add_argument("--address", metavar="tcp://HOST:PORT", help="a running Dask scheduler")
    g.add_argument("--retries", type=int, default=2, help="reruns of a clip whose job raised (2)")
    g.add_argument(
        "--progress", choices=("bar", "jsonl"), default="bar", help="bar (stderr) or jsonl (stdout)"
    )
    g.add_argument("--dashboard", action="store_true", help="serve the Dask dashboard (needs bokeh)")


def _usage(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2


def cmd_run(args: argparse.Namespace) -> int:
    from optimo_rt.batch.manifest import Manifest
    from optimo_rt.batch.plan import expand_inputs, plan_from_args

    _check_engine_args(args)
    plan = plan_from_args(args, args.planned)
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise InputError("-o", args.output, "is a file; the batch's outputs go in a folder")
    manifest = Manifest(out)
    if manifest.exists() and not args.resume:
        done = len(manifest.done_keys())
        raise InputError(
            args.output, "", f"holds a batch already ({done} clips done): add --resume to continue it, "
            "or give another folder"
        )  # fmt: skip
    sources = expand_inputs(args.inputs, out, anim=plan.onto is not None)
    return _run(args, out, [(s, plan) for s in sources])


def cmd_retry(args: argparse.Namespace) -> int:
    from optimo_rt.batch.manifest import Manifest
    from optimo_rt.batch.runner import load_plan

    _check_engine_args(args)
    manifest = Manifest(args.outdir)
    if not manifest.exists():
        raise InputError(args.outdir, "", "no batch here (no manifest.jsonl)")
    work = []
    for record in manifest.entries():
        if record.get("status") in ("failed", "stopped"):
            plan = load_plan(args.outdir, str(record.get("plan")))
            if plan is None:
                raise InputError(
                    args.outdir, f"plans/{record.get('plan')}.json", "missing: the clip's plan is lost"
                )
            work.append((str(record["input"]), plan))
    if not work:
        print("no failed or stopped clips")
        return 0
    return _run(args, Path(args.outdir), work)


def _check_engine_args(args: argparse.Namespace) -> None:
    if args.workers is not None and not 1 <= args.workers <= 4096:
        raise InputError("--workers", str(args.workers), "must be a whole number from 1 to 4096")
    if args.retries < 0:
        raise InputError("--retries", str(args.retries), "must be 0 or more")
    if args.address is not None and "://" not in args.address:
        raise InputError(
            "--address", args.address, "expected tcp://HOST:PORT, for example tcp://10.0.0.5:8786"
        )


def _run(args: argparse.Namespace, out: Path, work: list[tuple[str, Any]]) -> int:
    from optimo_rt.batch import require
    from optimo_rt.batch.engine import Engine
    from optimo_rt.batch.jobs import Clip
    from optimo_rt.batch.plan import clip_key, versions
    from optimo_rt.batch.progress import BarProgress, JsonLinesProgress
    from optimo_rt.batch.runner import run_batch

    require("distributed")
    progress = JsonLinesProgress() if args.progress == "jsonl" else BarProgress()
    code_versions = versions()
    clips = []
    for source, plan in work:
        try:
            key = clip_key(source, plan, code_versions)
        except InputError:  # unreadable: its job fails with the reason the import gives
            import hashlib

            key = hashlib.sha256(f"unreadable\0{source}\0{plan.canonical()}".encode()).hexdigest()[:20]
        clips.append((Clip(source, key), plan))
    counts: Counter[str] = Counter()
    stopped = False
    with Engine(args.workers, args.address, args.dashboard, args.retries) as engine:
        plans = {p.digest(): p for _, p in clips}
        for digest, plan in plans.items():  # one pass per plan (retry may mix plans)
            mine = [c for c, p in clips if p.digest() == digest]
            run_counts, stopped = run_batch(
                mine, plan, out, engine.executor, lambda: engine.slots, progress, dashboard=engine.dashboard
            )
            counts.update(run_counts)
            if stopped:
                break
    if stopped:
        return 130
    from optimo_rt.batch.manifest import Manifest

    latest = Manifest(out).latest()
    failed = sum(1 for c, _ in clips if latest.get(c.key, {}).get("status") == "failed")
    return 1 if failed else 0


def cmd_status(args: argparse.Namespace) -> int:
    from optimo_rt.batch.manifest import Manifest

    manifest = Manifest(args.outdir)
    if not manifest.exists():
        raise InputError(args.outdir, "", "no batch here (no manifest.jsonl)")
    entries = manifest.entries()
    counts = Counter(str(r.get("status")) for r in entries)
    seconds = sum(float(r["seconds"]) for r in entries if isinstance(r.get("seconds"), int | float))
    running = [m for m in sorted((Path(args.outdir) / "running").glob("*.json")) if _still_running(m)]
    print(f"{len(entries)} clips: " + ", ".join(f"{n} {s}" for s, n in sorted(counts.items())))
    print(f"{seconds:.1f} s of clip time" + (f"; {len(running)} running now" if running else ""))
    bad = [r for r in entries if r.get("status") in ("failed", "stopped")]
    for r in bad[:20]:
        print(f"  {r.get('status')} {r.get('name')}: {r.get('reason')}")
    if len(bad) > 20:
        print(f"  ... and {len(bad) - 20} more (see manifest.jsonl)")
    if bad:
        print(f"rerun them with: optimo-rt batch retry --failed {args.outdir}")
    return 0


def _still_running(marker: Path) -> bool:
    """A clip's running marker whose process is alive (a killed batch leaves its markers behind; a
    process on another host is taken at its word)."""
    try:
        info = json.loads(marker.read_text("utf-8"))
        pid, host = int(info["pid"]), str(info["host"])
    except (OSError, ValueError, KeyError, TypeError):
        return False
    if host != socket.gethostname():
        return True
    return pid_alive(pid)


def cmd_report(args: argparse.Namespace) -> int:
    from optimo_rt.batch.manifest import Manifest
    from optimo_rt.batch.report import write_report

    if not Manifest(args.outdir).exists():
        raise InputError(args.outdir, "", "no batch here (no manifest.jsonl)")
    html_path, csv_path, n = write_report(args.outdir)
    print(f"wrote {html_path} and {csv_path} ({n} clips)")
    return 0
