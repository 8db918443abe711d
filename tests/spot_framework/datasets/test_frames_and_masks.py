"""Frames and masks read natively: SBI2015's folders through the cdnet kind, any
frames-and-masks layout through the masks kind, and each fault named by its file."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from spot_framework.bench import run_cell
from spot_framework.datasets import open_dataset
from spot_framework.datasets.masks import RoiSizeWarning, TemporalRoiWarning
from spot_framework.errors import DataError, UsageError
from spot_framework.methods import load_method
from spot_framework.scoring.pixels import MOTION, UNKNOWN

H, W = 32, 40


def square(number: int) -> tuple[np.ndarray, np.ndarray]:
    """Frame ``number``'s image (a bright square moving right) and its 0/255 mask."""
    x = 2 + 2 * number
    image = np.full((H, W, 3), 80, np.uint8)
    image[8:16, x : x + 8] = 230
    mask = np.zeros((H, W), np.uint8)
    mask[8:16, x : x + 8] = MOTION
    return image, mask


def make_sbi(folder: Path, frames: int = 8, *, name_frames: str = "{video}_{n:06d}.png") -> Path:
    """SBI2015's layout: numbered from 0, masks as 3-channel PNGs (0, 170, 255), no
    ROI.bmp and no temporalROI.txt."""
    (folder / "input").mkdir(parents=True)
    (folder / "groundtruth").mkdir()
    for n in range(frames):
        image, mask = square(n)
        mask = mask.copy()
        mask[7, :] = np.where(mask[8] > 0, UNKNOWN, 0)  # an outline row above
        name = name_frames.format(video=folder.name, n=n)
        cv2.imwrite(str(folder / "input" / name), image)
        cv2.imwrite(str(folder / "groundtruth" / f"gt{n:06d}.png"), cv2.merge([mask] * 3))
    return folder


def make_lab(folder: Path, frames: int = 6, foreground: int = 1) -> Path:
    """A lab's layout: ``frames/0001.jpg`` and ``labels/frame_0001_gt.png`` with a
    foreground of 1."""
    (folder / "frames").mkdir(parents=True)
    (folder / "labels").mkdir()
    for n in range(1, frames + 1):
        image, mask = square(n)
        cv2.imwrite(str(folder / "frames" / f"{n:04d}.jpg"), image)
        value = np.where(mask > 0, foreground, 0).astype(np.uint8)
        cv2.imwrite(str(folder / "labels" / f"frame_gt_{n:04d}.png"), value)
    return folder


def only(spec: str):
    (sequence,) = open_dataset(spec).sequences()
    return sequence


def test_sbi2015_is_read_as_it_is_numbered_from_0_every_masked_frame_scored(tmp_path):
    make_sbi(tmp_path / "sbi2015" / "Toscana")
    sequence = only(f"cdnet:{tmp_path / 'sbi2015'}")
    assert (sequence.category, sequence.name, sequence.num_frames) == ("sbi2015", "Toscana", 8)
    assert sequence.paths[0].name == "Toscana_000000.png"
    assert sequence.scored_frames == range(0, 8)  # no temporalROI.txt: every masked frame
    assert "no temporalROI.txt" in sequence.scored_why and "(0-7)" in sequence.scored_why
    assert sequence.pixel_truth.roi is None  # no ROI.bmp: the whole frame
    assert sequence.pixel_truth.number(0) == 0
    truth = sequence.ground_truth
    assert truth.for_frame(0).xyxy.tolist() == [[2, 8, 10, 16]]  # frame 0 has its box
    labels = sequence.pixel_truth.labels(3)
    assert labels.ndim == 2 and set(np.unique(labels).tolist()) == {0, UNKNOWN, MOTION}
    result = run_cell(load_method("fd"), sequence, dataset="sbi")
    pixels = result.counts["pixels"]
    # every pixel but the outline's 8 counts, on all 8 frames
    assert sum(pixels[k] for k in ("tp", "fp", "fn", "tn")) == (H * W - 8) * 8


def test_sbi2015s_temporal_roi_is_in_its_own_numbering_and_one_past_the_end_is_said(tmp_path):
    video = make_sbi(tmp_path / "HighwayI", frames=6)
    (video / "temporalROI.txt").write_text("0 6\n")  # 6 frames, 0-5: one past the end
    with pytest.warns(TemporalRoiWarning, match=r"0-6 runs past the last frame.*frames 0-5"):
        sequence = only(f"cdnet:{video}")
    assert sequence.scored_frames == range(0, 6)
    (video / "temporalROI.txt").write_text("1 4\n")
    assert only(f"cdnet:{video}").scored_frames == range(1, 5)


