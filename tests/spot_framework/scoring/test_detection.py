"""The thesis's detection protocols on hand-worked frames."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from spot_framework.scoring.detection import DetectionCounts, count_frame

GT = np.array([[0, 0, 4, 4], [10, 0, 14, 4], [20, 0, 24, 4]], dtype=float)
BIG = np.array([[0, 0, 40, 40]], dtype=float)  # one box over all three


def test_one_big_box_over_three_ground_truth_boxes():
    assert count_frame(GT, BIG, protocol="problem1") == DetectionCounts(tp=3, fp=0, fn=0)
    assert count_frame(GT, BIG, protocol="problem2", max_size=35) == DetectionCounts(0, 1, 3)
    assert count_frame(GT, BIG, protocol="final", max_size=35) == DetectionCounts(0, 1, 3)
    # one-to-one: one blob over three objects is one hit and two misses, never three hits
    assert count_frame(GT, BIG, protocol="final") == DetectionCounts(1, 0, 2)


def test_two_detections_on_one_box():
    truth = GT[:1]
    two = np.array([[0, 0, 4, 4], [2, 2, 5, 5]], dtype=float)
    assert count_frame(truth, two, protocol="problem1") == DetectionCounts(2, 0, 0)
    # final: only the larger IoU counts, the other is a false positive
    assert count_frame(truth, two, protocol="final") == DetectionCounts(1, 1, 0)


def test_final_takes_pairs_in_decreasing_iou_once_each():
    truth = np.array([[0, 0, 4, 4], [3, 0, 7, 4]], float)
    # d0 covers box 0 exactly (IoU 1) and touches box 1 (4/28); d1 overlaps box 0 only (1/4)
    dets = np.array([[0, 0, 4, 4], [0, 0, 1, 4]], float)
    # (box 0, d0) is taken first; box 0 and d0 are then used, so box 1 is missed and
    # d1 is a false positive (greedy by IoU, as the thesis's scorer; not a maximum matching)
    assert count_frame(truth, dets, protocol="final") == DetectionCounts(1, 1, 1)
    # one box over both objects (IoU 0.5 with each) is one hit, not two
    lone = np.array([[1, 0, 6, 4]], float)
    assert count_frame(truth, lone, protocol="final") == DetectionCounts(1, 0, 1)


def test_oversized_detection_is_false_positive():
    truth = GT[:1]
    wide = np.array([[0, 0, 36, 3]], dtype=float)
    assert count_frame(truth, wide, protocol="problem2", max_size=35) == DetectionCounts(0, 1, 1)
    assert count_frame(truth, wide, protocol="problem1", max_size=35) == DetectionCounts(1, 0, 0)


def test_empty_frames():
    none = np.zeros((0, 4))
    assert count_frame(GT, none) == DetectionCounts(0, 0, 3)
    assert count_frame(none, GT) == DetectionCounts(0, 3, 0)
    assert count_frame(none, none) == DetectionCounts(0, 0, 0)


def test_touching_is_not_overlapping():
    truth = GT[:1]
    beside = np.array([[4, 0, 8, 4]], dtype=float)  # shares an edge, no area
    assert count_frame(truth, beside) == DetectionCounts(0, 1, 1)


boxes = st.lists(
    st.tuples(st.integers(0, 30), st.integers(0, 30), st.integers(1, 10), st.integers(1, 10)),
    max_size=6,
).map(lambda b: np.array([[x, y, x + w, y + h] for x, y, w, h in b], float).reshape(-1, 4))


@given(boxes, boxes, st.randoms(use_true_random=False))
def test_shuffling_boxes_never_changes_counts(truth, detections, random):
    for protocol in ("problem1", "problem2", "final"):
        reference = count_frame(truth, detections, protocol=protocol, max_size=8)
        t, d = list(truth), list(detections)
        random.shuffle(t)
        random.shuffle(d)
        shuffled = count_frame(
            np.array(t).reshape(-1, 4), np.array(d).reshape(-1, 4), protocol=protocol, max_size=8
        )
        assert shuffled == reference


@given(boxes, boxes, st.randoms(use_true_random=False))
def test_final_is_one_to_one(truth, detections, random):
    for limit in (None, 8):
        counts = count_frame(truth, detections, protocol="final", max_size=limit)
        assert counts.tp <= min(len(truth), len(detections))
        assert counts.tp + counts.fp == len(detections)
        assert counts.tp + counts.fn == len(truth)
        # the same counts whichever order the rows come in (ties by box order)
        t, d = list(truth), list(detections)
        random.shuffle(t)
        random.shuffle(d)
        shuffled = np.array(t).reshape(-1, 4), np.array(d).reshape(-1, 4)
        assert count_frame(*shuffled, protocol="final", max_size=limit) == counts


@given(boxes)
def test_perfect_detections_score_one(truth):
    counts = count_frame(truth, truth, protocol="problem2", max_size=100)
    if len(truth):
        # identical boxes: every box is found; duplicates in truth may share detections
        assert counts.fn == 0
    final = count_frame(truth, truth, protocol="final", max_size=100)
    assert final.fn == 0


@given(boxes, boxes)
def test_removing_a_detection_never_raises_recall(truth, detections):
    full = count_frame(truth, detections, protocol="final", max_size=8)
    for drop in range(len(detections)):
        fewer = np.delete(detections, drop, axis=0)
        assert count_frame(truth, fewer, protocol="final", max_size=8).recall <= full.recall


def test_f1_of_counts():
    counts = DetectionCounts(tp=6, fp=2, fn=4)
    assert counts.precision == pytest.approx(0.75)
    assert counts.recall == pytest.approx(0.6)
    assert counts.f1 == pytest.approx(2 * 0.75 * 0.6 / 1.35)
    assert DetectionCounts().f1 == 0.0


def test_hungarian_protocols():
    truth = np.array([[0, 0, 10, 10], [20, 0, 30, 10]], float)
    dets = np.array([[1, 1, 11, 11], [0, 0, 30, 10]], float)
    # iou:0.5: only the first detection qualifies (IoU 0.68); the wide one has 0.33
    assert count_frame(truth, dets, protocol="iou:0.5") == DetectionCounts(1, 1, 1)
    # distance:5: centres (6,6) and (15,5): the first pairs with box 1 (1.4 px)
    assert count_frame(truth, dets, protocol="distance:5") == DetectionCounts(1, 1, 1)
    # distance:12: both can pair, one-to-one: the wide box goes to the second gt (10 px)
    assert count_frame(truth, dets, protocol="distance:12") == DetectionCounts(2, 0, 0)


def test_protocol_names_are_checked():
    from spot_framework.errors import UsageError
    from spot_framework.scoring.detection import parse_protocol

    assert parse_protocol("iou:0.5") == "iou:0.5"
    with pytest.raises(UsageError, match="unknown scoring protocol 'iou'"):
        parse_protocol("iou")
    with pytest.raises(UsageError, match=r"must be in \(0, 1\]"):
        parse_protocol("iou:2")


def test_pareto_front_and_ap_worked_example():
    from spot_framework.scoring.ap import average_precision, pareto_front

    # the worked example of docs/evaluation.md
    points = [(0.9, 0.2), (0.8, 0.5), (0.5, 0.5), (0.6, 0.7), (0.3, 0.9), (0.2, 0.6)]
    front = pareto_front(points)
    assert front.tolist() == [[0.9, 0.2], [0.8, 0.5], [0.6, 0.7], [0.3, 0.9]]
    assert average_precision(points) == pytest.approx(0.2 * 0.9 + 0.3 * 0.8 + 0.2 * 0.6 + 0.2 * 0.3)
    assert average_precision([]) == 0.0
    assert average_precision([(1.0, 1.0)]) == 1.0


@given(st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1)), min_size=1, max_size=30))
def test_front_points_are_not_dominated_and_ap_is_bounded(points):
    from spot_framework.scoring.ap import average_precision, pareto_front

    front = pareto_front(points)
    for p, r in front:
        assert not any((q >= p and s >= r) and (q > p or s > r) for q, s in points)
    assert 0.0 <= average_precision(points) <= 1.0
    # adding a point never lowers AP
    assert average_precision([*points, (0.5, 0.5)]) >= average_precision(points) - 1e-12


@given(boxes, boxes)
def test_iou_is_symmetric_and_in_unit_interval(a, b):
    from spot_framework.geometry import iou_matrix

    forward = iou_matrix(a, b)
    assert forward.shape == (len(a), len(b))
    assert np.allclose(forward, iou_matrix(b, a).T)
    assert np.all((forward >= 0) & (forward <= 1))
    if len(a):
        assert np.allclose(np.diag(iou_matrix(a, a)), 1.0)


@pytest.mark.parametrize("protocol", ["final", "problem1", "problem2", "iou:0.3", "distance:4"])
def test_the_boxes_marked_as_errors_are_the_ones_counted(protocol):
    from spot_framework.scoring.detection import frame_errors

    rng = np.random.default_rng(11)
    for _ in range(200):
        truth = _random_boxes(rng, int(rng.integers(0, 6)))
        detections = _random_boxes(rng, int(rng.integers(0, 7)))
        counts = count_frame(truth, detections, protocol=protocol, max_size=12)
        false, missed = frame_errors(truth, detections, protocol=protocol, max_size=12)
        assert (int(false.sum()), int(missed.sum())) == (counts.fp, counts.fn)
        # in the order the boxes were given: shuffling them shuffles the marks
        order = rng.permutation(len(detections))
        again, _ = frame_errors(truth, detections[order], protocol=protocol, max_size=12)
        assert int(again.sum()) == counts.fp


def _random_boxes(rng, count):
    corner = rng.uniform(0, 40, (count, 2))
    size = rng.uniform(2, 16, (count, 2))
    return np.round(np.hstack([corner, corner + size]))
