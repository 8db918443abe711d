"""VISO, MOTChallenge, CVAT, video and image-folder loaders on small generated data."""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from spot_framework.datasets import open_dataset
from spot_framework.datasets.loaders import FrameReadWarning
from spot_framework.errors import DataError, UsageError

DATA = Path(__file__).parents[2] / "data" / "viso-gt"


def make_frames(folder: Path, count: int, size=(32, 40), start: int = 1) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    for i in range(count):
        image = rng.integers(0, 255, (*size, 3), dtype=np.uint8)
        cv2.imwrite(str(folder / f"{i + start:06d}.jpg"), image)


def make_viso_root(root: Path, videos=("003", "004")) -> Path:
    for video in videos:
        sequence = root / "mot" / "car" / video
        make_frames(sequence / "img", 3)
        (sequence / "gt").mkdir(parents=True)
        (sequence / "gt" / "gt.txt").write_text("1,1,2,2,4,4,1,-1,-1,-1\n3,1,4,4,4,4,1,-1,-1,-1\n")
    return root


def test_viso_root_selects_videos(tmp_path):
    root = make_viso_root(tmp_path / "VISO")
    sequences = list(open_dataset(f"viso:{root}").sequences())
    assert [s.name for s in sequences] == ["car-003", "car-004"]
    assert sequences[0].max_target_size == 35.0
    assert sequences[0].num_frames == 3
    assert len(sequences[0].ground_truth) == 2
    one = list(open_dataset(f"viso:{root}:videos=4").sequences())
    assert [s.name for s in one] == ["car-004"]
    with pytest.raises(UsageError, match="VISO videos 005, 006, 007, 008, 009 are not in"):
        open_dataset(f"viso:{root}:videos=thesis")


def test_viso_single_sequence_honours_imdir(tmp_path):
    sequence = tmp_path / "008"
    shutil.copytree(DATA / "test-008", sequence)
    make_frames(sequence / "img1", 4, size=(64, 64))
    # the real seqinfo.ini, its length and size made those of these frames
    ini = sequence / "seqinfo.ini"
    text = ini.read_text().replace("seqLength=326", "seqLength=4")
    ini.write_text(
        text.replace("imWidth=1024", "imWidth=64").replace("imHeight=1024", "imHeight=64")
    )
    (only,) = open_dataset(f"viso:{sequence}").sequences()
    assert only.num_frames == 4
    assert only.size == (64, 64)
    assert [f.index for f in only.frames()] == [0, 1, 2, 3]


def test_mot_layout(tmp_path):
    sequence = tmp_path / "train" / "SEQ-01"
    make_frames(sequence / "img1", 3)
    (sequence / "seqinfo.ini").write_text("[Sequence]\nname=SEQ-01\nimDir=img1\nframeRate=25\n")
    (sequence / "gt").mkdir()
    (sequence / "gt" / "gt.txt").write_text("1,1,1,1,3,3,1,1,1\n2,1,2,2,3,3,0,1,1\n")
    (only,) = open_dataset(f"mot:{tmp_path / 'train'}").sequences()
    assert only.fps == 25.0
    assert len(only.ground_truth) == 1  # the conf-0 row is ignored


def test_missing_path_and_empty_folder(tmp_path):
    with pytest.raises(DataError, match="no such"):
        open_dataset(f"images:{tmp_path / 'nope'}")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match="no images"):
        open_dataset(f"images:{tmp_path / 'empty'}")


def test_unreadable_frame_stops_or_is_skipped(tmp_path):
    make_frames(tmp_path / "f", 3)
    (tmp_path / "f" / "000002.jpg").write_bytes(b"\xff\xd8\xff truncated")
    (sequence,) = open_dataset(f"images:{tmp_path / 'f'}").sequences()
    with pytest.raises(DataError, match=r"000002.jpg: unreadable or truncated image \(frame 2\)"):
        list(sequence.frames())
    (sequence,) = open_dataset(f"images:{tmp_path / 'f'}:on_error=skip").sequences()
    with pytest.warns(FrameReadWarning, match="000002.jpg"):
        indices = [f.index for f in sequence.frames()]
    assert indices == [0, 2]  # the gap is visible in the indices, never silent


def test_frames_of_different_sizes(tmp_path):
    make_frames(tmp_path / "f", 2)
    make_frames(tmp_path / "f", 1, size=(20, 20), start=3)
    (sequence,) = open_dataset(f"images:{tmp_path / 'f'}").sequences()
    with pytest.raises(DataError, match=r"000003.jpg: frame 3 is 20x20, .* 40x32"):
        list(sequence.frames())


def test_video_file(tmp_path):
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (48, 32))
    for i in range(5):
        writer.write(np.full((32, 48, 3), i * 40, np.uint8))
    writer.release()
    (sequence,) = open_dataset(f"video:{path}").sequences()
    assert sequence.num_frames == 5 and sequence.size == (32, 48)
    frames = list(sequence.frames())
    assert len(frames) == 5 and sequence.ground_truth is None


