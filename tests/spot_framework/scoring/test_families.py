"""Score families: a plugin's family with per-frame state of its own, added in one
module, is in every output (results, tables, reports, tune objectives, a study's rows),
and the built-in families combine as TrackEval does."""

from __future__ import annotations

import csv
import json
import types
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from spot_framework import hookimpl
from spot_framework.bench import TrackCollector, run_cell
from spot_framework.cli import main
from spot_framework.datasets import open_dataset
from spot_framework.entries import MetricRegistry
from spot_framework.errors import PluginError
from spot_framework.geometry import iou_matrix
from spot_framework.methods import load_method
from spot_framework.registry import build_catalogue, use_catalogue
from spot_framework.scoring.families import SCORE_KEYS, FamilyTable, SequencePairs, family_table
from spot_framework.scoring.family import BoxFrame, Finished, ScoreFamily, SequenceSettings
from spot_framework.scoring.metrics import BUILTIN, LAST, OUTPUTS, Metric
from spot_framework.scoring.sequence import SequenceScorer, combine

SQUARES = "synthetic-squares:frames=16,size=64,squares=2,contrast=30"
MATCH = 0.5


# ---- the plugin, as a third party would write it: one module, one family ----------


def matched_ious(gt: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """The IoUs of the one-to-one matching (Hungarian) of boxes overlapping by 0.5."""
    iou = iou_matrix(gt, pred)
    if iou.size == 0:
        return np.zeros(0)
    rows, cols = linear_sum_assignment(-np.where(iou >= MATCH, iou, 0.0))
    kept = iou[rows, cols]
    return kept[kept >= MATCH]


class _MeanIouState:
    def __init__(self) -> None:
        self.total = 0.0
        self.matches = 0

    def update(self, frame: BoxFrame) -> None:
        found = matched_ious(frame.gt_xyxy, frame.pred_xyxy)
        self.total += float(found.sum())
        self.matches += int(found.size)

    def finish(self, pairs: SequencePairs) -> Finished:
        return Finished(
            {"miou": _mean(self.total, self.matches), "miou_matches": self.matches},
            {"miou": {"total": self.total, "matches": self.matches}},
        )


def _mean(total: float, matches: int) -> float:
    """0 where nothing matched (a tune objective needs a number for every sample)."""
    return total / matches if matches else 0.0


class MeanIouFamily(ScoreFamily):
    """The mean IoU of the boxes matched one to one at IoU 0.5."""

    name = "mean-iou"
    metrics = (
        Metric("miou", "mIoU", "The mean IoU of the boxes matched at IoU 0.5.",
               show=dict.fromkeys(OUTPUTS, LAST)),
    )  # fmt: skip

    def fields(self) -> tuple[str, ...]:
        return ("miou", "miou_matches")

    def start(self, settings: SequenceSettings) -> _MeanIouState:
        return _MeanIouState()

    def combine(self, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
        total = sum(row["counts"]["miou"]["total"] for row in rows)
        matches = sum(row["counts"]["miou"]["matches"] for row in rows)
        return {
            "miou": _mean(total, matches),
            "miou_matches": matches,
            "counts": {"miou": {"total": total, "matches": matches}},
        }


PLUGIN = types.SimpleNamespace(
    spot_register_metrics=hookimpl(lambda registry: registry.add_family(MeanIouFamily()))
)

# ------------------------------------------------------------------------------------


@pytest.fixture
def with_miou():
    with use_catalogue(build_catalogue([("miou", PLUGIN)])) as catalogue:
        assert "miou" in family_table(catalogue).metrics, catalogue.broken
        yield catalogue


def _by_hand(method: str, spec: str = SQUARES) -> list[tuple[str, float | None, int]]:
    """Each sequence's mean IoU from its tracks and truth, computed here."""
    out = []
    for sequence in open_dataset(spec).sequences():
        tracks = TrackCollector()
        run_cell(load_method(method), sequence, dataset=spec, observers=[tracks])
        frames, _, boxes = tracks.arrays()
        truth = sequence.ground_truth
        found = [
            matched_ious(truth.for_frame(i).xyxy, boxes[frames == i])
            for i in range(truth.num_frames)
        ]
        every = np.concatenate(found)
        out.append((sequence.name, float(every.mean()) if every.size else 0.0, every.size))
    return out


@pytest.mark.slow
def test_a_family_added_in_one_module_is_in_every_output(with_miou, tmp_path, capsys):
    out = tmp_path / "run"
    main(["run", "--methods", "fd,mog2", "--datasets", SQUARES, "--out", str(out)])
    printed = capsys.readouterr().out
    document = json.loads((out / "results.json").read_text())
    expected = {name: (value, n) for name, value, n in _by_hand("mog2")}
    cells = [c for c in document["cells"] if c["method"] == "mog2"]
    assert cells and all(c["status"] == "ok" for c in cells)
    for cell in cells:
        value, matches = expected[cell["sequence"]]
        assert cell["miou_matches"] == matches and matches > 0
        assert cell["miou"] == pytest.approx(value)
    # a dataset's figure from the counts the sequences kept, not a mean of means
    (line,) = [a for a in document["aggregates"] if a["method"] == "mog2"]
    total = sum(c["counts"]["miou"]["total"] for c in cells)
    assert line["miou"] == pytest.approx(total / sum(c["miou_matches"] for c in cells))
    with open(out / "results.csv", newline="") as handle:
        lines = list(csv.DictReader(handle))
    assert [float(x["miou"]) for x in lines if x["method"] == "mog2"] == pytest.approx(
        [c["miou"] for c in cells] + [line["miou"]], rel=1e-5
    )
    header = next(x for x in printed.splitlines() if "F1" in x and "HOTA" in x)
    assert "mIoU" in header  # the summary table
    report = (out / "report.md").read_text()
    aggregates = report[report.index("## Aggregates") : report.index("## Every cell")]
    assert "| miou |" in aggregates.splitlines()[2] and f"| {line['miou']:.3f} |" in aggregates
    assert "| miou |" in report[report.index("## Every cell") :].splitlines()[2]
    html = (out / "report.html").read_text()
    assert "mIoU" in html or "miou" in html
    assert f"{line['miou']:.3f}" in html


@pytest.mark.slow
def test_a_family_added_in_one_module_is_a_tune_objective(with_miou, tmp_path):
    out = tmp_path / "tune"
    main(["tune", "--method", "mog2", "-d", SQUARES, "--strategy", "random", "--budget", "3",
          "--objectives", "miou,precision", "--out", str(out)])  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    assert summary["objectives"] == {"miou": "max", "precision": "max"}
    with open(out / "samples.csv", newline="") as handle:
        samples = list(csv.DictReader(handle))
    assert len(samples) == 4 and all(s["miou"] != "" for s in samples)
    # the defaults' sample, scored through the shared-work tree, as a run scores them
    ((name, value, _),) = _by_hand("mog2")
    defaults = summary["sequences"][name]["defaults"]
    assert float(defaults["miou"]) == pytest.approx(value)


@pytest.mark.slow
def test_a_family_added_in_one_module_is_in_a_studys_rows(with_miou, tmp_path):
    from spot_framework.jobs import Execution
    from spot_framework.tuning.settings import StudySettings
    from spot_framework.tuning.study import run_study

    spec = "synthetic-viso:frames=12,size=96,sequences=2"
    out = tmp_path / "study"
    run_study(
        [load_method("mog2")], [spec], out=out, design=StudySettings(2, "random"),
        execution=Execution("local", 1),
    )  # fmt: skip
    with open(out / "study.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert {"default_miou", "best_miou", "heldout_miou"} <= set(rows[0])
    by_hand = {name: value for name, value, _ in _by_hand("mog2", spec)}
    for row in rows:  # the defaults' full run: the same figure as a run's
        assert float(row["default_miou"]) == pytest.approx(by_hand[row["sequence"]], rel=1e-5)
        assert row["best_miou"] != "" and row["heldout_miou"] != ""


def test_families_update_per_frame_and_combine_from_counts():
    table = FamilyTable([MeanIouFamily()])
    rows = []
    for shift in (0.0, 2.0):
        scorer = SequenceScorer(families=table)
        gt = np.array([[0.0, 0, 10, 10], [20, 20, 30, 30]])
        pred = gt + [shift, 0, shift, 0]
        scorer.update(np.array([1, 2]), gt, np.array([7, 8]), pred)
        scorer.update(np.array([1]), gt[:1], np.zeros(0, int), np.zeros((0, 4)))
        rows.append(scorer.result())
    assert rows[0]["miou"] == 1.0 and rows[0]["miou_matches"] == 2
    assert rows[1]["miou"] == pytest.approx(8 * 10 / (12 * 10))  # 2 px off on 10 px boxes
    line = combine(rows, table)
    assert line["miou"] == pytest.approx((2 + 2 * 80 / 120) / 4)
    assert line["counts"]["miou"] == {"total": pytest.approx(2 + 160 / 120), "matches": 4}
    # the built-in families' figures are there too, in a row's order first
    assert list(SCORE_KEYS[:6]) == ["precision", "recall", "f1", "tp", "fp", "fn"]
    assert all(k in rows[0] for k in SCORE_KEYS)
    assert table.score_keys() == (*SCORE_KEYS, "miou", "miou_matches")


def test_a_family_that_cannot_be_scored_breaks_its_plugin():
    class Empty(ScoreFamily):
        name = "empty"

        def start(self, settings: SequenceSettings) -> _MeanIouState:
            return _MeanIouState()

        def combine(self, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
            return {}

    class Pixels(MeanIouFamily):
        name = "pixel-thing"
        level = "pixels"

    class Hidden(MeanIouFamily):
        name = "hidden"

        def fields(self) -> tuple[str, ...]:
            return ("miou_matches",)

    for family, why in [
        (Empty(), "no metrics"),
        (Pixels(), "scores boxes"),
        (Hidden(), "lack its metrics"),
        (object(), "not a ScoreFamily"),
    ]:
        with pytest.raises(PluginError, match=why):
            MetricRegistry("p").add_family(family)  # type: ignore[arg-type]

    # a family that says nothing of how it scores cannot be made
    class Hollow(ScoreFamily):
        name = "hollow"
        metrics = MeanIouFamily.metrics

    with pytest.raises(TypeError, match="abstract"):
        Hollow()  # type: ignore[abstract]
    clash = types.SimpleNamespace(
        spot_register_metrics=hookimpl(
            lambda registry: registry.add_family(type("Again", (MeanIouFamily,), {})())
        )
    )
    catalogue = build_catalogue([("a", PLUGIN), ("b", clash)], entry_points=False)
    assert "miou" in catalogue.broken["b"]  # the metric is registered by both
    assert [m.name for m in BUILTIN if m.name == "miou"] == []
