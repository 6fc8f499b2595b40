"""The batch's reports in OUTDIR: ``summary.json`` (rows + run record; what ``--resume`` reads),
``summary.csv`` (the same rows for a spreadsheet) and ``index.html`` (a table with thumbnails
that a browser opens offline: no external assets, relative links, failed rows first)."""

from __future__ import annotations

import csv
import html
import io
import json
import re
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
table{border-collapse:collapse;width:100%;max-width:100%}
td,th{border-bottom:1px solid #ddd;padding:4px 6px;vertical-align:top;overflow-wrap:anywhere}
th{background:#f4f4f4;text-align:left;white-space:nowrap}
td.n{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
td.n small,td.cost small{display:block;color:#555;font-size:12px}
td.cost{min-width:9em;max-width:16em}td.design{max-width:18em}td.files{max-width:8em}td.status{white-space:nowrap}
.failed{background:#fde8e8}.infeasible{background:#fff4de}.ok{background:#fff}
.badge{font-weight:600}.failed .badge{color:#b00020}.infeasible .badge{color:#a15c00}.ok .badge{color:#1b7a3a}
.thumb img{width:120px;border:1px solid #ccc;background:#fff;cursor:zoom-in;display:block}
.msg{max-width:22em}
.zoom{display:none;position:fixed;inset:0;background:rgba(0,0,0,.82);z-index:10;cursor:zoom-out;
align-items:center;justify-content:center;flex-direction:column;color:#fff;text-decoration:none}
.zoom:target{display:flex}.zoom img{max-width:94vw;max-height:88vh;background:#fff;box-shadow:0 0 24px #000}
.zoom span{margin-top:.5em}"""

ORDER = {"failed": 0, "infeasible": 1, "ok": 2}


def _number(value: Any, digits: int = 5) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{0.0 if value == 0 else value:.{digits}g}"  # no negative zero
    return str(value)


def _breakable(path: str) -> str:
    """A path, escaped, that may break after each ``/`` and ``_`` (a long name wraps where it reads well)."""
    return re.sub(r"([/_])", r"\1<wbr>", html.escape(path))


def _link(rel: str, text: str) -> str:
    return f'<a href="{quote(rel)}">{html.escape(text)}</a>'


def _thumbnail(row: dict[str, Any], index: int) -> tuple[str, str]:
    """The preview cell (a small image that links to its enlarged view) and the enlarged view: a
    full-window overlay shown by the CSS ``:target`` rule, closed by a click (no script)."""
    png = next((o for o in row["outputs"] if o.lower().endswith(".png")), None)
    if png is None:
        return "", ""
    name, src = html.escape(row["path"]), quote(png)
    cell = f'<a href="#preview-{index}"><img src="{src}" alt="preview of {name}" loading="lazy"></a>'
    zoom = (
        f'<a class="zoom" id="preview-{index}" href="#_" title="close">'
        f'<img src="{src}" alt="preview of {name}, enlarged" loading="lazy"><span>{name} (click to close)</span></a>'
    )
    return cell, zoom


def _cost_cell(row: dict[str, Any]) -> str:
    """The total, and under it each cost term the design has (empty ones left out)."""
    terms = [f"{t} {_number(row[t])}" for t in ALL_COST_TERMS[1:] if row[t] is not None]
    total = _number(row["total"])
    return f"<b>{total}</b>" + (f"<small>{html.escape(' · '.join(terms))}</small>" if terms else "")


def _row_html(row: dict[str, Any], index: int = 0) -> tuple[str, str]:
    """The table row of a design and its enlarged preview (empty without a PNG)."""
    thumb, zoom = _thumbnail(row, index)
    files = " ".join(_link(o, o.rsplit(".", 1)[-1]) for o in row["outputs"])
    message = "; ".join(x for x in (row["error"], row["notes"]) if x)
    clearance = _number(row["clearance"]) + (
        f"<small>t = {_number(row['tolerance'])}</small>" if row["tolerance"] is not None else ""
    )
    run = _number(row["seconds"]) + "".join(
        f"<small>{label} {_number(row[key])}</small>"
        for key, label in (("evaluations", "evals"), ("seed", "seed"))
        if row[key] is not None
    )
    cells = [
        ("thumb", thumb),
        ("design", _breakable(row["path"]) + (" <small>(resumed)</small>" if row.get("resumed") else "")),
        ("status", f'<span class="badge">{row["status"]}</span>'),
        ("", f'<div class="msg">{html.escape(message)}</div>'),
        ("cost", _cost_cell(row)),
        ("n", clearance),
        ("n", run),
        ("files", files),
    ]
    tds = "".join(f'<td class="{k}">{c}</td>' if k else f"<td>{c}</td>" for k, c in cells)
    return f'<tr class="{row["status"]}">{tds}</tr>', zoom


HEAD = ("preview", "design", "status", "message", "cost", "clearance", "seconds", "files")


def write_index(outdir: Path, rows: list[dict[str, Any]], record: dict[str, Any]) -> None:
    """index.html: failed rows first, then infeasible, then ok; by path within each. The table
    fits a 1400-pixel window: the cost terms stack under the total, the tolerance under the
    clearance, evaluations and seed under the seconds, long names and messages wrap; a click on a
    thumbnail shows the preview across the window (CSS only, offline)."""
    rows = sorted(rows, key=lambda r: (ORDER[r["status"]], r["path"]))
    tally = ", ".join(f"{n} {status}" for status, n in counts(rows).items())
    rendered = [_row_html(row, i) for i, row in enumerate(rows)]
    body = "\n".join(tr for tr, _ in rendered)
    zooms = "\n".join(zoom for _, zoom in rendered if zoom)
    text = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><meta name="viewport" content="width=device-width">
<title>splinesynth batch: {html.escape(record["dir"])}</title>
<style>{STYLE}</style></head><body>
<h1>splinesynth batch</h1>
<p>{html.escape(record["dir"])}: {len(rows)} designs ({tally}){"" if record["complete"] else " &mdash; interrupted"};
{html.escape(record["executor"])}; formats {html.escape(", ".join(record["formats"]))};
splinesynth {html.escape(record["version"])}; {html.escape(record["finished"])}.
Seconds are the synthesis alone; the cost terms sit under each total, the tolerance t under each clearance;
<a href="{SUMMARY_CSV}">summary.csv</a> and <a href="{SUMMARY_JSON}">summary.json</a> have every column.
Click a preview to enlarge it.</p>
<table><thead><tr>{"".join(f"<th>{h}</th>" for h in HEAD)}</tr></thead>
<tbody>
{body}
</tbody></table>
{zooms}
</body></html>
"""
    _write_text(outdir / INDEX_HTML, text)


def write_reports(outdir: Path, rows: list[dict[str, Any]], record: dict[str, Any]) -> None:
    write_summary(outdir, rows, record)
    write_index(outdir, rows, record)
