"""spot-bench evaluate reproduces motmetrics' own expected values and TrackEval's HOTA."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from spot_framework.cli import main
from spot_framework.errors import DataError
from spot_framework.evaluation.boxes import evaluate
from spot_framework.scoring.sequence import SCORE_KEYS as KEYS
from spot_framework.scoring.sequence import SequenceScorer

DATA = Path(__file__).parents[2] / "data"

# motmetrics' test suite (test_metrics.py, distth=0.5), the values its maintainers assert
EXPECTED = {
    "TUD-Campus": dict(
        idf1=0.557659,
        idp=0.729730,
        idr=0.451253,
        recall=0.582173,
        precision=0.941441,
        gt=8,
        mt=1,
        pt=6,
        ml=1,
        fp=13,
        fn=150,
        idsw=7,
        frag=7,
        mota=0.526462,
        motp=0.277201,
    ),
    "TUD-Stadtmitte": dict(
        idf1=0.644619,
        idp=0.819760,
        idr=0.531142,
        recall=0.608997,
        precision=0.939920,
        gt=10,
        mt=5,
        pt=4,
        ml=1,
        fp=45,
        fn=452,
        idsw=7,
        frag=6,
        mota=0.564014,
        motp=0.345904,
    ),
}


def run_json(capsys, *args):
    main(list(args))
    return json.loads(capsys.readouterr().out)


def test_final_never_counts_more_hits_than_detections():
    folder = DATA / "motmetrics" / "TUD-Campus"
    row = evaluate(folder / "gt.txt", folder / "test.txt", mot_threshold=0.5)["combined"]
    # 222 predicted boxes, 359 ground-truth boxes, each predicted box on some object
    assert (row["tp"], row["fp"], row["fn"]) == (222, 0, 137)


@pytest.mark.parametrize("name", list(EXPECTED))
def test_motmetrics_expected_values(capsys, name):
    folder = DATA / "motmetrics" / name
    report = run_json(
        capsys,
        "evaluate",
        "--gt",
        str(folder / "gt.txt"),
        "--pred",
        str(folder / "test.txt"),
        "--mot-threshold",
        "0.5",
        "--protocol",
        "iou:0.5",
        "--json",
    )
    (row,) = report["sequences"].values()
    want = EXPECTED[name]
    for key in ("idf1", "idp", "idr", "mota", "motp"):
        assert row[key] == pytest.approx(want[key], abs=1e-3), key
    assert row["mot_recall"] == pytest.approx(want["recall"], abs=1e-3)
    assert row["mot_precision"] == pytest.approx(want["precision"], abs=1e-3)
    for key in ("mt", "pt", "ml", "idsw", "frag"):
        assert row[key] == want[key], key
    assert row["mt"] + row["pt"] + row["ml"] == want["gt"]
    assert row["mot_fp"] == want["fp"] and row["mot_fn"] == want["fn"]
    # the iou:0.5 detection protocol agrees with the MOT matching on FP and FN here
    assert row["fp"] == want["fp"] and row["fn"] == want["fn"]
    assert set(KEYS) <= set(row)


GOLDEN = json.loads((DATA / "hota" / "golden.json").read_text())
HOTA_CASES = {
    "TUD-Campus": (DATA / "motmetrics/TUD-Campus/gt.txt", DATA / "motmetrics/TUD-Campus/test.txt"),
    "TUD-Stadtmitte": (
        DATA / "motmetrics/TUD-Stadtmitte/gt.txt",
        DATA / "motmetrics/TUD-Stadtmitte/test.txt",
    ),
    "small-objects": (DATA / "hota/small_gt.txt", DATA / "hota/small_pred.txt"),
    "noisy": (DATA / "hota/noisy_gt.txt", DATA / "hota/noisy_pred.txt"),
}
# ours -> TrackEval's name, and how ours reads: motp is 1 - TrackEval's MOTP (lower better)
TRACKEVAL_NAMES = {
    "hota": "HOTA",
    "deta": "DetA",
    "assa": "AssA",
    "loca": "LocA",
    "hota0": "HOTA(0)",
    "mota": "MOTA",
    "motp_iou": "MOTP",
    "mot_fp": "CLR_FP",
    "mot_fn": "CLR_FN",
    "idsw": "IDSW",
    "mt": "MT",
    "pt": "PT",
    "ml": "ML",
    "frag": "Frag",
    "idf1": "IDF1",
    "idp": "IDP",
    "idr": "IDR",
    "idtp": "IDTP",
    "idfp": "IDFP",
    "idfn": "IDFN",
}


def assert_trackeval(row, want):
    for ours, theirs in TRACKEVAL_NAMES.items():
        assert row[ours] == pytest.approx(want[theirs], abs=1e-9), ours
    assert row["motp"] == pytest.approx(1 - want["MOTP"], abs=1e-9)


@pytest.mark.parametrize("name", list(HOTA_CASES))
def test_every_tracking_metric_matches_trackeval(name):
    gt, pred = HOTA_CASES[name]
    row = next(iter(evaluate(gt, pred, mot_threshold=0.5)["sequences"].values()))
    assert_trackeval(row, GOLDEN["sequences"][name])


def test_the_dataset_line_combines_as_trackevals_combined_row(tmp_path):
    gts, preds = tmp_path / "gt", tmp_path / "pred"
    preds.mkdir()
    for name, (gt, pred) in HOTA_CASES.items():
        (gts / name / "gt").mkdir(parents=True)
        (gts / name / "gt" / "gt.txt").write_text(gt.read_text())
        (preds / f"{name}.txt").write_text(pred.read_text())
    report = evaluate(gts, preds, mot_threshold=0.5)
    assert sorted(report["sequences"]) == sorted(HOTA_CASES)
    assert_trackeval(report["combined"], GOLDEN["combined"])
    # summed, then divided: not the mean of the sequences' values
    mean_mota = np.mean([r["mota"] for r in report["sequences"].values()])
    assert abs(report["combined"]["mota"] - mean_mota) > 0.01


def test_perfect_predictions_score_one(tmp_path):
    gt = DATA / "hota" / "small_gt.txt"
    row = next(iter(evaluate(gt, gt, max_size=35)["sequences"].values()))
    for key in ("precision", "recall", "f1", "mota", "idf1", "hota"):
        assert row[key] == pytest.approx(1.0), key


def layout(tmp_path, truth: str, predictions: dict[str, str]):
    """A ground-truth folder of sequences a and b (MOTChallenge), and a folder of
    prediction files by name."""
    gts, preds = tmp_path / "gt", tmp_path / "pred"
    for name in ("a", "b"):
        (gts / name / "gt").mkdir(parents=True)
        (gts / name / "gt" / "gt.txt").write_text(truth)
    preds.mkdir()
    for name, text in predictions.items():
        (preds / f"{name}.txt").write_text(text)
    return gts, preds


def test_directories_matched_by_name_and_combined(tmp_path):
    truth, found = "1,1,0,0,4,4,1\n2,1,1,0,4,4,1\n", "1,7,0,0,4,4,1\n2,7,1,0,4,4,1\n"
    gts, preds = layout(tmp_path, truth, {"a": found, "b": ""})  # b empty: all missed
    report = evaluate(gts, preds)
    assert report["sequences"]["a"]["tp"] == 2
    assert report["sequences"]["b"]["fn"] == 2 and report["sequences"]["b"]["tp"] == 0
    combined = report["combined"]
    assert combined["tp"] == 2 and combined["fn"] == 2
    assert combined["recall"] == pytest.approx(0.5)
    assert combined["mean_recall"] == pytest.approx(0.5)


def test_unmatched_files_on_either_side_are_named(tmp_path):
    box = "1,7,0,0,4,4,1\n"
    # no prediction for b; one for c, which has no sequence (before: dropped silently)
    gts, preds = layout(tmp_path, "1,1,0,0,4,4,1\n", {"a": box, "c": box})
    with pytest.warns(UserWarning) as caught:
        report = evaluate(gts, preds)
    messages = [str(w.message) for w in caught]
    assert any("c.txt: no ground-truth sequence 'c'" in m for m in messages)
    assert any(m.startswith("b: no prediction file") for m in messages)
    assert sorted(report["sequences"]) == ["a", "b"]


def test_predictions_outside_the_ground_truth_are_false_positives(tmp_path):
    (tmp_path / "gt.txt").write_text("1,1,0,0,4,4,1\n2,1,0,0,4,4,1\n")
    (tmp_path / "pred.txt").write_text("1,1,0,0,4,4,1\n5,1,0,0,4,4,1\n")
    with pytest.warns(UserWarning, match=r"pred.txt:2: 1 boxes in frames past the sequence's 2"):
        report = evaluate(tmp_path / "gt.txt", tmp_path / "pred.txt")
    row = report["combined"]
    assert row["tp"] == 1 and row["fp"] == 1 and row["fn"] == 1


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("1,1,0,0,4\n", "columns"),
        ("1,1,a,0,4,4\n", "non-numeric"),
        ("1,1,0,0,-1,4\n", "negative"),
        ("1,1,0,0,4,4\n1,1,0,0,4,4\n", "appears twice"),
    ],
)
def test_bad_prediction_files_exit_nonzero_with_file_and_line(tmp_path, capsys, content, message):
    (tmp_path / "gt.txt").write_text("1,1,0,0,4,4,1\n")
    (tmp_path / "pred.txt").write_text(content)
    with pytest.raises(SystemExit) as exit_:
        main(["evaluate", "--gt", str(tmp_path / "gt.txt"), "--pred", str(tmp_path / "pred.txt")])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "pred.txt:" in err and message in err and "Traceback" not in err


def test_scorer_counts_warm_up_frames_as_misses():
    scorer = SequenceScorer(protocol="final")
    box = np.array([[0, 0, 4, 4.0]])
    scorer.update(np.array([1]), box, np.zeros(0, np.int64), np.zeros((0, 4)))
    scorer.update(np.array([1]), box, np.array([3]), box)
    row = scorer.result()
    assert (row["tp"], row["fn"], row["fp"]) == (1, 1, 0)


def test_missing_files_are_usage_errors_and_bad_gt_a_data_error(tmp_path):
    from spot_framework.errors import UsageError

    with pytest.raises(UsageError, match="nope.txt: no such prediction file"):
        evaluate(DATA / "motmetrics" / "TUD-Campus" / "gt.txt", DATA / "nope.txt")
    (tmp_path / "gt.txt").write_text("1,1,0,0,4,4,1\n2,1,0,0,x,4,1\n")
    with pytest.raises(DataError, match=r"gt.txt:2: non-numeric field 'x'"):
        evaluate(tmp_path / "gt.txt", tmp_path / "gt.txt")


def test_shuffling_rows_never_changes_any_score(tmp_path):
    lines = (DATA / "hota" / "small_pred.txt").read_text().splitlines()
    rng = np.random.default_rng(0)
    (tmp_path / "shuffled.txt").write_text("\n".join(rng.permutation(lines)) + "\n")
    gt = DATA / "hota" / "small_gt.txt"
    a = next(iter(evaluate(gt, DATA / "hota" / "small_pred.txt")["sequences"].values()))
    b = next(iter(evaluate(gt, tmp_path / "shuffled.txt")["sequences"].values()))
    for key in KEYS:
        assert a[key] == pytest.approx(b[key], abs=1e-12), key


def test_clear_and_identity_agree_with_motmetrics_accumulator_on_a_noisy_sequence():
    import warnings

    import motmetrics as mm

    from spot_framework.datasets.mot import read_mot_file
    from spot_framework.geometry import iou_matrix

    gt_path, pred_path = HOTA_CASES["noisy"]
    truth = read_mot_file(gt_path)
    predictions = read_mot_file(pred_path, ignore_zero_confidence=False)
    accumulator = mm.MOTAccumulator(auto_id=True)
    for index in range(max(truth.num_frames, predictions.num_frames)):
        g, p = truth.for_frame(index), predictions.for_frame(index)
        iou = iou_matrix(g.xyxy, p.xyxy)
        distance = np.where(iou >= 0.5, 1 - iou, np.nan)
        accumulator.update(g.ids.tolist(), p.ids.tolist(), distance)
    names = {
        "mota": "mota",
        "motp": "motp",
        "idf1": "idf1",
        "idp": "idp",
        "idr": "idr",
        "idsw": "num_switches",
        "mt": "mostly_tracked",
        "pt": "partially_tracked",
        "ml": "mostly_lost",
        "mot_fp": "num_false_positives",
        "mot_fn": "num_misses",
        "frag": "num_fragmentations",
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pandas deprecations inside motmetrics
        theirs = mm.metrics.create().compute(accumulator, metrics=list(names.values()))
    row = next(iter(evaluate(gt_path, pred_path, mot_threshold=0.5)["sequences"].values()))
    for ours, name in names.items():
        if ours != "frag":
            assert row[ours] == pytest.approx(float(theirs[name].iloc[0]), abs=1e-9), ours
    # Frag follows TrackEval: a frame without any prediction (three here) breaks no
    # track, where motmetrics counts a fragment across it
    assert (row["frag"], int(theirs["num_fragmentations"].iloc[0])) == (90, 99)


def _noisy_files(tmp_path, *, predicted_ids: int, far_frame: int | None = None):
    """Ten objects over 40 frames, and ``predicted_ids`` one-box tracks, some on them."""
    rng = np.random.default_rng(3)
    truth = [f"{t},{k},{20 * k},{2 * t},6,6,1" for t in range(1, 41) for k in range(1, 11)]
    if far_frame is not None:
        truth.append(f"{far_frame},1,0,0,6,6,1")
    boxes = [
        f"{rng.integers(1, 41)},{i},{rng.integers(0, 200)},{rng.integers(0, 80)},6,6,1"
        for i in range(1, predicted_ids + 1)
    ]
    (tmp_path / "gt.txt").write_text("\n".join(truth) + "\n")
    (tmp_path / "pred.txt").write_text("\n".join(boxes) + "\n")
    return tmp_path / "gt.txt", tmp_path / "pred.txt"


def test_scoring_memory_follows_the_boxes_not_the_number_of_ids(tmp_path):
    import tracemalloc

    gt, pred = _noisy_files(tmp_path, predicted_ids=6000)
    tracemalloc.start()
    row = evaluate(gt, pred)["combined"]
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    # a (ids x ids) matrix of 6,010 ids would be 289 MB; the boxes are a few hundred kB
    assert peak < 40 * 2**20, f"{peak / 2**20:.0f} MB"
    assert row["idtp"] + row["idfn"] == 400 and row["idtp"] + row["idfp"] == 6000


def test_evaluate_visits_only_frames_with_rows(tmp_path, monkeypatch):
    gt, pred = _noisy_files(tmp_path, predicted_ids=50, far_frame=200_000)
    visited: list[int] = []
    update = SequenceScorer.update

    def counted(self, *args):
        visited.append(1)
        return update(self, *args)

    monkeypatch.setattr(SequenceScorer, "update", counted)
    row = next(iter(evaluate(gt, pred)["sequences"].values()))
    assert len(visited) == 41 and row["frames"] == 200_000 and row["fn"] >= 1
