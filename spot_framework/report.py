"""``report.md`` with tables and PNG plots, built from finished results alone.

:func:`write_report` serves both ``spot-bench run`` (one run) and ``spot-bench report
OUT [OUT ...]`` (several runs merged: methods as rows, datasets and sequences as
columns, each method ranked per dataset and overall). Nothing is recomputed.
"""

from __future__ import annotations

import csv
import json
import math
import threading
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from spot_framework.errors import UsageError
from spot_framework.files import atomic_write, save_figure
from spot_framework.results import (
    is_scored,
    left_out,
    rankings_disagree,
    scoring_label,
    timing_label,
)
from spot_framework.scoring.families import metric_table


def load_run(out: Path) -> dict[str, Any]:
    """The ``results.json`` of a finished (or interrupted) run."""
    path = Path(out) / "results.json"
    if not path.is_file():
        raise UsageError(f"{out}: no results.json (is this a spot-bench run folder?)")
    try:
        document: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as error:
        raise UsageError(f"{path}:{error.lineno}: not valid JSON: {error.msg}") from None
    return document


def _check_versions(documents: list[dict[str, Any]], names: list[str]) -> None:
    """Runs scored by different scoring code cannot be merged (a usage error naming
    them); runs of different versions of the project can, with a warning."""
    import warnings

    def seen(key: str) -> dict[str, str]:
        return {
            name: str(document.get("meta", {}).get(key))
            for name, document in zip(names, documents, strict=True)
            if document.get("meta", {}).get(key) is not None
        }

    scoring = seen("scoring_version")
    if len(set(scoring.values())) > 1:
        listed = ", ".join(f"{name}: {value}" for name, value in scoring.items())
        raise UsageError(
            f"these runs were scored by different scoring versions ({listed}); their "
            "scores cannot be compared: run the older again"
        )
    versions = seen("version")
    if len(set(versions.values())) > 1:
        listed = ", ".join(f"{name}: {value}" for name, value in versions.items())
        warnings.warn(
            f"these runs come from different versions of spot-framework ({listed}); "
            "their scoring is the same, but their methods may not be",
            stacklevel=3,
        )


COUNTED = ("tp", "fp", "fn")
"""A cell's detection counts, from which its precision, recall and F1 follow."""


def consistent_cell(row: dict[str, Any], run: str) -> dict[str, Any]:
    """``row`` as its counts give it: counts that are not whole numbers are a usage
    error naming the cell's file and field; a precision, recall or F1 that its counts
    contradict (a hand-edited file) is recomputed from them, with a warning."""
    import warnings

    from spot_framework.scoring.detection import DetectionCounts

    where = f"{run}/cells/{row.get('key', '?')}.json"
    present = [k for k in COUNTED if k in row and row[k] is not None]
    if not present:
        return row
    for field in present:
        value = row[field]
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise UsageError(f"{where}: field {field!r} is {value!r}, not a count")
    if len(present) < len(COUNTED):
        return row
    counts = DetectionCounts(int(row["tp"]), int(row["fp"]), int(row["fn"]))
    derived = {"precision": counts.precision, "recall": counts.recall, "f1": counts.f1}
    wrong = [
        k
        for k, value in derived.items()
        if row.get(k) is not None
        and not (isinstance(row[k], int | float) and abs(float(row[k]) - value) <= 1e-9)
    ]
    if not wrong:
        return row
    warnings.warn(
        f"{where}: {', '.join(f'{k} {row[k]!r}' for k in wrong)} contradicts its counts "
        f"(tp {counts.tp}, fp {counts.fp}, fn {counts.fn}); recomputed from them",
        stacklevel=3,
    )
    return row | {k: derived[k] for k in wrong}


