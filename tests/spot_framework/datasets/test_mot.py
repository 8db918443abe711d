"""MOTChallenge files, on the real VISO ground truth and on hand-made quirks."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from spot_framework.datasets.mot import MotFormatWarning, read_mot_file, write_mot_file
from spot_framework.errors import DataError

DATA = Path(__file__).parents[2] / "data" / "viso-gt"


def test_real_viso_car_001_counts():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        truth = read_mot_file(DATA / "car-001" / "gt" / "gt.txt", frame_size=(1024, 1024))
    assert truth.num_frames == 260
    assert truth.track_ids.size == 186
    # 31,846 rows, of which 10 have zero width or height
    assert len(truth) == 31836
    messages = [str(w.message) for w in caught if issubclass(w.category, MotFormatWarning)]
    assert any("dropped 10 boxes with zero width or height" in m for m in messages)
    assert any("clipped 38 boxes" in m for m in messages)
    assert truth.xyxy[:, 2].max() <= 1024


def test_first_line_is_data_not_a_header():
    truth = read_mot_file(DATA / "car-001" / "gt" / "gt.txt")
    first = truth.for_frame(0)
    assert 1 in first.ids.tolist()
    box = first.xyxy[first.ids.tolist().index(1)]
    assert box.tolist() == [582, 24, 588, 33]  # 1,1,582,24,6,9 in the file


def test_nine_column_rows():
    truth = read_mot_file(DATA / "test-002" / "gt" / "gt.txt", frame_size=(1024, 1024))
    assert truth.num_frames == 326
    assert truth.track_ids.size == 89


def write(tmp_path, text):
    path = tmp_path / "gt.txt"
    path.write_text(text)
    return path


def test_frames_without_boxes_and_six_columns(tmp_path):
    truth = read_mot_file(write(tmp_path, "1,1,0,0,4,4\n3,1,2,2,4,4\n"), num_frames=4)
    assert [len(truth.for_frame(i)) for i in range(4)] == [1, 0, 1, 0]


def test_zero_based_file_is_rejected_with_a_clear_message(tmp_path):
    path = write(tmp_path, "1,1,0,0,4,4\n0,2,0,0,4,4\n")
    with pytest.raises(DataError, match=r"gt.txt:2: frame 0: .*numbered from 1.*0-based"):
        read_mot_file(path)
    assert read_mot_file(path, zero_based=True).num_frames == 2


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1,1,0,0,4\n", r"gt.txt:1: 5 columns, need at least 6"),
        ("1,1,0,0,4,4\n2,x,0,0,4,4\n", r"gt.txt:2: non-numeric field 'x'"),
        ("1,1,0,0,-4,4\n", r"gt.txt:1: negative, infinite or NaN box size"),
        ("1,1,0,0,nan,4\n", r"gt.txt:1: negative, infinite or NaN box size"),
        ("1,1,0,0,4,4\n1,1,5,5,4,4\n", r"gt.txt:2: id 1 appears twice in frame 1"),
    ],
)
def test_malformed_lines_name_file_and_line(tmp_path, text, message):
    with pytest.raises(DataError, match=message):
        read_mot_file(write(tmp_path, text))


def test_zero_confidence_rows_are_ignored(tmp_path):
    truth = read_mot_file(write(tmp_path, "1,1,0,0,4,4,1\n1,2,9,9,4,4,0\n"))
    assert truth.ids.tolist() == [1]


def test_write_then_read_round_trips(tmp_path):
    frames = np.array([0, 0, 2])
    ids = np.array([1, 2, 1])
    boxes = np.array([[0, 0, 4, 5], [10, 10, 12, 13.5], [1, 1, 5, 6]], float)
    write_mot_file(tmp_path / "out.txt", frames, ids, boxes)
    truth = read_mot_file(tmp_path / "out.txt")
    assert truth.frames.tolist() == [0, 0, 2]
    assert np.allclose(truth.xyxy, boxes)
    line = (tmp_path / "out.txt").read_text().splitlines()[0]
    assert line == "1,1,0,0,4,5,1,-1,-1,-1"


def test_frame_numbers_too_large_are_printed_as_written(tmp_path):
    path = write(tmp_path, "1,1,0,0,4,4\n1e20,2,0,0,4,4\n")
    with pytest.raises(DataError, match=r"gt.txt:2: frame 1e20 is too large"):
        read_mot_file(path)


def test_the_zero_based_hint_is_one_a_command_line_user_can_follow(tmp_path):
    path = write(tmp_path, "0,2,0,0,4,4\n")
    with pytest.raises(DataError, match=r"add 1 to its frames \(from Python"):
        read_mot_file(path)
