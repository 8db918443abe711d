"""The cdnet dataset kind: CDnet 2014's layout, its temporal and spatial ROI."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from spot_framework.bench import run_cell
from spot_framework.datasets import open_dataset
from spot_framework.datasets.cdnet import boxes_from_labels, link_tracks
from spot_framework.errors import DataError, UsageError
from spot_framework.methods import load_method
from spot_framework.scoring.pixels import MOTION, SHADOW, UNKNOWN

FRAMES, SIZE, FIRST, LAST = 12, 40, 4, 10  # temporal ROI: frames 4 to 10 (1-based)


def make_video(folder: Path, *, roi_column: int = 36) -> None:
    """A bright 6x6 square moving right on grey, CDnet's files for it."""
    (folder / "input").mkdir(parents=True)
    (folder / "groundtruth").mkdir()
    for number in range(1, FRAMES + 1):
        x = 4 + 2 * number
        image = np.full((SIZE, SIZE, 3), 90, np.uint8)
        image[10:16, x : x + 6] = 220
        labels = np.zeros((SIZE, SIZE), np.uint8)
        labels[9:17, x - 1 : x + 7] = UNKNOWN  # the outline
        labels[10:16, x : x + 6] = MOTION
        labels[16:18, x : x + 6] = SHADOW
        cv2.imwrite(str(folder / "input" / f"in{number:06d}.jpg"), image)
        cv2.imwrite(str(folder / "groundtruth" / f"gt{number:06d}.png"), labels)
    roi = np.full((SIZE, SIZE), 255, np.uint8)
    roi[:, roi_column:] = 0
    cv2.imwrite(str(folder / "ROI.bmp"), roi)
    (folder / "temporalROI.txt").write_text(f"{FIRST} {LAST}\n")


@pytest.fixture
def cdnet_root(tmp_path: Path) -> Path:
    make_video(tmp_path / "cdnet" / "baseline" / "toy")
    make_video(tmp_path / "cdnet" / "cameraJitter" / "shaky")
    return tmp_path / "cdnet"


def test_the_whole_dataset_a_category_or_a_video_can_be_read(cdnet_root):
    def read(spec):
        return [(s.category, s.name) for s in open_dataset(spec).sequences()]

    both = [("baseline", "toy"), ("cameraJitter", "shaky")]
    assert sorted(read(f"cdnet:{cdnet_root}")) == sorted(both)
    assert read(f"cdnet:{cdnet_root}:categories=baseline") == [("baseline", "toy")]
    assert read(f"cdnet:{cdnet_root}:videos=shaky") == [("cameraJitter", "shaky")]
    assert read(f"cdnet:{cdnet_root / 'baseline'}") == [("baseline", "toy")]
    assert read(f"cdnet:{cdnet_root / 'baseline' / 'toy'}") == [("baseline", "toy")]
    with pytest.raises(UsageError, match=r"videos=highway names none of those found \(shaky, toy"):
        open_dataset(f"cdnet:{cdnet_root}:videos=highway")


def test_every_frame_is_read_and_only_the_temporal_roi_is_scored(cdnet_root):
    (sequence,) = open_dataset(f"cdnet:{cdnet_root}:videos=toy").sequences()
    assert sequence.num_frames == FRAMES and sequence.max_target_size is None
    assert sequence.scored_frames == range(FIRST - 1, LAST)
    truth = sequence.ground_truth
    assert set(truth.frames.tolist()) == set(range(FIRST - 1, LAST))  # one box a frame
    assert set(truth.ids.tolist()) == {1}  # linked frame to frame
    x = 4 + 2 * FIRST
    assert truth.for_frame(FIRST - 1).xyxy.tolist() == [[x, 10, x + 6, 16]]
    result = run_cell(load_method("fd"), sequence, dataset="toy")
    assert result.status == "ok"
    assert (
        result.scores["tp"] + result.scores["fn"] == LAST - FIRST + 1
    )  # the boxes of the scored frames only
    pixels = result.counts["pixels"]
    # per scored frame: every pixel inside ROI.bmp (36 columns) but the 170 outline
    # ones (an 8x8 ring around the 6x6 object, less its 6 px overwritten by the shadow)
    counted = SIZE * 36 - (8 * 8 - 6 * 6 - 6)
    assert sum(pixels[k] for k in ("tp", "fp", "fn", "tn")) == counted * (LAST - FIRST + 1)
    assert result.as_row()["pixel_f"] is not None


