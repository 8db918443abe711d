"""Typed result rows: the cells and dataset lines of a run."""

from __future__ import annotations

import json

import pytest

from spot_framework import runner
from spot_framework.methods import load_method
from spot_framework.results import AggregateRow, CellRow, aggregate, read_cells
from spot_framework.scoring.settings import Scoring

SQUARES = "synthetic-squares:frames=12,size=48,squares=1,contrast=30"


def test_a_cells_row_round_trips_its_json_in_its_own_order(tmp_path):
    cells = runner.plan_cells(
        [("fd", load_method("fd"))], [SQUARES], out=tmp_path, scoring=Scoring()
    )
    (row,) = runner.run_cells(cells)
    assert isinstance(row, CellRow)
    written = json.loads(cells[0].result_path.read_text())
    assert row.to_json() == written and list(row.to_json()) == list(written)  # same order
    assert CellRow.from_json(written) == row
    # typed fields, and the scores by the metric table's names
    assert (row.method, row.dataset, row.sequence, row.status) == ("fd", SQUARES, "squares-0", "ok")
    assert row.key == cells[0].key and row.frames == 12 and row.scored
    assert row.score("f1") == written["f1"] and row["tp"] == written["tp"]
    assert row.timing is not None and row.tracks.startswith("tracks/")
    assert row.labelled("alias").method == "alias" and row.labelled("fd") is row
    (read,) = read_cells(tmp_path)
    assert read == row


def test_a_dataset_line_is_typed_too(tmp_path):
    cells = runner.plan_cells(
        [("fd", load_method("fd")), ("mog2", load_method("mog2"))],
        [SQUARES],
        out=tmp_path,
        scoring=Scoring(),
    )
    lines = aggregate(runner.run_cells(cells))
    assert all(isinstance(line, AggregateRow) for line in lines)
    fd = next(line for line in lines if line.method == "fd")
    assert (fd.cells, fd.scored_cells, fd.left_out, fd.status) == (1, 1, {}, "ok")
    assert fd["level"] == "dataset" and fd.scoring == "final, no size limit, MOT any overlap"


@pytest.mark.parametrize(
    ("document", "message"),
    [(None, "a JSON object, not NoneType"), ([1], "not list"),
     ({"method": "fd"}, "needs key, dataset, sequence")],
)  # fmt: skip
def test_what_is_not_a_cells_row_is_refused(document, message):
    with pytest.raises(ValueError, match=message):
        CellRow.from_json(document)
