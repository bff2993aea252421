"""``optimo-rt batch`` on Dask: 16 clips on 1 and on 2 local workers, against the same clips one after
another in this process, side by side.

The clips are the four built-in scenes, four copies of each under other names (other bytes: a clip of
its own each), with the same plan (``--max-evals``, ``--algorithm``: BOBYQA by default, whose clips
take about a second each here; the engine's figures do not depend on the solver). Every configuration
runs the same job (:func:`optimo_rt.batch.jobs.run_clip`: import, optimize, check, write the clip's
folder) into a fresh folder:

- ``sequential``: the jobs called one after another in this process (no engine): the baseline;
- ``dask_1``, ``dask_2``: :func:`optimo_rt.batch.runner.run_batch` on a ``LocalCluster`` of 1 and of 2
  worker processes (one thread each), through ``Client.get_executor``;
- ``pool_2``: the same runner on ``concurrent.futures.ProcessPoolExecutor(2)``: what two plain processes
  gain on this machine, the control for ``dask_2``.

One BLAS thread everywhere (a Dask worker's nanny sets ``OMP_NUM_THREADS=1``; this process does too).

Figures: wall seconds of each (``startup_s``: the cluster's start, counted apart from ``run_s``), the
ratio of 1 worker to 2 workers (the speed-up of the second worker), and the engine's overhead per clip
(``dask_1``'s run against ``sequential``, divided by the clips). On a machine whose cores are shared,
2 workers gain less than 2x: the ratio measures this machine, the overhead the engine.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import parser, report

BUILTINS = ("waving", "conductor", "fox-tail", "skirt")
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _library(folder: Path, clips: int) -> list[str]:
    from optimo_rt.io.scenes import dumps_scene, load_scene

    out = []
    for i in range(clips):
        data = json.loads(dumps_scene(load_scene(f"builtin:{BUILTINS[i % len(BUILTINS)]}")))
        data["name"] = f"clip{i:02d}"
        path = folder / f"clip{i:02d}.json"
        path.write_text(json.dumps(data))
        out.append(str(path))
    return out


def _clips(sources: list[str], plan: Any) -> list[Any]:
    from optimo_rt.batch.jobs import Clip
    from optimo_rt.batch.plan import clip_key, versions

    v = versions()
    return [Clip(s, clip_key(s, plan, v)) for s in sources]


def _sequential(clips: list[Any], plan: Any, out: Path) -> dict[str, Any]:
    from optimo_rt.batch.jobs import run_clip

    t0 = time.perf_counter()
    records = [run_clip(c, plan, str(out)) for c in clips]
    run = time.perf_counter() - t0
    assert all(r["status"] == "ok" for r in records), records
    return {"startup_s": 0.0, "run_s": run, "total_s": run}


def _dask(clips: list[Any], plan: Any, out: Path, workers: int) -> dict[str, Any]:
    from optimo_rt.batch.engine import Engine
    from optimo_rt.batch.progress import NoProgress
    from optimo_rt.batch.runner import run_batch

    t0 = time.perf_counter()
    with Engine(workers=workers) as engine:
        started = time.perf_counter()
        slots = lambda: engine.slots  # noqa: E731
        counts, _ = run_batch(clips, plan, out, engine.executor, slots, NoProgress(), stop=lambda: False)
        run = time.perf_counter() - started
    total = time.perf_counter() - t0
    assert dict(counts) == {"ok": len(clips)}, counts
    return {"startup_s": started - t0, "run_s": run, "total_s": total}


def _process_pool(clips: list[Any], plan: Any, out: Path, workers: int) -> dict[str, Any]:
    """The same runner on the standard library's process pool: what plain processes gain here."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from optimo_rt.batch.progress import NoProgress
    from optimo_rt.batch.runner import run_batch

    t0 = time.perf_counter()
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        counts, _ = run_batch(clips, plan, out, pool, lambda: workers, NoProgress(), stop=lambda: False)
    run = time.perf_counter() - t0
    assert dict(counts) == {"ok": len(clips)}, counts
    return {"startup_s": 0.0, "run_s": run, "total_s": run}


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--clips", type=int, default=16)
    p.add_argument("--max-evals", type=int, default=200, help="each clip's evaluation budget (200)")
    p.add_argument("--rounds", type=int, default=1, help="runs of each configuration (medians)")
    p.add_argument(
        "--algorithm", default="bobyqa", help="each clip's algorithm (bobyqa: about a second a clip here)"
    )
    args = p.parse_args()
    for name in THREAD_VARIABLES:  # one BLAS thread here too, as in a Dask worker (its nanny sets them)
        os.environ.setdefault(name, "1")
    from optimo_rt.batch.plan import Plan

    plan = Plan({"max_evals": args.max_evals, "algorithm": args.algorithm})
    load_before = os.getloadavg()[0]
    samples: dict[str, list[dict[str, Any]]] = {"sequential": [], "dask_1": [], "dask_2": [], "pool_2": []}
    with tempfile.TemporaryDirectory(prefix="optimo-batch-bench-") as tmp:
        root = Path(tmp)
        (root / "lib").mkdir()
        clips = _clips(_library(root / "lib", args.clips), plan)
        runs = {
            "sequential": lambda out: _sequential(clips, plan, out),
            "dask_1": lambda out: _dask(clips, plan, out, 1),
            "dask_2": lambda out: _dask(clips, plan, out, 2),
            "pool_2": lambda out: _process_pool(clips, plan, out, 2),
        }
        for n in range(args.rounds):  # alternating order: a drift in the machine's load hits all alike
            for name in list(runs) if n % 2 == 0 else list(runs)[::-1]:
                samples[name].append(runs[name](root / f"{name}-{n}"))
    figures = {
        name: {k: statistics.median(s[k] for s in runs_of) for k in runs_of[0]}
        for name, runs_of in samples.items()
    }
    base = figures["sequential"]["run_s"]
    rows = []
    for name, f in figures.items():
        rows.append(
            {
                "config": name,
                "clips": args.clips,
                "startup_s": f["startup_s"],
                "run_s": f["run_s"],
                "total_s": f["total_s"],
                "run_vs_sequential": f["run_s"] / base,
                "per_clip_s": f["run_s"] / args.clips,
            }
        )
    one, two = figures["dask_1"], figures["dask_2"]
    summary = {
        "config": "summary",
        "speedup_2_workers_run": one["run_s"] / two["run_s"],
        "speedup_2_workers_total": one["total_s"] / two["total_s"],
        "overhead_per_clip_s": (one["run_s"] - base) / args.clips,
        "speedup_2_plain_processes": base / figures["pool_2"]["run_s"],
        "rounds": args.rounds,
        "load_average_before": load_before,
        "load_average_after": os.getloadavg()[0],
    }
    if args.json:
        print(json.dumps({"rows": rows, "summary": summary}, indent=2))
        return
    columns = [
        ("config", "{}"),
        ("clips", "{}"),
        ("startup_s", "{:.2f}"),
        ("run_s", "{:.2f}"),
        ("total_s", "{:.2f}"),
        ("run_vs_sequential", "{:.3f}"),
        ("per_clip_s", "{:.3f}"),
    ]
    report(rows, False, columns)
    print(
        f"1 worker / 2 workers: {summary['speedup_2_workers_run']:.2f}x (run), "
        f"{summary['speedup_2_workers_total']:.2f}x (with start-up); "
        f"engine overhead {1000 * summary['overhead_per_clip_s']:.0f} ms per clip (1 worker against "
        "sequential); "
        f"2 plain processes against sequential: {summary['speedup_2_plain_processes']:.2f}x; "
        f"load average {load_before:.1f} before, {summary['load_average_after']:.1f} after"
    )


if __name__ == "__main__":
    main()