def test_objects_are_the_motion_label_components_of_at_least_the_smallest_area():
    labels = np.zeros((20, 20), np.uint8)
    labels[2:6, 2:6] = MOTION  # 16 px
    labels[10:12, 10:12] = MOTION  # 4 px: too small
    labels[6, 6] = UNKNOWN
    boxes, areas = boxes_from_labels(labels, min_area=5)
    assert boxes.tolist() == [[2, 2, 6, 6]] and areas.tolist() == [16]
    truth = link_tracks([boxes, boxes + 1, np.zeros((0, 4)), boxes], first=3)
    assert truth.frames.tolist() == [3, 4, 6] and truth.ids.tolist() == [1, 1, 2]


def test_a_bad_temporal_roi_names_its_file(cdnet_root):
    path = cdnet_root / "baseline" / "toy" / "temporalROI.txt"
    path.write_text("470\n")
    with pytest.raises(DataError, match="temporalROI.txt: expected two frame numbers"):
        list(open_dataset(f"cdnet:{cdnet_root}:videos=toy").sequences())


def test_masks_in_cdnets_results_layout_are_scored_as_cdnet_scores_them(
    cdnet_root, tmp_path, capsys
):
    from spot_framework.cli import main
    from spot_framework.evaluation.masks import evaluate_masks
    from spot_framework.scoring.pixels import PixelCounts, count_pixels

    results = tmp_path / "results"
    expected = {}
    for category, video in (("baseline", "toy"), ("cameraJitter", "shaky")):
        folder = results / category / video
        folder.mkdir(parents=True)
        counts = PixelCounts()
        for number in range(1, FRAMES + 1):
            mask = np.zeros((SIZE, SIZE), np.uint8)
            x = 4 + 2 * number + (1 if video == "toy" else 3)  # a little behind the truth
            mask[10:16, x : x + 6] = 255
            cv2.imwrite(str(folder / f"bin{number:06d}.png"), mask)
            if FIRST <= number <= LAST:
                labels = cv2.imread(
                    str(cdnet_root / category / video / "groundtruth" / f"gt{number:06d}.png"),
                    cv2.IMREAD_GRAYSCALE,
                )
                roi = cv2.imread(str(cdnet_root / category / video / "ROI.bmp"), 0)
                counts += count_pixels(mask == 255, labels, roi)
        expected[video] = counts
    report = evaluate_masks(f"cdnet:{cdnet_root}", results)
    for video, counts in expected.items():
        row = report["videos"][video]
        assert {k: row[k] for k in counts.as_dict()} == counts.as_dict()
        assert row["f_measure"] == pytest.approx(counts.figures()["f_measure"])
    # one video per category: each category's figure is its video's
    assert report["categories"]["baseline"]["f_measure"] == report["videos"]["toy"]["f_measure"]
    overall = np.mean([report["videos"][v]["f_measure"] for v in expected])
    assert report["overall"]["f_measure"] == pytest.approx(overall)
    main(["evaluate", "--gt", f"cdnet:{cdnet_root}", "--pred", str(results)])
    printed = capsys.readouterr().out
    assert "baseline/toy" in printed and "overall (mean of categories)" in printed
    (results / "baseline" / "toy" / "bin000005.png").unlink()
    with pytest.raises(DataError, match="bin000005.png: missing or unreadable mask"):
        evaluate_masks(f"cdnet:{cdnet_root}", results)
    with pytest.raises(SystemExit) as stopped:
        main(["evaluate", "--gt", f"cdnet:{cdnet_root}", "--pred", str(results)])
    assert stopped.value.code == 2


