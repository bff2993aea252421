"""Shared bits of the benchmarks: scene list, interleaved timing, printing figures or JSON."""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
STICK_FIGURE = ROOT.parent / "shared" / "data" / "optimo-scenes" / "scene-stick-figure.json"


def scenes() -> list[str]:
    """The built-in scenes, and the OptiMo stick figure when ../shared/data is there."""
    out = ["builtin:waving", "builtin:conductor", "builtin:fox-tail"]
    if STICK_FIGURE.exists():
        out.append(str(STICK_FIGURE))
    return out


def interleaved(fns: dict[str, Callable[[], object]], rounds: int, per_round: int) -> dict[str, float]:
    """Median seconds per call of each function, measured in alternating rounds (noise hits all alike)."""
    samples: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(per_round):
                fn()
            samples[name].append((time.perf_counter() - t0) / per_round)
    return {k: statistics.median(v) for k, v in samples.items()}


def parser(description: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    return p


def report(rows: list[dict[str, Any]], as_json: bool, columns: list[tuple[str, str]]) -> None:
    if as_json:
        print(json.dumps(rows, indent=2))
        return

    def cell(fmt: str, value: Any) -> str:
        return "n/a" if value is None else fmt.format(value)

    widths = [
        max(len(title), *(len(cell(fmt, r[key])) for r in rows))
        for key, fmt, title in [(k, f, k) for k, f in columns]
    ]
    print("  ".join(k.ljust(w) for (k, _), w in zip(columns, widths, strict=True)))
    for r in rows:
        print("  ".join(cell(fmt, r[k]).ljust(w) for (k, fmt), w in zip(columns, widths, strict=True)))


def evaluation_seconds(scene: Any, gradient: bool = False, repeats: int = 3) -> tuple[float, int]:
    """Median seconds of one cost evaluation (or gradient) of ``scene``'s problem at its start, after
    one warm-up; and its parameter count: the baseline the latency benchmarks divide by."""
    from optimo_rt.solver.cost import Evaluator
    from optimo_rt.solver.problem import build_problem

    problem = build_problem(scene)
    ev = Evaluator(problem, scene.settings.weights)
    evaluate = ev.gradient if gradient else ev.total
    evaluate(problem.x0)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        evaluate(problem.x0)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), problem.n
