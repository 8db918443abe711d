"""``report.html``: the report to look at, one self-contained file beside report.md.

The same tables as report.md (the dataset lines and every cell), sortable by clicking
a column's header; the plots and each cell's strip of marked frames (``strips``)
embedded as data, so that the file can be mailed or attached alone; per cell, links
to its preview video and MCAP recording where the run wrote them (relative to the
report, so they work where the run folder is opened). No script or style is fetched
from anywhere.
"""

from __future__ import annotations

import base64
import html
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from spot_framework.files import atomic_write

STRIPS_EMBEDDED = 200
"""Cells whose strip is embedded; past them a report links to the strip's file."""

_SORTER = """
document.querySelectorAll("table.sortable th").forEach(function (th, column) {
  th.addEventListener("click", function () {
    var table = th.closest("table"), body = table.tBodies[0];
    var rows = Array.prototype.slice.call(body.rows);
    var down = th.getAttribute("data-order") !== "down";
    table.querySelectorAll("th").forEach(function (h) { h.removeAttribute("data-order"); });
    th.setAttribute("data-order", down ? "down" : "up");
    function key(row) {
      var text = row.cells[column].getAttribute("data-value") || row.cells[column].textContent;
      var number = parseFloat(text);
      return isNaN(number) ? text : number;
    }
    rows.sort(function (a, b) {
      var x = key(a), y = key(b);
      if (x === y) { return 0; }
      var less = (typeof x === typeof y) ? x < y : typeof x === "number";
      return (less ? -1 : 1) * (down ? -1 : 1);
    });
    rows.forEach(function (row) { body.appendChild(row); });
  });
});
"""

_STYLE = """
body { font: 14px/1.45 system-ui, sans-serif; margin: 2em auto; max-width: 1200px; }
table { border-collapse: collapse; margin: 1em 0; font-size: 13px; }
th, td { border: 1px solid #ccc; padding: 3px 7px; text-align: right; }
th { background: #f2f2f2; cursor: pointer; user-select: none; }
th[data-order=down]::after { content: " \\25BC"; } th[data-order=up]::after { content: " \\25B2"; }
td:nth-child(-n+3), th:nth-child(-n+3) { text-align: left; }
.strip img { max-width: 100%; } .key span { padding: 0 .6em; font-weight: 600; }
.note { background: #fff6d8; padding: .6em .9em; border-left: 4px solid #e0b000; }
"""

KEY = (
    '<p class="key">Strips: <span style="color:#3cdc3c">ground truth</span>'
    '<span style="color:#2896ff">true positive</span>'
    '<span style="color:#ff2828">false positive</span>'
    '<span style="color:#ff3cff">missed</span></p>'
)


def write_html(
    out: Path,
    *,
    title: str,
    notes: Sequence[str],
    aggregates: Sequence[dict[str, Any]],
    aggregate_keys: Sequence[str],
    cells: Sequence[dict[str, Any]],
    cell_keys: Sequence[str],
    plots: Sequence[str],
) -> Path:
    """Write ``out/report.html``; ``notes`` are the report's paragraphs above its tables
    (plain text). A cell may name the run folder it came from (``_run``, a merge's)."""
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        *(f'<p class="note">{html.escape(note)}</p>' for note in notes),
        "<h2>Dataset lines</h2>",
        _table(["method", "dataset", *aggregate_keys, "status"], aggregates, aggregate_keys),
        "<h2>Every cell</h2>",
        _cell_table(out, cells, cell_keys),
    ]
    if plots:
        parts.append("<h2>Plots</h2>")
        for name in plots:
            parts.append(_image(out / "plots" / name, name, embed=True))
    strips = [(cell, _strip_path(out, cell)) for cell in cells]
    shown = [(cell, path) for cell, path in strips if path is not None and path.is_file()]
    if shown:
        parts += ["<h2>Frames, as scored</h2>", KEY]
        for index, (cell, path) in enumerate(shown):
            caption = f"{cell['method']} on {cell['sequence']} ({cell['dataset']})"
            parts.append(f'<div class="strip"><h3>{html.escape(caption)}</h3>')
            parts.append(_image(path, caption, embed=index < STRIPS_EMBEDDED, base=out))
            parts.append("</div>")
    parts += [f"<script>{_SORTER}</script>", "</body></html>"]
    path = out / "report.html"
    atomic_write(path, "\n".join(parts) + "\n")
    return path


def _value(row: dict[str, Any], key: str) -> tuple[str, str]:
    """A cell's text, and the value it sorts by."""
    value = row.get(key)
    if value is None:
        return "-", ""
    if isinstance(value, float):
        return f"{value:.3f}", repr(value)
    return str(value), str(value)


