"""``optimo-rt batch report OUTDIR``: ``report.html`` (plots embedded, a row per clip) and ``report.csv``.

The plots are what a supervisor looks at first: each clip's cost before and after (log scale, sorted
by the reduction), the distribution of the reductions, failures by reason (the reason with the file's
name taken out, so that one cause reads as one bar) and the time per clip. A clip's latest line counts
(see :meth:`Manifest.entries`).
"""

from __future__ import annotations

import base64
import csv
import html
import io
import math
import re
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from optimo_rt.batch import require
from optimo_rt.batch.manifest import Manifest
from optimo_rt.io.atomic import write_bytes_atomic, write_text_atomic

COLUMNS = (
    "name", "status", "reason", "seconds", "cost_before", "cost_after", "reduction_percent",
    "cost_after_check", "check_relative_error", "plausible", "plausibility", "algorithm", "stopped_reason",
    "evaluations", "warnings", "folder", "input",
)  # fmt: skip


def reduction_percent(record: dict[str, Any]) -> float | None:
    """How much lower the cost ended, in percent of where it began."""
    before, after = record.get("cost_before"), record.get("cost_after")
    if not isinstance(before, int | float) or not isinstance(after, int | float) or not before > 0:
        return None
    return 100.0 * (before - after) / before


def failure_cause(record: dict[str, Any]) -> str:
    """The reason without the clip's own file: ``/a/b.json: line 3: not valid JSON`` -> ``not valid
    JSON`` (the place in a file differs from clip to clip, the cause does not)."""
    reason = str(record.get("reason") or "unknown")
    for prefix in (str(record.get("input") or ""), str(record.get("name") or "")):
        if prefix and reason.startswith(prefix):
            reason = reason[len(prefix) :].lstrip(": ")
    reason = re.sub(r"^(line \d+(?: column \d+)?|[\w.\[\]]+(?:\.\w+|\[\d+\])+):\s*", "", reason)
    return reason if len(reason) <= 70 else reason[:67] + "..."


def rows(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    out = []
    for r in records:
        row = {c: r.get(c) for c in COLUMNS}
        row["reduction_percent"] = reduction_percent(r)
        row["warnings"] = len(r.get("warnings") or [])
        out.append(row)
    return out


def write_report(outdir: str | Path) -> tuple[Path, Path, int]:
    """Write OUTDIR/report.html and OUTDIR/report.csv; their paths and the number of clips."""
    out = Path(outdir)
    records = Manifest(out).entries()
    table = rows(records)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(COLUMNS), lineterminator="\n")
    writer.writeheader()
    for row in table:
        writer.writerow({k: "" if v is None else v for k, v in row.items()})
    csv_path, html_path = out / "report.csv", out / "report.html"
    write_bytes_atomic(csv_path, buffer.getvalue().encode("utf-8"))
    write_text_atomic(html_path, _page(out, records, table))
    return html_path, csv_path, len(table)


