"""CDnet's pixel-level measures: hand-worked frames, and the published counts."""

from __future__ import annotations

import csv
from importlib import resources

import numpy as np
import pytest

from spot_framework.scoring.pixels import (
    MOTION,
    OUTSIDE,
    SHADOW,
    STATIC,
    UNKNOWN,
    PixelCounts,
    count_pixels,
    mean_figures,
    overall_figures,
)


def test_each_label_is_counted_as_cdnet_counts_it():
    labels = np.array([[MOTION, MOTION, STATIC, STATIC, SHADOW, SHADOW, OUTSIDE, UNKNOWN]])
    mask = np.array([[True, False, True, False, True, False, True, True]])
    counts = count_pixels(mask, labels)
    # 85 and 170 never count; 50 is background, and a detection on it a shadow error
    assert counts == PixelCounts(tp=1, fp=2, fn=1, tn=2, shadow_errors=1)
    # a CDnet binary image (0 / 255) counts as the boolean mask does
    assert count_pixels(np.where(mask, 255, 0).astype(np.uint8), labels) == counts


def test_inside_roi_bmp_only_unknown_motion_is_left_out_as_cdnets_comparator_does():
    # Comparator.cpp: "if (*itROI != BLACK && *itGT != UNKNOWN)", then 255 is
    # foreground and every other label background, 85 included
    labels = np.array([[OUTSIDE, OUTSIDE, UNKNOWN, MOTION]], np.uint8)
    mask = np.array([[True, False, True, True]])
    inside = np.full((1, 4), 255, np.uint8)
    assert count_pixels(mask, labels, inside) == PixelCounts(tp=1, fp=1, tn=1)
    assert count_pixels(mask, labels) == PixelCounts(tp=1)  # no ROI.bmp: 85 left out


def test_pixels_outside_the_spatial_roi_never_count():
    labels = np.full((2, 3), MOTION, np.uint8)
    mask = np.ones((2, 3), bool)
    roi = np.array([[255, 255, 0], [0, 0, 0]], np.uint8)
    assert count_pixels(mask, labels, roi) == PixelCounts(tp=2)


def test_the_figures_of_hand_counted_pixels():
    figures = PixelCounts(tp=6, fp=2, fn=3, tn=89).figures()
    assert figures["re"] == pytest.approx(6 / 9)
    assert figures["precision"] == pytest.approx(6 / 8)
    assert figures["sp"] == pytest.approx(89 / 91)
    assert figures["fpr"] == pytest.approx(2 / 91)
    assert figures["fnr"] == pytest.approx(3 / 9)
    assert figures["pwc"] == pytest.approx(100 * 5 / 100)
    assert figures["f_measure"] == pytest.approx(2 * (6 / 8) * (6 / 9) / (6 / 8 + 6 / 9))
    assert PixelCounts().figures()["f_measure"] is None  # nothing to measure


def test_a_mask_of_another_size_is_refused_with_both_sizes():
    with pytest.raises(ValueError, match="mask is 4x2, the ground truth 3x2"):
        count_pixels(np.zeros((2, 4), bool), np.zeros((2, 3), np.uint8))


def published_counts() -> dict[str, list[tuple[str, str, PixelCounts]]]:
    text = (
        resources.files("spot_framework")
        .joinpath("data/reference/cdnet2014_published_counts.csv")
        .read_text(encoding="utf-8")
    )
    rows = csv.DictReader(line for line in text.splitlines() if not line.startswith("#"))
    methods: dict[str, list[tuple[str, str, PixelCounts]]] = {}
    for row in rows:
        counts = PixelCounts(*(int(row[k]) for k in ("tp", "fp", "fn", "tn", "shadow_errors")))
        methods.setdefault(row["method"], []).append((row["category"], row["video"], counts))
    return methods


def test_the_published_counts_give_figures_by_cdnets_definitions():
    gmm = {video: counts for _, video, counts in published_counts()["GMM Stauffer-Grimson"]}
    highway = gmm["highway"].figures()
    # 5,011,645 TP, 378,316 FP, 446,344 FN, 86,276,153 TN (results page, method 95)
    assert highway["re"] == pytest.approx(5011645 / (5011645 + 446344))
    assert highway["precision"] == pytest.approx(5011645 / (5011645 + 378316))
    assert highway["f_measure"] == pytest.approx(0.9240, abs=5e-5)
    assert highway["pwc"] == pytest.approx(100 * (446344 + 378316) / 92112458)


def test_a_category_is_the_mean_of_its_videos_and_the_whole_the_mean_of_categories():
    videos = [(c, counts.figures()) for c, _, counts in published_counts()["MBS V0"]]
    categories, overall = overall_figures(videos)
    baseline = [figures for category, figures in videos if category == "baseline"]
    assert len(baseline) == 4
    assert categories["baseline"]["f_measure"] == pytest.approx(
        np.mean([f["f_measure"] for f in baseline])
    )
    assert overall["f_measure"] == pytest.approx(
        np.mean([c["f_measure"] for c in categories.values()])
    )
    # not the pooled counts' figure: CDnet weighs every video, then every category, alike
    pooled = sum((counts for _, _, counts in published_counts()["MBS V0"]), PixelCounts())
    assert overall["f_measure"] != pytest.approx(pooled.figures()["f_measure"], abs=1e-3)
    assert mean_figures([])["f_measure"] is None
