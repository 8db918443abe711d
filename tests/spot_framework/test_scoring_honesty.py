"""Every score says how it was scored: the MOT threshold is recorded per cell, named
in results.csv and the report, and keeps merged runs apart; a merge names the cells
it replaces; a sequence no method could decide stars nobody."""

from __future__ import annotations

import csv
import json
import warnings

import pytest

from spot_framework import report
from spot_framework.cli import main

SQUARES = "synthetic-squares:frames=20,size=64,squares=2,contrast=30"


@pytest.fixture(scope="module")
def two_thresholds(tmp_path_factory):
    root = tmp_path_factory.mktemp("thresholds")
    loose, strict = root / "any", root / "iou05"
    main(["run", "--methods", "fd", "--datasets", SQUARES, "--out", str(loose)])
    main(["run", "-m", "fd", "-d", SQUARES, "--mot-threshold", "0.5", "--out", str(strict)])
    return loose, strict


@pytest.mark.slow
def test_each_cell_and_csv_row_records_its_mot_threshold(two_thresholds):
    loose, strict = two_thresholds
    for folder, expected in ((loose, 1e-7), (strict, 0.5)):
        document = json.loads((folder / "results.json").read_text())
        assert {row["mot_threshold"] for row in document["cells"]} == {expected}
        assert {row["mot_threshold"] for row in document["aggregates"]} == {expected}
        with open(folder / "results.csv", newline="") as handle:
            rows = list(csv.DictReader(handle))
        assert {float(r["mot_threshold"]) for r in rows} == {expected}
        # both MOTPs, each named for what it is: 1 - IoU, and TrackEval's mean IoU
        for row in rows:
            assert float(row["motp"]) == pytest.approx(1 - float(row["motp_iou"]), abs=1e-5)


def test_a_merge_of_two_mot_thresholds_keeps_them_apart(two_thresholds, tmp_path, capsys):
    loose, strict = two_thresholds
    main(["report", str(loose), str(strict), "--out", str(tmp_path)])
    text = (tmp_path / "report.md").read_text()
    assert f"{SQUARES} [final, no size limit, MOT any overlap]" in text
    assert f"{SQUARES} [final, no size limit, MOT IoU 0.5]" in text
    assert "scored in more than one way" in text
    cells = report.merge_runs([report.load_run(loose), report.load_run(strict)])
    assert len(cells) == 2  # before: the later run's cell replaced the earlier one


def test_cells_from_before_the_field_take_their_runs_threshold(two_thresholds):
    loose, strict = two_thresholds
    documents = [report.load_run(loose), report.load_run(strict)]
    for document in documents:  # as results.json was written before cells had it
        for row in document["cells"]:
            del row["mot_threshold"]
    cells = report.merge_runs(documents)
    assert sorted(c["mot_threshold"] for c in cells) == [1e-7, 0.5]


def test_a_merge_names_the_cell_it_replaces(two_thresholds):
    loose, _ = two_thresholds
    documents = [report.load_run(loose), report.load_run(loose)]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cells = report.merge_runs(documents, ["first", "second"])
    assert len(cells) == 1
    (warning,) = caught
    assert "fd on squares-0" in str(warning.message)
    assert "first and second" in str(warning.message)


def test_a_sequence_shorter_than_the_warm_up_warns_and_stars_nobody(tmp_path, capsys):
    # MOG2 and KNN decide nothing in their first 10 frames: on 8 frames both score 0
    main(
        [
            "run", "--methods", "mog2,knn", "--datasets",
            "synthetic-squares:frames=8,size=64,squares=2", "--out", str(tmp_path),
        ]
    )  # fmt: skip
    captured = capsys.readouterr()
    assert "mog2 on squares-0: no decision in any of its 8 frames" in captured.err
    printed = captured.out
    table = printed[printed.index("method x dataset") :]
    assert "0.000*" not in table  # a tie of zeros is nobody's best
    assert "scoring final, no size limit, MOT any overlap" in table


def test_evaluate_on_a_dataset_spec_counts_what_run_counted(tmp_path, capsys):
    # the synthetic-viso scene has a 35 px size limit of its own: run applies it, and
    # so does evaluate given the same dataset (a plain path counts every box)
    data = "synthetic-viso:frames=12,size=128"
    main(["run", "--methods", "fd", "--datasets", data, "--out", str(tmp_path)])
    document = json.loads((tmp_path / "results.json").read_text())
    (cell,) = document["cells"]
    (folder,) = (tmp_path / "tracks" / "fd").iterdir()
    capsys.readouterr()
    main(["evaluate", "--gt", data, "--pred", str(folder), "--json"])
    scored = json.loads(capsys.readouterr().out)["sequences"][cell["sequence"]]
    assert (scored["tp"], scored["fp"], scored["fn"]) == (cell["tp"], cell["fp"], cell["fn"])
    assert scored["mota"] == pytest.approx(cell["mota"])
    assert scored["hota"] == pytest.approx(cell["hota"])


def test_where_f1_and_hota_name_different_winners_it_is_said():
    from spot_framework.results import rankings_disagree

    lines = [
        {"method": "a", "dataset": "d", "protocol": "final", "f1": 0.9, "hota": 0.3},
        {"method": "b", "dataset": "d", "protocol": "final", "f1": 0.8, "hota": 0.4},
        {"method": "a", "dataset": "e", "protocol": "final", "f1": 0.9, "hota": 0.5},
        {"method": "b", "dataset": "e", "protocol": "final", "f1": 0.8, "hota": 0.4},
    ]
    (note,) = rankings_disagree(lines)
    assert note.startswith("d: F1 ranks a first") and "HOTA ranks b first" in note
    # a dataset scored two ways is two comparisons, never one
    other = [dict(row, protocol="iou:0.5") for row in lines[:1]]
    assert len(rankings_disagree([*lines, *other])) == 1