def _plots(records: Sequence[dict[str, Any]]) -> list[tuple[str, str]]:
    """(title, PNG as base64) of each plot that has something to show."""
    require("matplotlib", "batch report")
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    done = [r for r in records if reduction_percent(r) is not None]
    failed = [r for r in records if r.get("status") == "failed"]
    timed = [r for r in records if isinstance(r.get("seconds"), int | float) and not r.get("reused")]
    plots: list[tuple[str, Any]] = []
    if done:
        ordered = sorted(done, key=lambda r: -float(reduction_percent(r) or 0.0))
        fig, ax = plt.subplots(figsize=(9, 3.6))
        x = range(len(ordered))
        ax.vlines(x, [r["cost_after"] for r in ordered], [r["cost_before"] for r in ordered], color="0.7")
        ax.scatter(x, [r["cost_before"] for r in ordered], label="before", color="tab:red", zorder=3)
        ax.scatter(x, [r["cost_after"] for r in ordered], label="after", color="tab:blue", zorder=3)
        if min(min(r["cost_after"] for r in ordered), min(r["cost_before"] for r in ordered)) > 0:
            ax.set_yscale("log")
        ax.set_xticks(list(x), [_short(r["name"]) for r in ordered], rotation=60, ha="right", fontsize=7)
        ax.set_ylabel("cost")
        ax.legend()
        plots.append(("Cost before and after, per clip (largest reduction first)", fig))
        fig, ax = plt.subplots(figsize=(6, 3.2))
        values = [float(reduction_percent(r) or 0.0) for r in done]
        ax.hist(values, bins=min(20, max(5, int(math.sqrt(len(values))) + 1)), color="tab:blue")
        ax.set_xlabel("cost reduction (% of the original)")
        ax.set_ylabel("clips")
        plots.append(("Distribution of the reductions", fig))
    if failed:
        causes = Counter(failure_cause(r) for r in failed).most_common(12)
        fig, ax = plt.subplots(figsize=(9, 0.5 + 0.35 * len(causes)))
        ax.barh([c for c, _ in causes][::-1], [n for _, n in causes][::-1], color="tab:red")
        ax.set_xlabel("failed clips")
        ax.tick_params(axis="y", labelsize=7)
        plots.append(("Failures by reason", fig))
    if timed:
        fig, ax = plt.subplots(figsize=(6, 3.2))
        ax.hist(
            [float(r["seconds"]) for r in timed], bins=min(20, max(5, len(timed) // 2)), color="tab:green"
        )
        ax.set_xlabel("seconds per clip")
        ax.set_ylabel("clips")
        plots.append(("Time per clip", fig))
    out = []
    for title, fig in plots:
        fig.tight_layout()
        png = io.BytesIO()
        fig.savefig(png, format="png", dpi=90)
        plt.close(fig)
        out.append((title, base64.b64encode(png.getvalue()).decode("ascii")))
    return out


def _short(name: str) -> str:
    return name if len(name) <= 28 else "..." + name[-25:]


def _cell(column: str, value: Any) -> str:
    if value is None:
        return ""
    if column == "folder":
        return f'<a href="{html.escape(str(value))}/">{html.escape(str(value))}</a>'
    if isinstance(value, float):
        return f"{value:.1f}" if column in ("reduction_percent", "seconds") else f"{value:.5g}"
    return html.escape(str(value))


def _page(out: Path, records: Sequence[dict[str, Any]], table: Sequence[dict[str, Any]]) -> str:
    counts = Counter(str(r.get("status")) for r in records)
    reductions = sorted(x for x in (reduction_percent(r) for r in records) if x is not None)
    median = f"{reductions[len(reductions) // 2]:.1f} %" if reductions else "n/a"
    summary = ", ".join(f"{n} {s}" for s, n in sorted(counts.items())) or "no clips"
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>optimo-rt batch: {html.escape(str(out))}</title>",
        "<style>body{font-family:sans-serif;margin:1.5em} table{border-collapse:collapse;font-size:13px}"
        "td,th{border:1px solid #ccc;padding:2px 6px;text-align:left} tr.failed{background:#fdd}"
        "tr.stopped{background:#ffd} img{max-width:100%}</style></head><body>",
        f"<h1>Batch {html.escape(out.name)}</h1>",
        f"<p>{len(records)} clips: {html.escape(summary)}; median cost reduction {median}.</p>",
    ]
    for title, png in _plots(records):
        parts.append(
            f"<h2>{html.escape(title)}</h2><img alt='{html.escape(title)}' src='data:image/png;base64,{png}'>"
        )
    parts.append("<h2>Clips</h2><table><tr>" + "".join(f"<th>{c}</th>" for c in COLUMNS) + "</tr>")
    for row in table:
        cls = html.escape(str(row["status"]))
        parts.append(
            f"<tr class='{cls}'>" + "".join(f"<td>{_cell(c, row[c])}</td>" for c in COLUMNS) + "</tr>"
        )
    parts.append("</table></body></html>\n")
    return "\n".join(parts)
