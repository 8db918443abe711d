"""Tuning: reference fronts and transfer between sequences."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from spot_framework.errors import UsageError
from spot_framework.methods import load_method
from spot_framework.tuning import references as references_module
from spot_framework.tuning import tune as tune_module
from spot_framework.tuning.settings import ExplorerSettings, TuneTargets

SQUARES = "synthetic-squares:frames=15,size=64,squares=2,contrast=30"


PARTIAL_GRID = "ignore:--strategy grid with a budget"


# the tests cut grids short to stay small; the warning that says so is tested below
pytestmark = pytest.mark.filterwarnings(PARTIAL_GRID)


SQUARES_B = "synthetic-squares:frames=15,size=64,squares=2,contrast=30,seed=5"


@pytest.mark.slow
def test_reference_front_gives_adrs(tmp_path):
    method = load_method("fd")
    first = tune_module.tune_method(
        method,
        [SQUARES],
        out=tmp_path / "a",
        explorer=ExplorerSettings(strategy="grid", budget=None),
    )
    (name,) = first["sequences"]
    own = pd.read_csv(tmp_path / "a" / f"pareto-{name}.csv")
    own[["sequence", "precision", "recall"]].to_csv(tmp_path / "same.csv", index=False)

    def against(reference):  # the same samples, scored against another reference front
        summary = tune_module.tune_method(
            method,
            [SQUARES],
            out=tmp_path / "a",
            explorer=ExplorerSettings(strategy="grid", budget=None),
            targets=TuneTargets(reference=tmp_path / reference),
        )
        return summary["sequences"][name]

    assert against("same.csv")["adrs"] == 0.0
    pd.DataFrame({"precision": [1.0], "recall": [1.0]}).to_csv(  # ideal, no sequence column
        tmp_path / "ideal.csv", index=False
    )
    front = own[["precision", "recall"]].to_numpy()
    expected = min(max(1 - p, 1 - r) for p, r in front)  # the relative shortfall from (1, 1)
    assert against("ideal.csv")["adrs"] == pytest.approx(expected) and expected > 0
    elsewhere = pd.DataFrame({"sequence": ["other-7"], "precision": [1.0], "recall": [1.0]})
    elsewhere.to_csv(tmp_path / "elsewhere.csv", index=False)
    with pytest.warns(UserWarning, match=f"no front for sequence '{name}'.*'other-7'"):
        assert "adrs" not in against("elsewhere.csv")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("precision,time\n0.5,1\n", r"ref\.csv: no column recall"),
        ("precision,recall\n0.5,0.4\n\n0.7,x\n", r"ref\.csv:4: column 'recall': 'x' is not"),
    ],
)
def test_reference_errors_name_the_file_line_and_column(tmp_path, text, message):
    (tmp_path / "ref.csv").write_text(text)
    with pytest.raises(UsageError, match=message):
        tune_module.tune_method(
            load_method("fd"),
            [SQUARES],
            out=tmp_path,
            explorer=ExplorerSettings(strategy="grid", budget="1"),
            targets=TuneTargets(reference=tmp_path / "ref.csv"),
        )


@pytest.mark.slow
def test_transfer_places_another_sequences_front_against_the_own_front(tmp_path):
    method = load_method("fd")
    tune_module.tune_method(
        method,
        [SQUARES],
        out=tmp_path / "source",
        explorer=ExplorerSettings(strategy="grid", budget=None),
    )
    source_samples = tmp_path / "source" / "samples.csv"
    summary = tune_module.tune_method(
        method,
        [SQUARES_B],
        out=tmp_path / "target",
        explorer=ExplorerSettings(strategy="grid", budget=None),
        targets=TuneTargets(transfer=source_samples),
    )
    (target,) = summary["sequences"]
    (source,) = pd.read_csv(source_samples)["sequence"].unique()
    report = summary["sequences"][target]["transfer"][source]
    source_front = pd.read_csv(tmp_path / "source" / f"pareto-{source}.csv")
    assert report["configurations"] == len(source_front)
    landed = pd.read_csv(tmp_path / "target" / "transfer.csv")
    assert len(landed) == len(source_front) and set(landed["target"]) == {target}
    own = pd.read_csv(tmp_path / "target" / f"pareto-{target}.csv")[
        ["precision", "recall"]
    ].to_numpy()
    recomputed = references_module.distance_to_front(
        landed[["precision", "recall"]].to_numpy(), own, ["max", "max"]
    )
    assert np.allclose(recomputed, landed["distance"])
    assert report["max_distance"] == pytest.approx(landed["distance"].max())
    assert report["adrs"] >= 0
    # a sequence's own front transferred to itself lands exactly on it
    itself = tune_module.tune_method(
        method,
        [SQUARES],
        out=tmp_path / "source",
        explorer=ExplorerSettings(strategy="grid", budget=None),
        targets=TuneTargets(transfer=source_samples),
    )
    (name,) = itself["sequences"]
    mine = itself["sequences"][name]["transfer"][source]
    assert (
        mine["max_distance"] == 0
        and mine["adrs"] == 0
        and mine["on_own_front"] == mine["configurations"]
    )
