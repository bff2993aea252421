"""``OUTDIR/manifest.jsonl``: one JSON line per finished clip, written and flushed to disk one at a time.

A line is a clip's record (:func:`jobs.run_clip`): ``status`` ok, failed, stopped or skipped, the
one-line ``reason``, ``seconds``, the cost before and after, the check's error, warnings. Later lines
for the same clip (a retry, a resume) supersede earlier ones. A driver killed in the middle of a line
leaves at most that line torn: reading skips it, and the next write starts on a line of its own.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

MANIFEST = "manifest.jsonl"
DONE = frozenset({"ok", "skipped"})  # a clip with such a line is not run again


class Manifest:
    def __init__(self, outdir: str | Path) -> None:
        self.path = Path(outdir) / MANIFEST

    def exists(self) -> bool:
        return self.path.exists()

    def records(self) -> Iterator[dict[str, Any]]:
        """Every whole line, oldest first."""
        try:
            text = self.path.read_text("utf-8", errors="replace")
        except FileNotFoundError:
            return
        for line in text.splitlines():
            try:
                record = json.loads(line)
            except ValueError:
                continue  # a line torn by a killed driver
            if isinstance(record, dict) and isinstance(record.get("key"), str):
                yield record

    def latest(self) -> dict[str, dict[str, Any]]:
        """The latest line of each clip, by key."""
        return {r["key"]: r for r in self.records()}

    def entries(self) -> list[dict[str, Any]]:
        """The latest line of each input under each plan (a fixed input has a new key: its new line
        supersedes the old one's failure), in the order they were first finished."""
        out: dict[tuple[str, str], dict[str, Any]] = {}
        for r in self.records():
            out[(str(r.get("input")), str(r.get("plan")))] = r
        return list(out.values())

    def done_keys(self) -> set[str]:
        return {k for k, r in self.latest().items() if r.get("status") in DONE}

    def append(self, record: dict[str, Any]) -> None:
        line = json.dumps(record, sort_keys=True, default=str) + "\n"
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "ab+") as f:
            if f.tell() > 0:
                f.seek(-1, os.SEEK_END)
                if f.read(1) != b"\n":
                    f.write(b"\n")  # the torn line of a killed driver ends here
            f.write(line.encode("utf-8"))
            f.flush()
            os.fsync(f.fileno())
