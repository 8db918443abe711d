"""``spot-bench evaluate``: score any MOTChallenge result file against its ground truth."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np

from spot_framework.datasets.base import GroundTruth
from spot_framework.datasets.mot import read_mot_file
from spot_framework.errors import UsageError
from spot_framework.scoring.sequence import SCORE_KEYS, SequenceScorer, combine

KEYS = SCORE_KEYS


class OutsideFramesWarning(UserWarning):
    """Predictions for frames the ground truth does not have (counted as false positives)."""


def _gt_files(path: Path) -> dict[str, Path]:
    if path.is_file():
        if path.name != "gt.txt":
            return {path.stem: path}
        return {path.parent.parent.name if path.parent.name == "gt" else path.parent.name: path}
    if not path.is_dir():
        raise UsageError(f"{path}: no such ground-truth file or folder")
    if (path / "gt" / "gt.txt").is_file():
        return {path.name: path / "gt" / "gt.txt"}
    found = {p.parent.parent.name: p for p in sorted(path.glob("*/gt/gt.txt"))}
    found.update({p.stem: p for p in sorted(path.glob("*.txt"))})
    if not found:
        raise UsageError(f"{path}: no ground truth (SEQ/gt/gt.txt or SEQ.txt files)")
    return found


def _pred_files(path: Path, names: list[str]) -> dict[str, Path]:
    if path.is_file():
        if len(names) != 1:
            raise UsageError(
                f"{path} is one file but the ground truth has {len(names)} sequences; "
                "give a folder of SEQ.txt result files"
            )
        return {names[0]: path}
    if not path.is_dir():
        raise UsageError(f"{path}: no such prediction file or folder")
    found = {p.stem: p for p in sorted(path.glob("*.txt"))}
    found.update({p.parent.name: p for p in sorted(path.glob("*/tracks.txt"))})
    return found


def _frame_count(gt_path: Path, truth: GroundTruth) -> int:
    ini = gt_path.parent.parent / "seqinfo.ini"
    if gt_path.parent.name == "gt" and ini.is_file():
        import configparser

        parser = configparser.ConfigParser()
        parser.read(ini)
        if parser.has_option("Sequence", "seqLength"):
            return max(int(parser["Sequence"]["seqLength"]), truth.num_frames)
    return truth.num_frames


def evaluate_sequence(
    gt_path: Path,
    pred_path: Path | None,
    *,
    protocol: str,
    max_size: float | None,
    mot_threshold: float,
) -> dict[str, Any]:
    """Score one result file (``None``: no file, everything missed)."""
    truth = read_mot_file(gt_path)
    frames = _frame_count(gt_path, truth)
    if pred_path is None:
        predictions = GroundTruth.empty(frames)
    else:
        predictions = read_mot_file(pred_path, ignore_zero_confidence=False)
    outside = predictions.frames >= frames
    scorer = SequenceScorer(protocol=protocol, max_size=max_size, mot_threshold=mot_threshold)
    if outside.any():
        warnings.warn(
            f"{pred_path}: {int(outside.sum())} predictions in frames past the ground truth's "
            f"last frame {frames}: counted as false positives",
            OutsideFramesWarning,
            stacklevel=2,
        )
    last = max(frames, predictions.num_frames)
    for index in range(last):
        gt = truth.for_frame(index) if index < frames else None
        pred = predictions.for_frame(index)
        gt_ids = gt.ids if gt is not None else np.zeros(0, np.int64)
        gt_xyxy = gt.xyxy if gt is not None else np.zeros((0, 4))
        scorer.update(gt_ids, gt_xyxy, pred.ids, pred.xyxy)
    return scorer.result()


def evaluate(
    gt: Path,
    pred: Path,
    *,
    protocol: str = "final",
    max_size: float | None = None,
    mot_threshold: float = 1e-7,
) -> dict[str, Any]:
    """Score result files against ground truth, per sequence and combined."""
    gts = _gt_files(gt)
    preds = _pred_files(pred, list(gts))
    unknown = sorted(set(preds) - set(gts))
    if unknown and not set(preds) & set(gts):
        raise UsageError(
            f"no prediction file matches a ground-truth sequence: predictions "
            f"{', '.join(unknown[:5])}; ground truth {', '.join(list(gts)[:5])}"
        )
    for name in unknown:  # e.g. a misspelt file name: say so rather than drop it
        warnings.warn(f"{preds[name]}: no ground-truth sequence {name!r}: not scored", stacklevel=2)
    sequences = {}
    for name, gt_path in gts.items():
        pred_path = preds.get(name)
        if pred_path is None:
            warnings.warn(f"{name}: no prediction file: every box counts as missed", stacklevel=2)
        sequences[name] = evaluate_sequence(
            gt_path, pred_path, protocol=protocol, max_size=max_size, mot_threshold=mot_threshold
        )
    combined = combine(list(sequences.values()))
    return {
        "protocol": protocol,
        "max_size": max_size,
        "mot_threshold": mot_threshold,
        "sequences": {n: _public(r) for n, r in sequences.items()},
        "combined": _public(combined),
    }


def _public(row: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in row.items() if not k.startswith("_")}
