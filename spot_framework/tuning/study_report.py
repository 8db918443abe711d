"""A study's outputs, apart from running it: ``study.json``, ``study.csv``, the report
and its figures, written from the study document alone (``spot-bench report`` rebuilds
them without recomputing anything)."""

from __future__ import annotations

import csv
import html
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from spot_framework import strict_json
from spot_framework.errors import UsageError
from spot_framework.files import atomic_open, atomic_write, save_figure
from spot_framework.specs import dataset_kind
from spot_framework.tuning.study_lines import row_columns
from spot_framework.tuning.uncertainty import SUPPORTED


def write_study(out: Path, study: Mapping[str, Any]) -> None:
    """``study.json``, ``study.csv``, ``report.md``, ``report.html``, ``study.png``,
    ``fronts.png`` and one ``sweep-KEY.png`` per swept option."""
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "study.json", strict_json.dumps(study, indent=2))
    with atomic_open(out / "study.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=row_columns(), extrasaction="ignore")
        writer.writeheader()
        for row in study["rows"]:
            writer.writerow(
                {
                    k: json.dumps(v, sort_keys=True) if isinstance(v, dict) else v
                    for k, v in row.items()
                }
            )
    _plot_study(out / "study.png", study)
    _plot_cost(out / "cost.png", study)
    for key in sweep_keys(study):
        _plot_sweep(out / sweep_figure(key), study, key)
    fronts = _plot_fronts(out / "fronts.png", study, out)
    atomic_write(out / "report.md", study_report(study, fronts=fronts))
    study_html(out, study, fronts=fronts)


def _group_html(study: Mapping[str, Any]) -> list[str]:
    from spot_framework.report_html import sortable_table

    found = study.get("groups")
    if not found:
        return []
    groups = ", ".join(f"{name}: {spec}" for name, spec in study["meta"]["groups"])
    return [
        "<h2>Held out across groups</h2>",
        f'<p class="note">Groups: {html.escape(groups)}. Each group scored with the '
        "configuration chosen on the other groups; its own ground truth entered no "
        "choice.</p>",
        sortable_table(
            [
                "method",
                "reported on",
                "chosen on",
                "sequences",
                "held-out F1",
                "95 % interval",
                "F1 where chosen",
                "found by",
            ],
            [
                [
                    g["method"],
                    g["group"],
                    ", ".join(g["chosen_on"]),
                    g["sequences"],
                    g["heldout_f1"],
                    _interval(g.get("heldout_f1_interval")),
                    g["chosen_on_f1"],
                    g["found_by"],
                ]
                for g in found
            ],
        ),
        *_comparison_html(study.get("group_comparisons") or []),
    ]


def _comparison_html(found: list[Mapping[str, Any]]) -> list[str]:
    from spot_framework.report_html import sortable_table

    if not found:
        return []
    return [
        "<h2>Which rankings the data support</h2>",
        '<p class="note">Each method against the next one down by held-out F1: the share '
        "of 10,000 paired bootstrap resamples of the sequences in which it is above "
        f"(supported at {SUPPORTED:.0%} or more).</p>",
        sortable_table(
            ["dataset", "method", "over", "sequences", "share of resamples", "ranking"],
            [
                [
                    c["dataset"],
                    c["method"],
                    c["over"],
                    c["sequences"],
                    c["share"],
                    "supported" if c["supported"] else "cannot be told apart",
                ]
                for c in found
            ],
        ),
    ]


def study_html(out: Path, study: Mapping[str, Any], *, fronts: bool = False) -> Path:
    """``report.html``: report.md's tables, sortable, and its figures embedded (one file
    that stands alone)."""
    from spot_framework.report_html import embedded_image, sortable_table, write_page

    meta = study["meta"]
    figures = [out / "study.png", out / "cost.png", *((out / "fronts.png",) if fronts else ())]
    body = [
        f'<p class="note">Methods: {html.escape(", ".join(meta["methods"]))}. Datasets: '
        f"{html.escape(', '.join(meta['datasets']))}. Budget: {meta['budget']} samples per "
        f"sequence ({html.escape(str(meta['strategy']))}), seed {meta['seed']}, protocol "
        f"{html.escape(str(meta['protocol']))}. Held-out F1 is the headline: each sequence "
        "scored with the configuration chosen on the dataset's other sequences; tuned F1 "
        "chose on the sequence's own ground truth (an upper bound)."
        + (f" {html.escape(note)}" if (note := _tune_note(meta)) else "")
        + "</p>",
        "<h2>By dataset</h2>",
        sortable_table(
            [
                "method",
                "dataset",
                "sequences",
                "F1 at defaults",
                "held-out F1",
                "95 % interval",
                "tuned F1",
                "mAP",
                "HOTA at defaults",
                "held-out HOTA",
                "tuned HOTA",
            ],  # fmt: skip
            [
                [
                    d["method"],
                    d["dataset"],
                    d["sequences"],
                    d["default_f1"],
                    d["heldout_f1"],
                    _interval(d.get("heldout_f1_interval")),
                    d["best_f1"],
                    d["map"],
                    d.get("default_hota"),
                    d.get("heldout_hota"),
                    d.get("best_hota"),
                ]  # fmt: skip
                for d in study["datasets"]
            ],
        ),
        *_comparison_html(study.get("comparisons") or []),
        *_group_html(study),
        *(embedded_image(path, path.stem) for path in figures if path.is_file()),
        "<h2>By sequence</h2>",
        sortable_table(
            [
                "method",
                "dataset",
                "sequence",
                "F1 at defaults",
                "held-out F1",
                "chosen on",
                "tuned F1",
                "AP",
                "HOTA at defaults",
                "held-out HOTA",
                "tuned HOTA",
                "tuned configuration",
            ],  # fmt: skip
            [
                [
                    r["method"],
                    r["dataset"],
                    r["sequence"],
                    r["default_f1"],
                    r["heldout_f1"],
                    r["heldout_from"] or "-",
                    r["best_f1"],
                    r["ap"],
                    r.get("default_hota"),
                    r.get("heldout_hota"),
                    r.get("best_hota"),
                    _configuration(r),
                ]  # fmt: skip
                for r in study["rows"]
            ],
        ),
    ]
    if meta["sweeps"]:
        body += [
            "<h2>Sweeps</h2>",
            sortable_table(
                ["method", "option", "value", "F1 at defaults", "held-out F1", "tuned F1"],
                [
                    [
                        d["method"],
                        d["sweep_key"],
                        d["sweep_value"],
                        d["default_f1"],
                        d["heldout_f1"],
                        d["best_f1"],
                    ]  # fmt: skip
                    for d in study["datasets"]
                ],
            ),
            *(
                embedded_image(out / sweep_figure(key), f"against {key}")
                for key in sweep_keys(study)
                if (out / sweep_figure(key)).is_file()
            ),
        ]
    return write_page(out / "report.html", title="spot-bench study", body=body)


def sweep_keys(study: Mapping[str, Any]) -> list[str]:
    """The options swept, in the order of the dataset lines."""
    return list(dict.fromkeys(d["sweep_key"] for d in study["datasets"] if d["sweep_key"]))


def sweep_figure(key: str) -> str:
    """The file name of one sweep's figure (the option's name made safe for a path)."""
    safe = "".join(ch if ch.isalnum() or ch in "-_." else "-" for ch in key)
    return f"sweep-{safe}.png"


def _unswept(dataset: str, key: str, value: str) -> str:
    """The dataset spec without the swept ``key=value`` (its base dataset)."""
    for joined in (f",{key}={value}", f":{key}={value}"):
        if dataset.endswith(joined):
            return dataset[: -len(joined)]
    return dataset


def _plot_fronts(path: Path, study: Mapping[str, Any], out: Path) -> bool:
    """Every method's precision-recall front on each sequence, one panel per sequence
    (from the tunes' ``pareto-SEQUENCE.csv``); False when no tune left one."""
    from spot_framework.files import slug

    panels: dict[tuple[str, str], dict[str, Any]] = {}
    for row in study["rows"]:
        front = out / "tunes" / slug(row["method"]) / slug(row["dataset"])
        front = front / f"pareto-{row['sequence']}.csv"
        if not front.is_file():
            continue
        with open(front, newline="", encoding="utf-8") as handle:
            points = [(float(r["recall"]), float(r["precision"])) for r in csv.DictReader(handle)]
        panels.setdefault((row["dataset"], row["sequence"]), {})[row["method"]] = sorted(points)
    if not panels:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = min(3, len(panels))
    rows = -(-len(panels) // columns)
    figure, axes = plt.subplots(
        rows, columns, figsize=(4 * columns, 3.4 * rows), squeeze=False, sharex=True, sharey=True
    )
    methods = list(study["meta"]["methods"])
    colours = plt.get_cmap("tab20")
    for axis, ((_, sequence), fronts) in zip(axes.flat, panels.items(), strict=False):
        for method, points in fronts.items():
            recall, precision = zip(*points, strict=True)
            axis.step(
                recall,
                precision,
                where="post",
                marker=".",
                markersize=3,
                color=colours(methods.index(method) % 20),
                label=method,
            )
        axis.set_title(sequence, fontsize=8)
        axis.set_xlim(0, 1)
        axis.set_ylim(0, 1.02)
    for axis in axes.flat[len(panels) :]:
        axis.set_visible(False)
    for axis in axes[-1]:
        axis.set_xlabel("recall")
    for axis in axes[:, 0]:
        axis.set_ylabel("precision")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="lower center", ncol=min(len(labels), 6), fontsize=7)
    figure.tight_layout(rect=(0, 0.06, 1, 1))
    save_figure(figure, path, dpi=100)
    plt.close(figure)
    return True


def _text(value: Any, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _configuration(row: Mapping[str, Any]) -> str:
    config = row["best_configuration"]
    return "-" if not config else ", ".join(f"{k}={v}" for k, v in config.items())


def _tune_note(meta: Mapping[str, Any]) -> str:
    """What the tunes and choices saw of each video, when not all of it."""
    window, lead = meta.get("tune_window"), meta.get("tune_lead")
    if not window and lead is None:
        return ""
    parts = []
    if window:
        parts.append(f"its first {window} scored frames (window={window})")
    if lead is not None:
        parts.append(f"the {lead} frames before its first scored one (lead={lead})")
    return (
        "of each video, tunes and choices saw only " + " and ".join(parts) + "; every F1 "
        "reported is a full run of the configuration chosen (the window's own are in "
        "study.json as *_f1_window)."
    )


def _interval(interval: Any) -> str:
    return "-" if not interval else f"{interval[0]:.3f}-{interval[1]:.3f}"


def _group_lines(study: Mapping[str, Any]) -> list[str]:
    """Held out across groups: each group scored with the configuration chosen on the
    others, which ground truth the choice saw, and the rankings the data support."""
    found = study.get("groups")
    if not found:
        return []
    groups = ", ".join(f"{name}: `{spec}`" for name, spec in study["meta"]["groups"])
    lines = [
        "",
        "## Held out across groups",
        "",
        f"Groups: {groups}. Each group is scored with the configuration chosen on the "
        "*other* groups (the best mean F1 over their sequences among the defaults and "
        "the best configurations their tunes found); the group's own ground truth "
        "entered no choice. `chosen on` names the ground truth each figure's choice saw.",
        "",
        "| method | reported on | chosen on | sequences | held-out F1 | 95 % interval "
        "| F1 where chosen | found by |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for g in found:
        lines.append(
            f"| {g['method']} | {g['group']} | {', '.join(g['chosen_on'])} | {g['sequences']}"
            f" | {_text(g['heldout_f1'])} | {_interval(g.get('heldout_f1_interval'))}"
            f" | {_text(g['chosen_on_f1'])} | {g['found_by']} |"
        )
    return lines + _comparison_lines(
        study.get("group_comparisons") or [], "Which rankings the data support, by group", "group"
    )


def _comparison_lines(
    found: list[Mapping[str, Any]],
    title: str = "Which rankings the data support",
    within: str = "dataset",
) -> list[str]:
    """The ranking by held-out F1 and what the paired bootstrap says of each step."""
    if not found:
        return []
    lines = [
        "",
        f"## {title}",
        "",
        "Each method against the next one down by held-out F1 on the same sequences: the "
        "share of 10,000 paired bootstrap resamples of the sequences in which it is "
        f"above (ranking supported at {SUPPORTED:.0%} or more; otherwise the two cannot "
        "be told apart on these sequences).",
        "",
        f"| {within} | method | over | sequences | share of resamples | ranking |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for c in found:
        verdict = "supported" if c["supported"] else "cannot be told apart"
        lines.append(
            f"| `{c['dataset']}` | {c['method']} | {c['over']} | {c['sequences']} "
            f"| {c['share']:.3f} | {verdict} |"
        )
    return lines


def study_report(study: Mapping[str, Any], *, fronts: bool = False) -> str:
    """The study's report: dataset lines first (held-out the headline), then every
    sequence, then the sweeps, then the published VISO figures when VISO was studied.
    ``fronts``: ``fronts.png`` (every method's front per sequence) is shown too."""
    meta = study["meta"]
    lines = [
        "# spot-bench study",
        "",
        f"Methods: {', '.join(meta['methods'])}. Datasets: {', '.join(meta['datasets'])}.",
        f"Budget: {meta['budget']} samples per sequence ({meta['strategy']}; the whole grid "
        "where a space is smaller), seed "
        f"{meta['seed']}, protocol `{meta['protocol']}`. Samples per method: "
        + ", ".join(f"{m} {n}" for m, n in meta["budgets"].items())
        + ".",
        "",
        *([f"**Tune window**: {note}", ""] if (note := _tune_note(meta)) else []),
        "**Held-out F1** is the headline: each sequence scored with the configuration "
        "chosen on the dataset's *other* sequences (best mean F1 among the defaults and "
        "their tunes' best configurations). Tuned F1 chose on the sequence's own ground "
        "truth: an upper bound, not what a new video gets.",
        "",
        "## By dataset",
        "",
        "| method | dataset | sequences | F1 at defaults | held-out F1 | 95 % interval "
        "| tuned F1 | mAP | HOTA at defaults | held-out HOTA | tuned HOTA |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for d in study["datasets"]:
        lines.append(
            f"| {d['method']} | `{d['dataset']}` | {d['sequences']} | {_text(d['default_f1'])}"
            f" | {_text(d['heldout_f1'])} | {_interval(d.get('heldout_f1_interval'))}"
            f" | {_text(d['best_f1'])} | {_text(d['map'])}"
            f" | {_text(d.get('default_hota'))} | {_text(d.get('heldout_hota'))}"
            f" | {_text(d.get('best_hota'))} |"
        )
    lines += _comparison_lines(study.get("comparisons") or [])
    lines += _group_lines(study)
    lines += _cost_lines(study)
    lines += [
        "",
        "![defaults, held-out and tuned F1 by method and dataset](study.png)",
        "",
        *(
            [
                "Each method's precision-recall front (its tune's samples) on each sequence:",
                "",
                "![every method's front on each sequence](fronts.png)",
                "",
            ]
            if fronts
            else []
        ),
        "## By sequence",
        "",
        "| method | dataset | sequence | F1 at defaults | held-out F1 | chosen on | tuned F1 "
        "| AP | HOTA: defaults / held-out / tuned | tuned configuration |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in study["rows"]:
        shown = _configuration(r)
        lines.append(
            f"| {r['method']} | `{r['dataset']}` | {r['sequence']} | {_text(r['default_f1'])}"
            f" | {_text(r['heldout_f1'])} | {r['heldout_from'] or '-'} | {_text(r['best_f1'])}"
            f" | {_text(r['ap'])} | {_text(r.get('default_hota'))} / "
            f"{_text(r.get('heldout_hota'))} / {_text(r.get('best_hota'))} | {shown} |"
        )
    if meta["sweeps"]:
        lines += [
            "",
            "## Sweeps",
            "",
            "| method | option | value | F1 at defaults | held-out F1 | tuned F1 "
            "| HOTA at defaults | held-out HOTA | tuned HOTA |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for d in study["datasets"]:
            lines.append(
                f"| {d['method']} | {d['sweep_key']} | {d['sweep_value']} | "
                f"{_text(d['default_f1'])} | {_text(d['heldout_f1'])} | {_text(d['best_f1'])}"
                f" | {_text(d.get('default_hota'))} | {_text(d.get('heldout_hota'))} "
                f"| {_text(d.get('best_hota'))} |"
            )
        for key in sweep_keys(study):
            lines += [
                "",
                f"![F1 and HOTA against {key}: defaults, held-out and tuned]({sweep_figure(key)})",
            ]
    if any(dataset_kind(spec) == "viso" for spec in meta["datasets"]):
        lines += ["", *_published_viso()]
    return "\n".join(lines) + "\n"


def _published_viso() -> list[str]:
    """The published VISO figures, as the repository keeps them, with their protocols."""
    from importlib import resources

    folder = resources.files("spot_framework") / "data" / "reference"
    lines = ["## Published VISO figures (not recomputed here)", ""]
    for name in ("published_viso_prf1.csv", "published_viso_ap.csv"):
        text = (folder / name).read_text(encoding="utf-8").splitlines()
        notes = [line.lstrip("# ") for line in text if line.startswith("#")]
        table = list(csv.reader(line for line in text if line and not line.startswith("#")))
        lines += [*notes, "", "| " + " | ".join(table[0]) + " |", "|" + " --- |" * len(table[0])]
        lines += ["| " + " | ".join(row) + " |" for row in table[1:]]
        lines.append("")
    return lines


def _plot_study(path: Path, study: Mapping[str, Any]) -> None:
    """Defaults, held-out and tuned F1 of every method, one group of bars per dataset
    line (a swept dataset has one line per value)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lines = study["datasets"]
    figure, axis = plt.subplots(figsize=(max(6.0, 0.9 * len(lines) + 2), 4))
    labels = [f"{d['method']}\n{d['dataset']}" for d in lines]
    x = np.arange(len(lines))
    for offset, (score, name) in zip(
        (-0.27, 0.0, 0.27),
        (("default_f1", "defaults"), ("heldout_f1", "held-out"), ("best_f1", "tuned")),
        strict=True,
    ):
        heights = [np.nan if d[score] is None else d[score] for d in lines]
        axis.bar(x + offset, heights, width=0.27, label=name)
    axis.set_xticks(x, labels, fontsize=7, rotation=30, ha="right")
    axis.set_ylabel("F1")
    axis.set_ylim(0, 1)
    axis.legend(fontsize=7)
    figure.tight_layout()
    save_figure(figure, path, dpi=110, bbox_inches="tight")  # long dataset labels stay whole
    plt.close(figure)


def cost_front(lines: list[Mapping[str, Any]]) -> set[tuple[str, str]]:
    """The ``(method, dataset)`` lines no other line of the same dataset beats on both
    held-out F1 (higher) and time per frame (lower), one of them strictly."""
    known = [d for d in lines if d.get("heldout_f1") is not None and d.get("ms_per_frame")]
    front = set()
    for d in known:
        beaten = any(
            o["dataset"] == d["dataset"]
            and o["heldout_f1"] >= d["heldout_f1"]
            and o["ms_per_frame"] <= d["ms_per_frame"]
            and (o["heldout_f1"] > d["heldout_f1"] or o["ms_per_frame"] < d["ms_per_frame"])
            for o in known
        )
        if not beaten:
            front.add((d["method"], d["dataset"]))
    return front


def _cost_lines(study: Mapping[str, Any]) -> list[str]:
    lines = [d for d in study["datasets"] if d.get("ms_per_frame")]
    if not lines:
        return []
    front = cost_front(lines)
    out = [
        "",
        "## Cost beside accuracy",
        "",
        "Each method's time per frame at its defaults (its full run's own stages, reading "
        "the frames aside; at one OpenCV thread when the study runs with `--jobs` 2 or "
        "more), the seconds its tune's samples took, and whether it is on the front of "
        "methods that no other is both faster and more accurate (held-out F1) than "
        "(`cost.png`).",
        "",
        "| method | dataset | held-out F1 | ms per frame | tuning, s | on the front |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for d in lines:
        on = "yes" if (d["method"], d["dataset"]) in front else ""
        out.append(
            f"| {d['method']} | `{d['dataset']}` | {_text(d['heldout_f1'])} "
            f"| {d['ms_per_frame']:.2f} | {_text(d.get('tune_seconds'), 1)} | {on} |"
        )
    return [*out, "", "![held-out F1 against time per frame](cost.png)"]


def _plot_cost(path: Path, study: Mapping[str, Any]) -> bool:
    """Held-out F1 against time per frame, a panel per dataset, the front joined."""
    lines = [
        d for d in study["datasets"] if d.get("ms_per_frame") and d.get("heldout_f1") is not None
    ]
    if not lines:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    datasets = list(dict.fromkeys(d["dataset"] for d in lines))
    front = cost_front(lines)
    figure, axes = plt.subplots(1, len(datasets), figsize=(4.5 * len(datasets), 3.8), squeeze=False)
    for axis, dataset in zip(axes[0], datasets, strict=True):
        mine = [d for d in lines if d["dataset"] == dataset]
        for d in mine:
            on = (d["method"], dataset) in front
            axis.scatter(d["ms_per_frame"], d["heldout_f1"], color="C3" if on else "C0")
            axis.annotate(d["method"], (d["ms_per_frame"], d["heldout_f1"]), fontsize=7)
        best = sorted(
            (d for d in mine if (d["method"], dataset) in front), key=lambda d: d["ms_per_frame"]
        )
        axis.plot([d["ms_per_frame"] for d in best], [d["heldout_f1"] for d in best], "C3-", lw=1)
        axis.set_xscale("log")
        axis.xaxis.set_major_formatter(ScalarFormatter())
        axis.xaxis.set_minor_formatter(NullFormatter())
        axis.set_xlabel("ms per frame (defaults)")
        axis.set_ylabel("held-out F1")
        axis.set_ylim(0, 1)
        axis.set_title(dataset if len(dataset) < 48 else dataset[:45] + "...", fontsize=8)
    figure.tight_layout()
    save_figure(figure, path, dpi=110, bbox_inches="tight")
    plt.close(figure)
    return True


_SWEEP_ROLES = (("default", "--", "defaults"), ("heldout", "-", "held-out"), ("best", ":", "tuned"))


def _plot_sweep(path: Path, study: Mapping[str, Any], key: str) -> None:
    """One sweep: F1 and HOTA against the swept value, one line per method (and base
    dataset, when several were swept) and per role: defaults, held-out, tuned. Values
    that all read as numbers are placed by value, others in their order."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lines = [d for d in study["datasets"] if d["sweep_key"] == key]
    values = list(dict.fromkeys(d["sweep_value"] for d in lines))
    try:
        position = {v: float(v) for v in values}
        ticks = None
    except ValueError:
        position = {v: float(i) for i, v in enumerate(values)}
        ticks = values
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for d in lines:
        base = _unswept(d["dataset"], key, d["sweep_value"])
        groups.setdefault((d["method"], base), []).append(d)
    several = len({base for _, base in groups}) > 1
    figure, axes = plt.subplots(1, 2, figsize=(10, 4), sharex=True)
    for (method, base), members in groups.items():
        members = sorted(members, key=lambda d: position[d["sweep_value"]])
        xs = [position[d["sweep_value"]] for d in members]
        name = f"{method} ({base})" if several else method
        for axis, score in zip(axes, ("f1", "hota"), strict=True):
            colour = None
            for role, style, role_name in _SWEEP_ROLES:
                ys = [d.get(f"{role}_{score}") for d in members]
                if all(y is None for y in ys):
                    continue
                (drawn,) = axis.plot(
                    xs,
                    [np.nan if y is None else y for y in ys],
                    style,
                    marker="o",
                    color=colour,
                    label=f"{name}, {role_name}",
                )
                colour = drawn.get_color()  # one colour per method, one style per role
    for axis, title in zip(axes, ("F1", "HOTA"), strict=True):
        axis.set_title(title)
        axis.set_xlabel(key)
        axis.set_ylim(0, 1)
        if ticks is not None:
            axis.set_xticks(range(len(ticks)), ticks)
    axes[1].legend(fontsize=7)
    figure.tight_layout()
    save_figure(figure, path, dpi=110)
    plt.close(figure)


def load_study(folder: Path) -> dict[str, Any]:
    """A study folder's ``study.json``."""
    path = folder / "study.json"
    try:
        document: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as error:
        raise UsageError(f"{path}: not a study's results ({error})") from None
    return document
