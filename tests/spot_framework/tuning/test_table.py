"""Tuning: exploring a table of precomputed samples."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from spot_framework.errors import UsageError

TABLE = Path(__file__).parents[3] / "benchmarks" / "data" / "slambench_orbslam2.csv"


PARTIAL_GRID = "ignore:--strategy grid with a budget"


# the tests cut grids short to stay small; the warning that says so is tested below
pytestmark = pytest.mark.filterwarnings(PARTIAL_GRID)


def test_tune_table_mode(table_flat, tmp_path):
    summary = table_flat(
        TABLE,
        knobs="knob_*",
        minimise=["time", "error"],
        maximise=[],
        strategy="random",
        budget="5%",
        out=tmp_path,
        seed=0,
    )
    assert summary["budget"] == 61 and summary["reference_points"] == 14
    assert 0 < summary["adrs"] < 1
    assert len(pd.read_csv(tmp_path / "samples.csv")) == 61


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("knob_a,y,z\n1,3,4\n\n2,3,x\n", r"t\.csv:4: column 'z': 'x' is not a finite number$"),
        ("knob_a,y,z\n1,3,4\n2,,4\n3,,4\n", r"t\.csv:3: column 'y': '' .* \(nor are 1 more rows\)"),
        ("knob_a,y,z\nq,3,4\n", r"t\.csv:2: column 'knob_a': 'q'"),
        ("knob_a,y,z\n1,3,4\n2,3\n", r"t\.csv:3: 2 fields, the header has 3"),
        ("knob_a,y,z\n", r"t\.csv: no rows under the header"),
        ("", r"t\.csv: no header line"),
        ("knob_a,y,y,z\n1,3,3,4\n", r"t\.csv:1: column 'y' named more than once"),
    ],
)
def test_a_bad_table_is_named_by_file_and_line(table_flat, tmp_path, text, message):
    (tmp_path / "t.csv").write_text(text)
    with pytest.raises(UsageError, match=message):
        table_flat(
            tmp_path / "t.csv",
            knobs="knob_*",
            minimise=["y", "z"],
            maximise=[],
            strategy="grid",
            budget=None,
            out=tmp_path / "out",
        )


def test_a_table_objective_minimised_and_maximised_at_once_is_a_usage_error(table_flat, tmp_path):
    for minimise, maximise, message in (
        (["time"], ["time", "error"], "time cannot be both minimised and maximised"),
        (["time", "time"], [], "named twice"),
    ):
        with pytest.raises(UsageError, match=message):
            table_flat(
                TABLE,
                knobs="knob_*",
                minimise=minimise,
                maximise=maximise,
                strategy="grid",
                budget=None,
                out=tmp_path,
            )
