import numpy as np
import pytest

from spot_framework.types import Detections, Foreground, Frame, Motion, Tracks


def test_detections_validate_shape_and_order():
    with pytest.raises(ValueError, match=r"\(N, 4\)"):
        Detections(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="x2 >= x1"):
        Detections(np.array([[5, 0, 2, 4]]))
    with pytest.raises(ValueError, match="scores"):
        Detections(np.zeros((2, 4)), scores=np.zeros(3))
    boxes = Detections(np.array([[0, 0, 2, 3], [1, 1, 5, 5]]), scores=np.array([0.1, 0.9]))
    assert len(boxes) == 2
    assert boxes[1].xyxy.tolist() == [[1, 1, 5, 5]]
    assert boxes[np.array([False, True])].scores.tolist() == [0.9]
    assert boxes.wh.tolist() == [[2, 3], [4, 4]]
    assert len(Detections.empty()) == 0


def test_arrays_are_read_only():
    boxes = Detections(np.array([[0.0, 0, 2, 3]]))
    with pytest.raises(ValueError):
        boxes.xyxy[0, 0] = 9


def test_tracks_need_unique_ids():
    with pytest.raises(ValueError, match="unique"):
        Tracks(np.zeros((2, 4)), np.array([3, 3]))
    tracks = Tracks(np.array([[0, 0, 1, 1], [2, 2, 3, 3]]), np.array([7, 8]))
    assert tracks[0].ids.tolist() == [7]
    assert len(Tracks.empty()) == 0


def test_frame_checks_dtype_and_shape():
    with pytest.raises(ValueError, match="uint8"):
        Frame(0, np.zeros((4, 4), dtype=np.float32))
    with pytest.raises(ValueError, match=r"\(H, W\)"):
        Frame(0, np.zeros((4,), dtype=np.uint8))
    assert Frame.empty(3, 5).size == (3, 5)


def test_motion_falls_back_to_identity_beyond_what_was_estimated():
    shift = np.array([[1, 0, 2.0], [0, 1, -1], [0, 0, 1]])
    motion = Motion(shift[None], np.array([True]))
    assert np.array_equal(motion.to_current(1), shift)
    assert np.array_equal(motion.to_current(3), np.eye(3))
    assert len(Motion.empty()) == 0
    with pytest.raises(ValueError, match="flags"):
        Motion(np.zeros((2, 3, 3)), np.array([True]))


def test_foreground_empty_is_not_ready():
    assert not Foreground.empty(4, 4).ready
    assert Foreground.from_mask(np.zeros((4, 4))).ready