def merge_runs(
    documents: list[dict[str, Any]], sources: list[str] | None = None
) -> list[dict[str, Any]]:
    """Cells of several runs; a later run's cell replaces an earlier identical one (the
    same method, dataset, sequence and scoring), with a warning naming both runs.

    A cell written before cells recorded their MOT threshold takes its run's (the
    ``meta`` of its results.json), so that runs at two thresholds stay apart.
    """
    import warnings

    names = sources or [f"run {i + 1}" for i in range(len(documents))]
    _check_versions(documents, names)
    cells: dict[tuple[Any, ...], dict[str, Any]] = {}
    origin: dict[tuple[Any, ...], str] = {}
    for name, document in zip(names, documents, strict=True):
        meta = document.get("meta", {})
        for row in document.get("cells", []):
            row = consistent_cell(row, name)
            if row.get("mot_threshold") is None and meta.get("mot_threshold") is not None:
                row = row | {"mot_threshold": meta["mot_threshold"]}
            key = (row["method"], row["dataset"], row["sequence"], scoring_label(row))
            if key in cells:
                warnings.warn(
                    f"{row['method']} on {row['sequence']} ({row['dataset']}, "
                    f"{scoring_label(row)}) is in {origin[key]} and {name}: {name}'s is kept",
                    stacklevel=2,
                )
            cells[key] = row | {"_run": name} if sources else row
            origin[key] = name
    return list(cells.values())


def _mixed_datasets(cells: list[dict[str, Any]]) -> set[str]:
    """The datasets whose cells were scored in more than one way (merged runs)."""
    labels: dict[str, set[str]] = {}
    for cell in cells:
        labels.setdefault(cell["dataset"], set()).add(scoring_label(cell))
    return {dataset for dataset, seen in labels.items() if len(seen) > 1}


def _apart_by_scoring(rows: list[dict[str, Any]], mixed: set[str]) -> list[dict[str, Any]]:
    """On a dataset scored in more than one way, each row's dataset names its scoring,
    so that tables, ranks and plots compare only like with like."""
    return [
        row | {"dataset": f"{row['dataset']} [{scoring_label(row)}]"}
        if row["dataset"] in mixed
        else row
        for row in rows
    ]


