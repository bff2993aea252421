"""The driver's loop: submit the clips not yet done, a few ahead of the workers, and write each one's
manifest line as it finishes.

Resume is by key: a clip whose latest line is ok (or skipped) is not submitted again, and a clip whose
folder is complete but whose line was never written (the driver was killed between the two) is
recognised by its job without computing. A stop request (Ctrl+C, SIGTERM, SIGHUP) stops submitting,
writes ``OUTDIR/STOP`` so that running clips end their optimization at its best (their line says
"stopped": a resume runs them again), waits for them and returns.
"""

from __future__ import annotations

import json
import shutil
import time
from collections import Counter, deque
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, CancelledError, Executor, Future, wait
from pathlib import Path
from typing import Any, Protocol

from optimo_rt import stopping
from optimo_rt.batch.engine import ALLOWED_FAILURES
from optimo_rt.batch.jobs import STOP_FILE, Clip, failure_line, run_clip
from optimo_rt.batch.manifest import Manifest
from optimo_rt.batch.plan import Plan

Job = Callable[[Clip, Plan, str], dict[str, Any]]
POLL = 0.25  # seconds between looks at the running clips (the progress display's pace)


class Progress(Protocol):
    def begin(self, total: int, done_before: int, dashboard: str | None) -> None: ...
    def finished(self, record: dict[str, Any]) -> None: ...
    def update(self, running: Sequence[tuple[str, float]]) -> None: ...
    def note(self, text: str) -> None: ...
    def end(self, counts: dict[str, int], interrupted: bool) -> None: ...


def run_batch(
    clips: Sequence[Clip],
    plan: Plan,
    outdir: str | Path,
    executor: Executor,
    slots: Callable[[], int],
    progress: Progress,
    job: Job = run_clip,
    stop: Callable[[], bool] = stopping.requested,
    dashboard: str | None = None,
) -> tuple[Counter[str], bool]:
    """Run the clips; the count of this run's lines by status, and whether it was stopped."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "clips").mkdir(exist_ok=True)
    (out / STOP_FILE).unlink(missing_ok=True)
    shutil.rmtree(out / "running", ignore_errors=True)  # markers a killed run left
    _save_plan(out, plan)
    manifest = Manifest(out)
    done = manifest.done_keys()
    entries = {(r.get("input"), r.get("plan")): r for r in manifest.entries()}
    counts: Counter[str] = Counter()
    queue: deque[Clip] = deque()
    first: dict[str, Clip] = {}
    done_before = 0
    for clip in clips:
        if clip.key in done:
            done_before += 1
        elif clip.key in first:  # the same bytes under the same plan as another input: done once
            if entries.get((clip.source, plan.digest()), {}).get("status") != "skipped":
                line = {
                    "key": clip.key, "input": clip.source, "name": clip.name, "plan": plan.digest(),
                    "status": "skipped", "reason": f"the same clip as {first[clip.key].name}", "seconds": 0.0,
                }  # fmt: skip
                manifest.append(line)
                counts["skipped"] += 1
            done_before += 1
        else:
            first[clip.key] = clip
            queue.append(clip)
    progress.begin(len(clips), done_before, dashboard)
    inflight: dict[Future[dict[str, Any]], Clip] = {}
    stopping_now = False
    while queue or inflight:
        if not stopping_now and stop():
            stopping_now = True
            (out / STOP_FILE).write_text("stopped by the driver\n")
            progress.note(f"stopping: {len(inflight)} running clips end at their best; --resume continues")
        while not stopping_now and queue and len(inflight) < 2 * slots():
            clip = queue.popleft()
            inflight[executor.submit(job, clip, plan, str(out))] = clip
        finished, _ = wait(list(inflight), timeout=POLL, return_when=FIRST_COMPLETED)
        for future in finished:
            clip = inflight.pop(future)
            record = _outcome(future, clip, plan)
            if record.get("status") == "stopped" and not record.get("seconds"):
                continue  # never began: nothing to record
            manifest.append(record)
            counts[str(record["status"])] += 1
            progress.finished(record)
        progress.update(_running(out, inflight.values()))
    (out / STOP_FILE).unlink(missing_ok=True)
    progress.end(dict(counts), stopping_now)
    return counts, stopping_now


def _outcome(future: Future[dict[str, Any]], clip: Clip, plan: Plan) -> dict[str, Any]:
    try:
        return future.result()
    except CancelledError:
        reason = "cancelled by the engine"
    except Exception as e:  # retried already (the engine's retries); a worker that died under it
        if type(e).__name__ == "KilledWorker":
            reason = (
                f"{clip.name}: its worker died {ALLOWED_FAILURES} times while running it "
                "(killed, out of memory, or a crash in native code)"
            )
        else:
            reason = failure_line(e, clip)
    return {
        "key": clip.key, "input": clip.source, "name": clip.name, "plan": plan.digest(), "status": "failed",
        "reason": reason, "seconds": None,
    }  # fmt: skip


def _running(out: Path, clips: Sequence[Clip] | Any) -> list[tuple[str, float]]:
    """The clips that have begun on a worker, with their seconds so far, slowest first."""
    now = time.time()
    running = []
    for clip in clips:
        try:
            started = float(json.loads((out / "running" / f"{clip.key}.json").read_text())["started"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        running.append((clip.name, max(0.0, now - started)))
    return sorted(running, key=lambda r: -r[1])


def _save_plan(out: Path, plan: Plan) -> None:
    """``OUTDIR/plans/DIGEST.json``: what ``batch retry`` reruns a failed clip with."""
    from optimo_rt.io.atomic import write_text_atomic

    path = out / "plans" / f"{plan.digest()}.json"
    path.parent.mkdir(exist_ok=True)
    if not path.exists():
        write_text_atomic(path, json.dumps(plan.as_dict(), indent=2, sort_keys=True) + "\n")


def load_plan(outdir: str | Path, digest: str) -> Plan | None:
    try:
        return Plan.from_dict(json.loads((Path(outdir) / "plans" / f"{digest}.json").read_text("utf-8")))
    except (OSError, ValueError, AttributeError):
        return None
