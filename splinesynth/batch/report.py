"""The batch's reports in OUTDIR: ``summary.json`` (rows + run record; what ``--resume`` reads),
``summary.csv`` (the same rows for a spreadsheet) and ``index.html`` (a table with thumbnails
that a browser opens offline: no external assets, relative links, failed rows first)."""

from __future__ import annotations

import csv
import html
import io
import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any
from urllib.parse import quote

from splinesynth.batch.task import STATUSES
from splinesynth.io.atomic import atomic_path
from splinesynth.model.result import ALL_COST_TERMS

COLUMNS = (
    "path",
    "status",
    "error",
    *ALL_COST_TERMS,
    "clearance",
    "tolerance",
    "evaluations",
    "seconds",
    "seed",
    "wall_seconds",
    "input_hash",
    "config",
    "settings_hash",
    "outputs",
    "notes",
    "resumed",
)
SUMMARY_JSON, SUMMARY_CSV, INDEX_HTML = "summary.json", "summary.csv", "index.html"


def _write_text(path: Path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def counts(rows: Iterable[dict[str, Any]]) -> dict[str, int]:
    out = dict.fromkeys(STATUSES, 0)
    for row in rows:
        out[row["status"]] += 1
    return out


def read_previous(outdir: Path) -> dict[str, dict[str, Any]]:
    """The rows of an earlier run's summary.json by design path ({} when there is none)."""
    try:
        data = json.loads((outdir / SUMMARY_JSON).read_text(encoding="utf-8"))
        return {row["path"]: row for row in data["designs"]}
    except (OSError, ValueError, KeyError, TypeError):
        return {}


def write_summary(outdir: Path, rows: list[dict[str, Any]], record: dict[str, Any]) -> None:
    """summary.json and summary.csv, rows sorted by path."""
    rows = sorted(rows, key=lambda r: r["path"])
    _write_text(
        outdir / SUMMARY_JSON,
        json.dumps({**record, "counts": counts(rows), "designs": rows}, indent=1, allow_nan=False, default=str) + "\n",
    )
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow(
            {
                **row,
                "outputs": ";".join(row["outputs"]),
                **{k: "" if row[k] is None else row[k] for k in COLUMNS if k != "outputs"},
            }
        )
    _write_text(outdir / SUMMARY_CSV, buffer.getvalue())


STYLE = """body{font:14px system-ui,sans-serif;margin:1.5em;color:#222}
table{border-collapse:collapse}td,th{border-bottom:1px solid #ddd;padding:4px 8px;vertical-align:top}
th{background:#f4f4f4;text-align:left}td.n{text-align:right;font-variant-numeric:tabular-nums}
.failed{background:#fde8e8}.infeasible{background:#fff4de}.ok{background:#fff}
.badge{font-weight:600}.failed .badge{color:#b00020}.infeasible .badge{color:#a15c00}.ok .badge{color:#1b7a3a}
img{width:240px;border:1px solid #ccc;background:#fff}.msg{max-width:28em}"""

ORDER = {"failed": 0, "infeasible": 1, "ok": 2}


def _number(value: Any, digits: int = 5) -> str:
    if value is None:
        return ""
    return f"{value:.{digits}g}" if isinstance(value, float) else str(value)


def _link(rel: str, text: str) -> str:
    return f'<a href="{quote(rel)}">{html.escape(text)}</a>'


def _row_html(row: dict[str, Any]) -> str:
    outputs = row["outputs"]
    png = next((o for o in outputs if o.lower().endswith(".png")), None)
    thumb = (
        f'<a href="{quote(png)}"><img src="{quote(png)}" alt="preview of {html.escape(row["path"])}" '
        f'loading="lazy"></a>'
        if png
        else ""
    )
    files = " ".join(_link(o, o.rsplit(".", 1)[-1]) for o in outputs)
    message = "; ".join(x for x in (row["error"], row["notes"]) if x)
    cells = [
        thumb,
        html.escape(row["path"]) + (" <small>(resumed)</small>" if row.get("resumed") else ""),
        f'<span class="badge">{row["status"]}</span>',
        f'<div class="msg">{html.escape(message)}</div>',
    ]
    numbers = [row[t] for t in ALL_COST_TERMS] + [
        row["clearance"],
        row["tolerance"],
        row["evaluations"],
        row["seconds"],
        row["seed"],
    ]
    return (
        f'<tr class="{row["status"]}">'
        + "".join(f"<td>{c}</td>" for c in cells)
        + "".join(f'<td class="n">{_number(v)}</td>' for v in numbers)
        + f"<td>{files}</td></tr>"
    )


def write_index(outdir: Path, rows: list[dict[str, Any]], record: dict[str, Any]) -> None:
    """index.html: failed rows first, then infeasible, then ok; by path within each."""
    rows = sorted(rows, key=lambda r: (ORDER[r["status"]], r["path"]))
    tally = ", ".join(f"{n} {status}" for status, n in counts(rows).items())
    head = [
        "preview",
        "design",
        "status",
        "message",
        *ALL_COST_TERMS,
        "clearance",
        "tolerance",
        "evaluations",
        "seconds",
        "seed",
        "files",
    ]
    body = "\n".join(_row_html(row) for row in rows)
    text = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>splinesynth batch: {html.escape(record["dir"])}</title>
<style>{STYLE}</style></head><body>
<h1>splinesynth batch</h1>
<p>{html.escape(record["dir"])}: {len(rows)} designs ({tally}){"" if record["complete"] else " &mdash; interrupted"};
{html.escape(record["executor"])}; formats {html.escape(", ".join(record["formats"]))};
splinesynth {html.escape(record["version"])}; {html.escape(record["finished"])}.
Seconds are the synthesis alone; <a href="{SUMMARY_CSV}">summary.csv</a>, <a href="{SUMMARY_JSON}">summary.json</a>.</p>
<table><thead><tr>{"".join(f"<th>{h}</th>" for h in head)}</tr></thead>
<tbody>
{body}
</tbody></table></body></html>
"""
    _write_text(outdir / INDEX_HTML, text)


def write_reports(outdir: Path, rows: list[dict[str, Any]], record: dict[str, Any]) -> None:
    write_summary(outdir, rows, record)
    write_index(outdir, rows, record)