def test_a_copy_that_stops_inside_its_temporal_roi_is_scored_on_the_frames_there(tmp_path):
    video = make_sbi(tmp_path / "fall", frames=8)
    (video / "temporalROI.txt").write_text("5 4000\n")
    with pytest.warns(TemporalRoiWarning, match=r"5-4000 runs past.*frames 5-7 are scored"):
        sequence = only(f"cdnet:{video}")
    assert sequence.scored_frames == range(5, 8)
    assert "scored 5-7" in sequence.scored_why


@pytest.mark.parametrize(
    ("roi", "option", "message"),
    [
        ("50 60", "", r"temporal ROI 50-60 holds none of the frames.*nothing can be scored"),
        ("5 7", ":frames=2", r"5-7 holds none of the frames \(frames 0-1 are read \(frames=2\)\)"),
        ("7 3", "", r"frames 7 to 3 is not a range"),
    ],
)
def test_a_temporal_roi_where_nothing_can_be_scored_is_refused(tmp_path, roi, option, message):
    video = make_sbi(tmp_path / "v", frames=8)
    (video / "temporalROI.txt").write_text(roi)
    with pytest.raises(DataError, match=message):
        open_dataset(f"cdnet:{video}{option}")


def test_a_lab_layout_is_read_with_its_folders_names_and_foreground(tmp_path):
    make_lab(tmp_path / "lab" / "walk", foreground=1)
    spec = (
        f"masks:{tmp_path / 'lab'}:frames_folder=frames,masks_folder=labels,"
        "mask_names=frame_gt_*.png,foreground=1"
    )
    sequence = only(spec)
    assert (sequence.category, sequence.name, sequence.num_frames) == ("lab", "walk", 6)
    assert sequence.pixel_truth.start == 1 and sequence.scored_frames == range(0, 6)
    assert set(np.unique(sequence.pixel_truth.labels(0)).tolist()) == {0, MOTION}
    assert sequence.ground_truth.for_frame(0).xyxy.tolist() == [[4, 8, 12, 16]]
    # the default foreground (255) does not define the value 1: named, with what is there
    with pytest.raises(DataError, match=r"frame_gt_0001.png: values 1 are not labels.*0, 255"):
        open_dataset(spec.replace(",foreground=1", ""))
    with pytest.raises(UsageError, match="value 0 is given two meanings"):
        open_dataset(spec.replace("foreground=1", "foreground=0"))


def test_a_colour_mask_is_refused_unless_every_non_black_pixel_is_taken(tmp_path):
    video = make_lab(tmp_path / "colour", frames=3, foreground=255)
    for path in (video / "labels").iterdir():
        mask = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        blue = cv2.merge([mask, np.zeros_like(mask), np.zeros_like(mask)])  # motion in blue
        cv2.imwrite(str(path), blue)
    spec = f"masks:{video}:frames_folder=frames,masks_folder=labels"
    with pytest.raises(DataError, match=r"frame_gt_0001.png: a colour mask"):
        open_dataset(spec)
    sequence = only(spec + ",colour=nonblack")
    assert np.count_nonzero(sequence.pixel_truth.labels(0) == MOTION) == 64


def test_cdnet_masks_with_labels_cdnet_does_not_define_name_the_file_and_values(tmp_path):
    video = make_sbi(tmp_path / "v", frames=4)
    mask = np.zeros((H, W), np.uint8)
    mask[2:4, 2:4] = 128
    cv2.imwrite(str(video / "groundtruth" / "gt000000.png"), mask)
    with pytest.raises(DataError, match=r"gt000000.png: values 128 are not labels of CDnet"):
        open_dataset(f"cdnet:{video}")


def test_frames_and_masks_that_do_not_pair_are_named(tmp_path):
    video = make_sbi(tmp_path / "v", frames=5)
    image = cv2.imread(str(video / "groundtruth" / "gt000000.png"))
    cv2.imwrite(str(video / "groundtruth" / "gt000009.png"), image)
    with pytest.raises(DataError, match=r"gt000009.png: a mask without a frame"):
        open_dataset(f"cdnet:{video}")
    (video / "groundtruth" / "gt000009.png").unlink()
    (video / "groundtruth" / "gt000002.png").unlink()
    (video / "temporalROI.txt").write_text("0 4")
    with pytest.raises(DataError, match=r"groundtruth: no mask for frames 2, inside the scored"):
        open_dataset(f"cdnet:{video}")
    (video / "input" / "v_000003.png").unlink()
    with pytest.raises(DataError, match=r"input: frames 3 are missing \(frames are numbered 0-4"):
        open_dataset(f"cdnet:{video}")