def _table(headers: list[str], rows: Sequence[dict[str, Any]], keys: Sequence[str]) -> str:
    lines = ['<table class="sortable"><thead><tr>']
    lines += [f"<th>{html.escape(h)}</th>" for h in headers]
    lines.append("</tr></thead><tbody>")
    for row in rows:
        cells = [html.escape(str(row.get("method", ""))), html.escape(str(row.get("dataset", "")))]
        lines.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells))
        for key in keys:
            text, order = _value(row, key)
            lines.append(f'<td data-value="{html.escape(order)}">{html.escape(text)}</td>')
        lines.append(f"<td>{html.escape(str(row.get('status', '')))}</td></tr>")
    lines.append("</tbody></table>")
    return "".join(lines)


def _cell_table(out: Path, cells: Sequence[dict[str, Any]], keys: Sequence[str]) -> str:
    headers = ["method", "dataset", "sequence", *keys, "status", "files"]
    lines = ['<table class="sortable"><thead><tr>']
    lines += [f"<th>{html.escape(h)}</th>" for h in headers]
    lines.append("</tr></thead><tbody>")
    for cell in cells:
        names = (cell["method"], cell["dataset"], cell["sequence"])
        lines.append("<tr>" + "".join(f"<td>{html.escape(str(n))}</td>" for n in names))
        for key in keys:
            text, order = _value(cell, key)
            lines.append(f'<td data-value="{html.escape(order)}">{html.escape(text)}</td>')
        links = []
        for kind, name in (("preview", "video"), ("record", "MCAP")):
            target = _output_path(out, cell, kind)
            if target is not None and target.is_file():
                href = html.escape(_relative(target, out))
                links.append(f'<a href="{href}">{name}</a>')
        lines.append(f"<td>{html.escape(str(cell.get('status', '')))}</td>")
        lines.append(f"<td>{' '.join(links) or '-'}</td></tr>")
    lines.append("</tbody></table>")
    return "".join(lines)


def _run_folder(out: Path, cell: dict[str, Any]) -> Path:
    return Path(cell["_run"]) if cell.get("_run") else out


def _output_path(out: Path, cell: dict[str, Any], kind: str) -> Path | None:
    """A cell's file of one kind (``preview``, ``record``, ``strips``), from its tracks
    file's place: ``tracks/METHOD/DATASET/SEQ.txt`` -> ``KIND/METHOD/DATASET/SEQ.ext``."""
    tracks = cell.get("tracks")
    if not tracks:
        return None
    relative = Path(str(tracks))
    if not relative.parts or relative.parts[0] != "tracks":
        return None
    suffix = {"preview": ".mp4", "record": ".mcap", "strips": ".jpg"}[kind]
    inner = Path(*relative.parts[1:]).with_suffix(suffix)
    return _run_folder(out, cell) / kind / inner


def _strip_path(out: Path, cell: dict[str, Any]) -> Path | None:
    return _output_path(out, cell, "strips")


def _relative(path: Path, base: Path) -> str:
    return Path(os.path.relpath(path.resolve(), base.resolve())).as_posix()


def _image(path: Path, alt: str, *, embed: bool, base: Path | None = None) -> str:
    if embed:
        kind = "png" if path.suffix == ".png" else "jpeg"
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        return f'<img alt="{html.escape(alt)}" src="data:image/{kind};base64,{data}">'
    href = html.escape(_relative(path, base or path.parent))
    return f'<p><a href="{href}">{html.escape(alt)}: the strip</a></p>'


def sortable_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A sortable table of plain values: floats shown at three decimals and sorted by
    value, ``None`` as ``-``, anything else as its text."""
    lines = ['<table class="sortable"><thead><tr>']
    lines += [f"<th>{html.escape(h)}</th>" for h in headers]
    lines.append("</tr></thead><tbody>")
    for row in rows:
        cells = []
        for value in row:
            text, order = _value({"v": value}, "v")
            cells.append(f'<td data-value="{html.escape(order)}">{html.escape(text)}</td>')
        lines.append("<tr>" + "".join(cells) + "</tr>")
    lines.append("</tbody></table>")
    return "".join(lines)


def write_page(path: Path, *, title: str, body: Sequence[str]) -> Path:
    """A self-contained page at ``path``: ``body`` (HTML fragments) with the reports'
    style and table sorter."""
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        *body,
        f"<script>{_SORTER}</script>",
        "</body></html>",
    ]
    atomic_write(path, "\n".join(parts) + "\n")
    return path


def embedded_image(path: Path, alt: str) -> str:
    """``path`` (PNG or JPEG) as an ``<img>`` holding its data."""
    return _image(path, alt, embed=True)