CVAT = """<?xml version="1.0" encoding="utf-8"?>
<annotations>
  <version>1.1</version>
  <meta><task><size>6</size></task></meta>
  <track id="0" label="baboon">
    <box frame="0" outside="0" occluded="0" xtl="1" ytl="1" xbr="9" ybr="9"/>
    <box frame="1" outside="0" occluded="1" xtl="2" ytl="1" xbr="10" ybr="9"/>
    <box frame="2" outside="1" occluded="0" xtl="3" ytl="1" xbr="11" ybr="9"/>
    <box frame="3" outside="0" occluded="0" xtl="20" ytl="1" xbr="28" ybr="9"/>
  </track>
  <track id="1" label="baboon">
    <box frame="1" outside="0" occluded="0" xtl="30" ytl="20" xbr="38" ybr="28"/>
    <box frame="2" outside="0" occluded="0" xtl="30" ytl="20" xbr="38" ybr="28"/>
  </track>
</annotations>
"""


def test_cvat_tracks_outside_occluded_and_renumbering(tmp_path):
    (tmp_path / "baboons.xml").write_text(CVAT)
    make_frames(tmp_path / "frames", 6)
    (sequence,) = open_dataset(f"cvat:{tmp_path}").sequences()
    truth = sequence.ground_truth
    assert sequence.max_target_size == 55.0
    assert truth.num_frames == 6
    assert len(truth.for_frame(2)) == 1  # track 0 is outside in frame 3
    (dropped,) = open_dataset(f"cvat:{tmp_path}:drop_occluded=true").sequences()
    assert len(dropped.ground_truth.for_frame(1)) == 1
    (cut,) = open_dataset(f"cvat:{tmp_path}:first=2,last=4").sequences()
    assert cut.num_frames == 3
    assert cut.ground_truth.for_frame(0).ids.tolist() == [0, 1]  # old frame 2 is now 1
    (moving,) = open_dataset(f"cvat:{tmp_path}:moving_only=true").sequences()
    assert 1 not in moving.ground_truth.ids.tolist()  # track 1 never moves


def test_a_file_that_is_not_cvat(tmp_path):
    (tmp_path / "x.xml").write_text("<svg><rect/></svg>")
    make_frames(tmp_path / "frames", 2)
    with pytest.raises(DataError, match=r"x.xml: not a CVAT annotation file \(root element <svg>"):
        open_dataset(f"cvat:{tmp_path}")
    (tmp_path / "x.xml").write_text("<annotations><track")
    with pytest.raises(DataError, match="not well-formed XML"):
        open_dataset(f"cvat:{tmp_path}")


@pytest.mark.parametrize("kind", ["viso", "mot", "cvat", "video", "images"])
def test_a_loader_without_its_path_says_what_it_needs(kind):
    with pytest.raises(UsageError, match=rf"{kind} needs a path: {kind}:"):
        open_dataset(kind)


def test_an_empty_viso_root_is_an_error_naming_the_layout(tmp_path):
    (tmp_path / "VISO").mkdir()
    with pytest.raises(DataError, match=r"VISO: no video folders; a VISO root holds mot/car/NNN"):
        list(open_dataset(f"viso:{tmp_path / 'VISO'}").sequences())


def test_hidden_folders_of_a_viso_root_are_skipped_with_a_note(tmp_path):
    root = make_viso_root(tmp_path / "VISO", videos=("003",))
    (root / "mot" / "car" / ".ipynb_checkpoints").mkdir()
    with pytest.warns(UserWarning, match=r"skipped hidden folders \.ipynb_checkpoints"):
        sequences = list(open_dataset(f"viso:{root}").sequences())
    assert [s.name for s in sequences] == ["car-003"]


def test_an_image_folder_outside_the_sequence_is_refused(tmp_path):
    outside = tmp_path / "elsewhere"
    make_frames(outside, 2)
    sequence = tmp_path / "data" / "SEQ"
    make_frames(sequence / "img1", 2)
    (sequence / "seqinfo.ini").write_text("[Sequence]\nimDir=../../elsewhere\n")
    with pytest.raises(DataError, match=r"imDir '../../elsewhere' leads out of the sequence"):
        list(open_dataset(f"mot:{sequence}").sequences())


def test_a_file_that_is_not_a_video_is_refused(tmp_path):
    (tmp_path / "notes.txt").write_text("a text file FFmpeg would render as 23 frames\n")
    with pytest.raises(DataError, match=r"notes.txt: not a video file; video: reads"):
        open_dataset(f"video:{tmp_path / 'notes.txt'}")
    make_frames(tmp_path / "f", 1)
    (image,) = (tmp_path / "f").iterdir()
    with pytest.raises(DataError, match=r"not a video file \(an image: use images:FOLDER\)"):
        open_dataset(f"video:{image}")