def _fmt(value: Any, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def _cell(text: str) -> str:
    """A table cell's text: a '|' escaped and line breaks as spaces, so that a label
    (a method file's name, say) can neither split a row nor start a heading."""
    return " ".join(str(text).replace("|", "\\|").split())


def _markdown_table(headers: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(_cell(h) for h in headers) + " |"]
    lines += ["|" + " --- |" * len(headers)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def rank(aggregates: list[dict[str, Any]]) -> dict[str, dict[str, int]]:
    """Rank of each method per dataset by F1 (1 = best) and overall by mean rank
    (methods with equal mean ranks share the place); a dataset line without a score
    (no ground truth, or every cell failed) has no rank."""
    by_dataset: dict[str, list[dict[str, Any]]] = {}
    for row in aggregates:
        if row.get("f1") is not None:
            by_dataset.setdefault(row["dataset"], []).append(row)
    ranks: dict[str, dict[str, int]] = {}
    for dataset, rows in by_dataset.items():
        ordered = sorted(rows, key=lambda r: -r["f1"])
        for position, row in enumerate(ordered, start=1):
            ranks.setdefault(row["method"], {})[dataset] = position
    means = {m: sum(r.values()) / len(r) for m, r in ranks.items()}
    for method, mean in means.items():  # equal mean ranks share a place (1, 1, 3)
        ranks[method]["overall"] = 1 + sum(other < mean for other in means.values())
    return ranks


def preload_plotting() -> threading.Thread:
    """Import matplotlib in a background thread, while the cells run elsewhere.

    With a process pool or a cluster the command's own process only waits for
    results; the import (about 0.5 s) then overlaps the cells instead of delaying
    the report after them.
    """

    def load() -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot  # noqa: F401

    thread = threading.Thread(target=load, name="preload-matplotlib", daemon=True)
    thread.start()
    return thread


def _told_apart(dataset: str, sequence: str) -> str:
    """A sequence's label where another column shows a sequence of the same name: with
    its scoring (a merged report's bracket), or else its dataset."""
    head, bracket, scoring = dataset.rpartition(" [")
    return f"{sequence} [{scoring}" if bracket else f"{sequence} ({dataset})"


def _plots(out: Path, cells: list[dict[str, Any]]) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ran = [c for c in cells if c["status"] == "ok"]
    ok = [c for c in ran if is_scored(c)]
    if not ran:
        return []
    out.mkdir(parents=True, exist_ok=True)
    names = []
    if ok:
        names += _score_plots(out, ok, plt)
    figure, axis = plt.subplots(figsize=(6, 3.5))
    methods = sorted({c["method"] for c in ran})
    fps = []
    for method in methods:
        frames = sum(c["frames"] for c in ran if c["method"] == method)
        busy = sum(c["frames"] / c["fps"] for c in ran if c["method"] == method and c["fps"])
        fps.append(frames / busy if busy else 0.0)
    axis.bar(methods, fps)
    axis.set_ylabel("frames per second")
    conditions = sorted({timing_label(c.get("timing")) for c in ran})
    under = conditions[0] if len(conditions) == 1 else "mixed conditions: not comparable"
    axis.set_title(f"speed, the stages' time only ({under})", fontsize=9)
    figure.subplots_adjust(left=0.13, right=0.97, bottom=0.12, top=0.9)  # tight_layout's cost
    save_figure(figure, out / "fps.png", dpi=110)
    plt.close(figure)
    names.append("fps.png")
    return names


def _score_plots(out: Path, ok: list[dict[str, Any]], plt: Any) -> list[str]:
    """F1 per method and sequence, and precision against recall, of scored cells."""
    methods = sorted({c["method"] for c in ok})
    columns = sorted({(c["dataset"], c["sequence"]) for c in ok})
    names = []
    figure, axis = plt.subplots(figsize=(max(6, 1.2 * len(columns) * len(methods) / 2), 4))
    width = 0.8 / len(methods)
    for i, method in enumerate(methods):
        values = [
            next(
                (
                    c["f1"]
                    for c in ok
                    if c["method"] == method and (c["dataset"], c["sequence"]) == col
                ),
                None,
            )
            for col in columns
        ]
        where = [j + i * width for j in range(len(columns))]
        shown = [math.nan if v is None else v for v in values]
        axis.bar(where, shown, width, label=method)
        for x, value in zip(where, values, strict=True):
            if value is None:  # not run there: said so, not drawn as an F1 of 0
                axis.text(x, 0.01, "n/a", ha="center", va="bottom", fontsize=7, rotation=90)
    # every slot in view, also a last one with no bar (NaN bars do not widen the axis)
    axis.set_xlim(-width, len(columns) - 1 + len(methods) * width)
    axis.set_xticks([j + 0.4 - width / 2 for j in range(len(columns))])
    sequences = [s for _, s in columns]
    axis.set_xticklabels(
        [s if sequences.count(s) == 1 else _told_apart(d, s) for d, s in columns],
        rotation=20,
        ha="right",
    )
    axis.set_ylabel("F1")
    axis.set_ylim(0, 1)
    axis.set_title("F1 per method and sequence")
    axis.legend(fontsize=8)
    figure.subplots_adjust(left=0.09, right=0.98, bottom=0.28, top=0.92)  # the labels slant
    save_figure(figure, out / "f1.png", dpi=110)
    plt.close(figure)
    names.append("f1.png")

    _precision_recall(out / "precision_recall.png", ok, plt)
    names.append("precision_recall.png")
    return names


def _precision_recall(path: Path, ok: list[dict[str, Any]], plt: Any) -> None:
    """Precision against recall: a point per method and dataset (the counts pooled, as
    the dataset lines), a colour per method, a marker per dataset (and scoring), each
    point named; grey iso-F1 curves behind them."""
    from spot_framework.scoring.detection import DetectionCounts

    figure, axis = plt.subplots(figsize=(6.2, 5.4))
    recall = [r / 200 for r in range(1, 201)]
    for level in (0.2, 0.4, 0.6, 0.8, 0.9):
        shown = [(r, level * r / (2 * r - level)) for r in recall if 2 * r > level]
        xs, ys = zip(*[(r, p) for r, p in shown if p <= 1], strict=True)
        axis.plot(xs, ys, color="0.85", linewidth=0.8, zorder=0)
        axis.annotate(
            f"F1 {level}", (xs[-1], ys[-1]), fontsize=7, color="0.55", ha="right", va="bottom"
        )
    methods = sorted({c["method"] for c in ok})
    datasets = sorted({c["dataset"] for c in ok})
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    markers = "osD^vP*Xhp"
    for i, method in enumerate(methods):
        for j, dataset in enumerate(datasets):
            mine = [c for c in ok if c["method"] == method and c["dataset"] == dataset]
            if not mine:
                continue
            counts = DetectionCounts(
                sum(c["tp"] for c in mine), sum(c["fp"] for c in mine), sum(c["fn"] for c in mine)
            )
            axis.scatter(
                counts.recall,
                counts.precision,
                color=colours[i % len(colours)],
                marker=markers[j % len(markers)],
                s=46,
                label=method if j == 0 else None,
                zorder=3,
            )
            axis.annotate(
                method,
                (counts.recall, counts.precision),
                xytext=(4, 3),
                textcoords="offset points",
                fontsize=7,
            )
    if len(datasets) > 1:  # the markers' key: which dataset each shape is
        for j, dataset in enumerate(datasets):
            axis.scatter([], [], color="0.3", marker=markers[j % len(markers)], label=dataset)
    axis.set_xlabel("recall")
    axis.set_ylabel("precision")
    axis.set_xlim(0, 1.02)
    axis.set_ylim(0, 1.02)
    axis.set_title("precision against recall (a point per method and dataset)")
    # a fixed place and margins: "best" and tight_layout doubled the cost of every report
    axis.legend(fontsize=7, loc="lower left", framealpha=0.8)
    figure.subplots_adjust(left=0.11, right=0.97, bottom=0.1, top=0.93)
    save_figure(figure, path, dpi=110)
    plt.close(figure)


def _published() -> str:
    folder = resources.files("spot_framework") / "data" / "reference"
    text = (folder / "published_viso_prf1.csv").read_text(encoding="utf-8")
    notes = [line.lstrip("# ") for line in text.splitlines() if line.startswith("#")]
    rows = list(csv.DictReader(line for line in text.splitlines() if not line.startswith("#")))
    methods = sorted({r["method"] for r in rows})
    table = []
    for method in methods:
        mine = [r for r in rows if r["method"] == method]
        f1 = [float(r["f1"]) for r in mine]
        table.append([method, str(len(mine)), f"{sum(f1) / len(f1):.2f}"])
    return "\n".join(
        [
            "## Published VISO figures (for comparison)",
            "",
            *notes,
            "",
            _markdown_table(["method", "videos", "mean F1"], table),
            "",
            "Our figures above use the protocol stated in their heading; the published Spot "
            "row used the thesis final objective, the other published rows Yin et al.'s own "
            "protocol, so only like-for-like rows compare directly.",
        ]
    )


def _object_sizes(cells: list[dict[str, Any]]) -> list[str]:
    """The object sizes the methods' ``[scale]`` values followed, per sequence, and
    where each came from (given, a kind's default, ...): empty when none was."""
    sizes: dict[tuple[str, str], tuple[Any, Any]] = {}
    for cell in cells:
        scaled = cell.get("scaled")
        if isinstance(scaled, dict) and scaled.get("object_size") is not None:
            key = (str(cell["dataset"]), str(cell["sequence"]))
            sizes[key] = (scaled["object_size"], scaled.get("source", "declared"))
    if not sizes:
        return []
    rows = [[d, q, f"{float(v):g}", str(src)] for (d, q), (v, src) in sorted(sizes.items())]
    return [
        "## Object sizes the methods' [scale] values followed",
        "",
        _markdown_table(["dataset", "sequence", "object size, px", "from"], rows),
        "",
    ]


def write_report(
    out: Path,
    cells: Sequence[Mapping[str, Any]],
    aggregates: Sequence[Mapping[str, Any]],
    *,
    title: str = "spot-bench results",
    sources: list[str] | None = None,
) -> Path:
    """Write ``out/report.md`` and its plots from rows of results (typed rows or
    their JSON objects); returns the report's path."""
    out.mkdir(parents=True, exist_ok=True)
    return _write_report(
        out, [dict(c) for c in cells], [dict(a) for a in aggregates], title, sources
    )


def _write_report(
    out: Path,
    cells: list[dict[str, Any]],
    aggregates: list[dict[str, Any]],
    title: str,
    sources: list[str] | None,
) -> Path:
    labels = {scoring_label(c) for c in cells}
    mixed = _mixed_datasets(cells)
    cells = _apart_by_scoring(cells, mixed)
    aggregates = _apart_by_scoring(aggregates, mixed)
    lines = [f"# {title}", ""]
    if sources:
        lines += ["Merged from: " + ", ".join(f"`{s}`" for s in sources), ""]
    lines += [
        f"Scoring: {'; '.join(sorted(labels))} (the detection protocol, its size limit, "
        "and the IoU a MOT match needs; see docs/evaluation.md). MOTA, IDF1 and HOTA as "
        "TrackEval defines them; a dataset line sums their counts over its sequences "
        "before dividing, as TrackEval's COMBINED row.",
        "",
    ]
    if mixed:
        lines += [
            f"{', '.join(sorted(mixed))}: scored in more than one way by the merged runs. "
            "Each such column names its scoring, and methods are ranked only against "
            "methods scored the same way.",
            "",
        ]
    disagreements = rankings_disagree(aggregates)
    if disagreements:
        lines += [
            "**F1 and HOTA disagree** on the best method (F1 counts detections under the "
            "protocol above; HOTA also weighs how well boxes overlap the objects and how "
            "long identities hold): " + "; ".join(disagreements) + ".",
            "",
        ]
    ranks = rank(aggregates)
    timings = sorted({timing_label(c.get("timing")) for c in cells if c["status"] == "ok"})
    if len(timings) > 1:
        lines += [
            "**fps measured under different conditions** (not comparable across them; "
            "a dataset line mixing them has no fps): "
            + "; ".join(f"[{chr(65 + i)}] {t}" for i, t in enumerate(timings))
            + ". Each fps below is marked with its conditions.",
            "",
        ]
    marks = {t: f" [{chr(65 + i)}]" for i, t in enumerate(timings)} if len(timings) > 1 else {}

    def shown(row: dict[str, Any], key: str, timing: str | None) -> str:
        if key != "fps" or row.get(key) is None:
            return _fmt(row.get(key))
        return _fmt(row[key]) + marks.get(timing or "", "")

    unscored = left_out(cells)
    if unscored:
        lines += [
            "Cells without a score (shown as -, not ranked, left out of the dataset "
            "lines): " + ", ".join(f"{n} {why}" for why, n in sorted(unscored.items())) + ".",
            "",
        ]
    datasets = sorted({a["dataset"] for a in aggregates})
    notes = [line for line in lines[1:] if line]  # the paragraphs above the tables
    lines += ["## Methods by dataset", ""]
    headers = ["method", *[f"{d} F1 (rank)" for d in datasets], "overall rank"]
    rows = []
    methods = sorted({a["method"] for a in aggregates})
    for method in sorted(methods, key=lambda m: ranks.get(m, {}).get("overall", math.inf)):
        row = [method]
        for dataset in datasets:
            match = next(
                (a for a in aggregates if a["method"] == method and a["dataset"] == dataset), None
            )
            place = ranks.get(method, {}).get(dataset, "-")
            row.append("-" if match is None else f"{_fmt(match['f1'])} ({place})")
        row.append(str(ranks.get(method, {}).get("overall", "-")))
        rows.append(row)
    lines += [_markdown_table(headers, rows), ""]
    lines += ["## Aggregates (detection counts pooled; MOTA, IDF1, HOTA combined)", ""]
    table = metric_table()
    keys = [m.name for m in table.present("aggregates", aggregates)]
    lines += [
        _markdown_table(
            ["method", "dataset", *keys, "status"],
            [
                [
                    a["method"],
                    a["dataset"],
                    *(shown(a, k, a.get("timing")) for k in keys),
                    a["status"],
                ]
                for a in aggregates
            ],
        ),
        "",
    ]
    lines += ["## Every cell", ""]
    keys = ["frames", *(m.name for m in table.present("cells", cells))]
    lines += [
        _markdown_table(
            ["method", "dataset", "sequence", *keys, "status"],
            [
                [
                    c["method"],
                    c["dataset"],
                    c["sequence"],
                    *(shown(c, k, timing_label(c.get("timing"))) for k in keys),
                    c["status"],
                ]
                for c in cells
            ],
        ),
        "",
    ]
    lines += _object_sizes(cells)
    failed = [c for c in cells if c["status"] != "ok"]
    if failed:
        lines += ["## Failed cells", ""]
        lines += [f"- {c['method']} on {c['sequence']}: {c.get('error')}" for c in failed]
        lines += [""]
    plots = _plots(out / "plots", cells)
    if plots:
        lines += ["## Plots", ""] + [f"![{p}](plots/{p})" for p in plots] + [""]
    if any(d.startswith("viso:") for d in datasets):
        lines += [_published(), ""]
    path = out / "report.md"
    atomic_write(path, "\n".join(lines))
    from spot_framework.report_html import write_html

    write_html(
        out,
        title=title,
        notes=[n.replace("**", "").replace("`", "") for n in notes],
        aggregates=aggregates,
        aggregate_keys=[m.name for m in table.present("aggregates", aggregates)],
        cells=cells,
        cell_keys=["frames", *(m.name for m in table.present("cells", cells))],
        plots=plots,
    )
    return path