@pytest.mark.parametrize("method", ["mog2", "knn"])
def test_a_method_keeps_colour_with_the_identity_preprocessor(cdnet_root, method):
    (sequence,) = open_dataset(f"cdnet:{cdnet_root}:videos=toy").sequences()
    colour = load_method(f"{method}:preprocessor.use=generic.identity")
    frames = list(sequence.frames())
    assert frames[0].image.ndim == 3  # CDnet is colour
    pipeline = colour.pipeline()
    assert pipeline.stages["preprocessor"].preprocess(frames[0].image).ndim == 3  # colour in
    result = run_cell(colour, sequence, dataset="toy")
    pixels = result.counts["pixels"]  # scored: every motion pixel found or missed
    assert result.status == "ok" and pixels["tp"] + pixels["fn"] > 0


def test_a_mask_of_another_size_names_its_file(cdnet_root, tmp_path):
    from spot_framework.evaluation.masks import evaluate_masks

    folder = tmp_path / "results" / "baseline" / "toy"
    folder.mkdir(parents=True)
    for number in range(FIRST, LAST + 1):
        cv2.imwrite(str(folder / f"bin{number:06d}.png"), np.zeros((SIZE // 2, SIZE), np.uint8))
    with pytest.raises(DataError, match=f"bin{FIRST:06d}.png: mask is 40x20, the ground truth"):
        evaluate_masks(f"cdnet:{cdnet_root}:videos=toy", tmp_path / "results")


def test_a_window_keeps_the_frames_before_the_roi_and_its_first_scored_frames(cdnet_root):
    (whole,) = open_dataset(f"cdnet:{cdnet_root}:videos=toy").sequences()
    (cut,) = open_dataset(f"cdnet:{cdnet_root}:videos=toy,window=3").sequences()
    first = FIRST - 1  # 0-based
    assert cut.scored_frames == range(first, first + 3)
    assert cut.num_frames == first + 3 and [f.index for f in cut.frames()] == list(range(6))
    assert set(cut.ground_truth.frames.tolist()) == {first, first + 1, first + 2}
    assert "window: 3 scored frames" in cut.scored_why
    # the cut cell scores those three frames and no others
    part = run_cell(load_method("fd"), cut, dataset="cut")
    assert part.scores["tp"] + part.scores["fn"] == 3
    pixels = part.counts["pixels"]
    counted = SIZE * 36 - (8 * 8 - 6 * 6 - 6)
    assert sum(pixels[k] for k in ("tp", "fp", "fn", "tn")) == counted * 3
    # a window past the ROI's end is the whole ROI; a bad one names the spec
    (long,) = open_dataset(f"cdnet:{cdnet_root}:videos=toy,window=99").sequences()
    assert long.scored_frames == whole.scored_frames and long.num_frames == LAST
    with pytest.raises(UsageError, match="window='0' is not a number of frames"):
        open_dataset(f"cdnet:{cdnet_root}:videos=toy,window=0")


def test_a_lead_keeps_only_that_many_frames_before_the_roi(cdnet_root):
    (whole,) = open_dataset(f"cdnet:{cdnet_root}:videos=toy").sequences()
    (cut,) = open_dataset(f"cdnet:{cdnet_root}:videos=toy,lead=1,window=3").sequences()
    first = FIRST - 1
    assert [f.index for f in cut.frames()] == [first - 1, first, first + 1, first + 2]
    assert cut.scored_frames == range(first, first + 3)
    assert "lead: from frame 2" in cut.scored_why
    # frames before the lead are not run, and nothing they hold is scored
    part = run_cell(load_method("fd"), cut, dataset="cut")
    assert part.frames == 4 and part.scores["tp"] + part.scores["fn"] == 3
    (lead_only,) = open_dataset(f"cdnet:{cdnet_root}:videos=toy,lead=0").sequences()
    assert [f.index for f in lead_only.frames()][0] == first
    assert lead_only.scored_frames == whole.scored_frames
    with pytest.raises(UsageError, match="lead='-1' is not a number of frames >= 0"):
        open_dataset(f"cdnet:{cdnet_root}:videos=toy,lead=-1")
