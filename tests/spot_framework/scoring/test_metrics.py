"""The metric table: one entry, and a metric is in every output."""

from __future__ import annotations

import csv
import json
import types

import pytest

from spot_framework import hookimpl
from spot_framework.cli import main
from spot_framework.errors import UsageError
from spot_framework.registry import build_catalogue, use_catalogue
from spot_framework.scoring.detection import DetectionCounts
from spot_framework.scoring.families import family_table
from spot_framework.scoring.metrics import BUILTIN, LAST, OUTPUTS, Metric, MetricTable

SQUARES = "synthetic-squares:frames=16,size=64,squares=2,contrast=30"


def f2(counts: DetectionCounts) -> float | None:
    """The F-score that weighs recall twice as much as precision."""
    total = 5 * counts.tp + 4 * counts.fn + counts.fp
    return 5 * counts.tp / total if total else None


# a plugin as a third party would write it: one metric, in every output
PLUGIN = types.SimpleNamespace(
    spot_register_metrics=hookimpl(
        lambda registry: registry.add(
            Metric(
                "f2",
                "F2",
                "Recall weighted twice as much as precision.",
                show=dict.fromkeys(OUTPUTS, LAST),
                from_counts=f2,
            )
        )
    )
)


@pytest.fixture
def with_f2():
    with use_catalogue(build_catalogue([("f2test", PLUGIN)])) as catalogue:
        assert "f2" in family_table(catalogue).metrics, catalogue.broken
        yield catalogue


def test_the_builtin_columns_are_those_of_the_outputs():
    table = MetricTable(BUILTIN)
    assert table.names("csv") == [
        "precision", "recall", "f1", "tp", "fp", "fn", "mota", "motp", "motp_iou", "idf1",
        "idsw", "hota", "seconds", "fps", "pixel_f", "pixel_precision", "pixel_recall",
        "pixel_specificity", "pixel_fpr", "pixel_fnr", "pixel_pwc",
    ]  # fmt: skip
    # the pixel measures are shown only where some row has them
    plain = [{"f1": 0.5}]
    assert "pixel_f" not in [m.name for m in table.present("csv", plain)]
    assert "pixel_f" in [m.name for m in table.present("csv", [*plain, {"pixel_f": 0.3}])]
    summary = ["f1", "precision", "recall", "hota", "mota", "idf1", "fps"]
    assert [m.name for m in table.present("summary", [{"f1": 0.5}])] == summary
    assert table.objectives() == {
        "precision": "max", "recall": "max", "f1": "max", "tp": "max", "fp": "min",
        "fn": "min", "seconds": "min",
    }  # fmt: skip
    assert table["fp"].best([3, 1, 2]) == 1 and table["f1"].best([0.2, 0.9]) == 0.9


@pytest.mark.slow
def test_a_metric_added_in_one_place_is_in_every_output(with_f2, tmp_path, capsys):
    out = tmp_path / "run"
    main(["run", "--methods", "fd,mog2", "--datasets", SQUARES, "--out", str(out)])
    printed = capsys.readouterr().out
    document = json.loads((out / "results.json").read_text())
    for row in document["cells"] + document["aggregates"]:
        # per sequence from its counts, per dataset from the pooled counts
        assert row["f2"] == pytest.approx(f2(DetectionCounts(row["tp"], row["fp"], row["fn"])))
    with open(out / "results.csv", newline="") as handle:
        lines = list(csv.DictReader(handle))
    assert all(float(line["f2"]) == pytest.approx(json_row["f2"], rel=1e-5)
               for line, json_row in zip(lines, document["cells"] + document["aggregates"],
                                         strict=True))  # fmt: skip
    header = next(line for line in printed.splitlines() if "F1" in line and "HOTA" in line)
    assert "F2" in header  # the summary table
    report = (out / "report.md").read_text()
    aggregates = report[report.index("## Aggregates") : report.index("## Every cell")]
    cells = report[report.index("## Every cell") :]
    assert "| fps | f2 | status |" in aggregates.splitlines()[2]
    assert "| fps | f2 | status |" in cells.splitlines()[2]
    first = document["aggregates"][0]
    assert f"| {first['f2']:.3f} |" in aggregates  # its value, as the report prints it


def test_a_metric_added_in_one_place_is_a_tune_objective(with_f2, tmp_path, capsys):
    out = tmp_path / "tune"
    main(["tune", "--method", "fd", "-d", SQUARES, "--strategy", "random", "--budget", "4",
          "--objectives", "f2,precision", "--out", str(out)])  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    assert summary["objectives"] == {"f2": "max", "precision": "max"}
    with open(out / "samples.csv", newline="") as handle:
        samples = list(csv.DictReader(handle))
    assert len(samples) == 5  # the defaults and the 4 drawn
    for sample in samples:
        counts = DetectionCounts(int(sample["tp"]), int(sample["fp"]), int(sample["fn"]))
        assert float(sample["f2"]) == pytest.approx(f2(counts))


def test_without_the_plugin_the_metric_is_nowhere(tmp_path):
    from spot_framework.tuning.log import parse_objectives

    with use_catalogue(build_catalogue()):
        with pytest.raises(UsageError, match="unknown f2"):
            parse_objectives("f2,precision")


def test_a_plugin_metric_without_counts_or_with_a_builtin_name_breaks_its_plugin():
    bad = types.SimpleNamespace(
        spot_register_metrics=hookimpl(
            lambda registry: registry.add(Metric("hota", "HOTA", "again", from_counts=f2))
        )
    )
    catalogue = build_catalogue([("bad", bad)], entry_points=False)
    assert "hota" in catalogue.broken["bad"] and "registered by both" in catalogue.broken["bad"]
    with pytest.raises(ValueError, match="needs from_counts or a score family"):
        MetricTable([Metric("g", "G", "no way to compute it", show={"objective": 1})])