def test_a_mask_of_another_size_or_an_empty_folder_is_named_before_any_work(tmp_path):
    video = make_sbi(tmp_path / "v", frames=4)
    small = np.zeros((H // 2, W), np.uint8)
    cv2.imwrite(str(video / "groundtruth" / "gt000003.png"), small)
    with pytest.raises(DataError, match=r"gt000003.png: the mask is 40x16, the frames 40x32"):
        open_dataset(f"cdnet:{video}")
    for path in (video / "groundtruth").iterdir():
        path.unlink()
    with pytest.raises(DataError, match=r"groundtruth: no masks"):
        open_dataset(f"cdnet:{video}")


def test_a_mask_of_another_size_inside_the_scored_frames_is_named_before_any_work(tmp_path):
    video = make_sbi(tmp_path / "v", frames=4)
    cv2.imwrite(str(video / "groundtruth" / "gt000001.png"), np.zeros((H, W // 2), np.uint8))
    with pytest.raises(DataError, match=r"gt000001.png: the mask is 20x32, the frames 40x32"):
        open_dataset(f"cdnet:{video}")  # a PNG's size is read from its header at open
    (video / "groundtruth" / "gt000001.png").unlink()
    cv2.imwrite(str(video / "groundtruth" / "gt000001.bmp"), np.zeros((H, W // 2), np.uint8))
    sequence = only(f"cdnet:{video}")  # another format: judged when it is read
    with pytest.raises(DataError, match=r"gt000001.bmp: the mask is 20x32, the frames 40x32"):
        _ = sequence.ground_truth


def test_a_larger_roi_is_read_on_the_frames_pixels_a_smaller_one_refused(tmp_path):
    video = make_sbi(tmp_path / "traffic", frames=4)
    roi = np.zeros((H, W + 32), np.uint8)  # CDnet's traffic: 352 px wide for 320
    roi[:, : W // 2] = 255
    cv2.imwrite(str(video / "ROI.bmp"), roi)
    with pytest.warns(RoiSizeWarning, match=r"72x32 for 40x32 frames; read at the frame's"):
        sequence = only(f"cdnet:{video}")
    assert sequence.pixel_truth.roi.shape == (H, W)
    assert np.array_equal(sequence.pixel_truth.roi, roi[:, :W])
    result = run_cell(load_method("fd"), sequence, dataset="t")
    counted = sum(result.counts["pixels"][k] for k in ("tp", "fp", "fn", "tn"))
    assert counted < H * (W // 2) * 4  # only the left half counts (less the outline)
    cv2.imwrite(str(video / "ROI.bmp"), np.full((H, W - 1), 255, np.uint8))
    with pytest.raises(DataError, match=r"ROI.bmp: 39x32, smaller than the frames \(40x32\)"):
        open_dataset(f"cdnet:{video}")


def test_a_video_or_category_named_that_is_not_there_lists_what_is(tmp_path):
    make_sbi(tmp_path / "root" / "sbi2015" / "Board", frames=3)
    make_sbi(tmp_path / "root" / "sbi2015" / "Snellen", frames=3)
    with pytest.raises(UsageError, match=r"videos=nosuch names none.*\(Board, Snellen\)"):
        open_dataset(f"cdnet:{tmp_path / 'root'}:videos=nosuch")
    with pytest.raises(UsageError, match=r"categories=baseline names none.*\(sbi2015\)"):
        open_dataset(f"cdnet:{tmp_path / 'root'}:categories=baseline")
    with pytest.raises(UsageError, match="no CDnet video"):
        open_dataset(f"cdnet:{tmp_path}")


def test_predicted_masks_are_numbered_as_the_videos_frames(tmp_path):
    from spot_framework.evaluation.masks import evaluate_masks

    make_sbi(tmp_path / "data" / "sbi2015" / "Board", frames=4)
    results = tmp_path / "results" / "sbi2015" / "Board"
    results.mkdir(parents=True)
    for n in range(4):
        cv2.imwrite(str(results / f"bin{n:06d}.png"), square(n)[1])  # exactly the truth
    report = evaluate_masks(f"cdnet:{tmp_path / 'data'}", tmp_path / "results")
    row = report["videos"]["Board"]
    assert row["fn"] == 0 and row["fp"] == 0 and row["f_measure"] == 1.0


def test_a_video_is_read_and_checked_once_however_often_its_dataset_is_iterated(
    tmp_path, monkeypatch
):
    from spot_framework.datasets import masks

    make_sbi(tmp_path / "sbi2015" / "Board", frames=3)
    make_sbi(tmp_path / "sbi2015" / "Snellen", frames=3)
    real, read = masks.read_video, []

    def counting(folder, *args, **kwargs):
        read.append(folder.name)
        return real(folder, *args, **kwargs)

    monkeypatch.setattr(masks, "read_video", counting)
    dataset = open_dataset(f"cdnet:{tmp_path / 'sbi2015'}")  # read and checked here
    first, again = list(dataset.sequences()), list(dataset.sequences())
    assert sorted(read) == ["Board", "Snellen"] and first == again
