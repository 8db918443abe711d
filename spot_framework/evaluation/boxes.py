"""``spot-bench evaluate``: score any MOTChallenge result file against its ground truth.

The ground truth is a gt.txt, a sequence folder or a folder of sequences (every box
counted, as ``run`` counts a ``mot:`` dataset's), or a dataset spec (``viso:ROOT``,
``synthetic-viso:frames=60``): then each sequence is scored exactly as ``run`` scores
it, with its own size limit and frames, so the two give the same counts.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np

from spot_framework.datasets.base import GroundTruth
from spot_framework.datasets.mot import is_number, read_mot_file
from spot_framework.errors import UsageError
from spot_framework.scoring.sequence import SequenceScorer, combine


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
    for text in sorted(path.glob("*.txt")):
        if _looks_like_mot(text):
            found[text.stem] = text
        else:  # a README.txt or notes beside the sequences' files
            warnings.warn(
                f"{text}: not MOTChallenge rows (frame,id,x,y,w,h,...): not a sequence, left out",
                stacklevel=2,
            )
    if not found:
        raise UsageError(f"{path}: no ground truth (SEQ/gt/gt.txt or SEQ.txt files)")
    return found


def _looks_like_mot(path: Path) -> bool:
    """Whether ``path``'s first line that is not blank holds six or more numbers
    separated by commas (or it has no such line: a sequence with no boxes)."""
    with open(path, encoding="utf-8-sig", errors="replace") as handle:
        for line in handle:
            if line.strip():
                fields = line.strip().split(",")
                return len(fields) >= 6 and all(is_number(f) for f in fields[:6])
    return True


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


def _sequence_length(gt_path: Path) -> int | None:
    """``seqLength`` of the sequence's ``seqinfo.ini``, when it has one (checked: a
    whole number above 0, or an error naming the file)."""
    if gt_path.parent.name != "gt":
        return None
    from spot_framework.datasets.mot import read_seqinfo

    return read_seqinfo(gt_path.parent.parent).length


def evaluate_sequence(
    gt_path: Path,
    pred_path: Path | None,
    *,
    protocol: str,
    max_size: float | None,
    mot_threshold: float,
) -> dict[str, Any]:
    """Score one result file (``None``: no file, everything missed).

    Only frames with a box on either side are visited: the cost follows the rows of
    the files, not the largest frame number in them.
    """
    truth = read_mot_file(gt_path, num_frames=_sequence_length(gt_path))
    frames = truth.num_frames
    if pred_path is None:
        predictions = GroundTruth.empty(frames)
    else:
        predictions = read_mot_file(
            pred_path, num_frames=frames, ignore_zero_confidence=False, keep_past=True
        )
    scorer = SequenceScorer(protocol=protocol, max_size=max_size, mot_threshold=mot_threshold)
    visited = np.union1d(truth.frames_with_boxes, predictions.frames_with_boxes)
    for index in visited.tolist():
        gt = truth.for_frame(index)
        pred = predictions.for_frame(index)
        scorer.update(gt.ids, gt.xyxy, pred.ids, pred.xyxy, index)
    scorer.skip_empty_frames(max(frames, predictions.num_frames) - len(visited))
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
    if not preds:
        raise UsageError(f"{pred}: no prediction files (SEQ.txt, or SEQ/tracks.txt) in it")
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
    return _document(sequences, combined, protocol, max_size, mot_threshold)


def evaluate_dataset(
    spec: str,
    pred: Path,
    *,
    protocol: str = "final",
    max_size: float | None = None,
    mot_threshold: float = 1e-7,
) -> dict[str, Any]:
    """Score result files (``SEQ.txt`` per sequence) against a dataset's ground truth,
    each sequence as ``run`` scores it: ``max_size`` ``None`` is each sequence's own
    limit, and only its scored frames count."""
    from spot_framework.datasets.opening import open_dataset

    dataset = open_dataset(spec)
    truths = {}
    for sequence in dataset.sequences():
        truth = sequence.ground_truth
        if truth is None:
            raise UsageError(f"{spec}: sequence {sequence.name!r} has no ground truth")
        limit = max_size if max_size is not None else sequence.max_target_size
        truths[sequence.name] = (truth, limit, getattr(sequence, "scored_frames", None))
    preds = _pred_files(pred, list(truths))
    if not set(preds) & set(truths):
        raise UsageError(
            f"no prediction file matches a sequence of {spec}: predictions "
            f"{', '.join(list(preds)[:5]) or 'none'}; sequences {', '.join(list(truths)[:5])}"
        )
    for name in sorted(set(preds) - set(truths)):
        warnings.warn(f"{preds[name]}: no sequence {name!r} in {spec}: not scored", stacklevel=2)
    sequences = {}
    for name, (truth, limit, scored_frames) in truths.items():
        if name not in preds:
            warnings.warn(f"{name}: no prediction file: every box counts as missed", stacklevel=2)
            predictions = GroundTruth.empty(truth.num_frames)
        else:
            predictions = read_mot_file(
                preds[name], num_frames=truth.num_frames, ignore_zero_confidence=False
            )
        scorer = SequenceScorer(protocol=protocol, max_size=limit, mot_threshold=mot_threshold)
        frames = range(truth.num_frames) if scored_frames is None else scored_frames
        for index in frames:
            gt = truth.for_frame(index)
            found = predictions.for_frame(index)
            scorer.update(gt.ids, gt.xyxy, found.ids, found.xyxy, index)
        sequences[name] = scorer.result() | {"max_size": limit}
    combined = combine(
        [{k: v for k, v in r.items() if k != "max_size"} for r in sequences.values()]
    )
    return _document(sequences, combined, protocol, max_size, mot_threshold)


def _document(
    sequences: dict[str, dict[str, Any]],
    combined: dict[str, Any],
    protocol: str,
    max_size: float | None,
    mot_threshold: float,
) -> dict[str, Any]:
    """``evaluate``'s result: the scoring it used, each sequence's scores, combined."""
    return {
        "protocol": protocol,
        "max_size": max_size,
        "mot_threshold": mot_threshold,
        "sequences": {n: _public(r) for n, r in sequences.items()},
        "combined": _public(combined),
    }


def _public(row: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in row.items() if not k.startswith("_")}
