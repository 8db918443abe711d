"""MOTChallenge text files: ``frame, id, x, y, w, h[, conf, x3d|class, y3d|vis, z3d]``.

One reader for ground truth and results alike, used by the VISO and MOT loaders and
by ``spot-bench evaluate``. Frames are 1-based in the file and 0-based in memory.

Real-format quirks it handles (each tested on the real VISO files): the first line
is data, not a header; 6, 9 and 10 columns; boxes with ``w = 0`` or ``h = 0`` are
dropped with one warning that counts them; boxes running past the frame are clipped;
frames without boxes; ground-truth rows whose confidence (7th column) is 0 are
ignored, as motmetrics and TrackEval do; a file whose frames start at 0 is rejected
with a message saying so (or read with ``zero_based=True``).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from spot_framework.datasets.base import GroundTruth
from spot_framework.errors import DataError
from spot_framework.files import atomic_write

_LARGEST = 2**53  # the largest frame or id number a float64 still holds exactly


@dataclass(frozen=True)
class SeqInfo:
    """A MOTChallenge sequence's ``seqinfo.ini``, checked: each value given is a
    positive number (a frame rate, a size, a length) or a folder name."""

    frame_rate: float | None = None
    width: int | None = None
    height: int | None = None
    length: int | None = None
    imdir: str | None = None
    path: Path | None = None


SEQINFO_KEYS = {
    "framerate": "frameRate",
    "imwidth": "imWidth",
    "imheight": "imHeight",
    "seqlength": "seqLength",
}
"""The checked keys as MOTChallenge spells them (configparser lowers them)."""


def read_seqinfo(directory: Path) -> SeqInfo:
    """``directory/seqinfo.ini``'s ``[Sequence]`` (an empty one when there is no file);
    a value that is not what MOTChallenge says it is is an error naming file and key."""
    import configparser

    ini = directory / "seqinfo.ini"
    if not ini.is_file():
        return SeqInfo()
    parser = configparser.ConfigParser(interpolation=None)  # a '%' is a character
    try:
        parser.read(ini, encoding="utf-8-sig")
    except (configparser.Error, UnicodeDecodeError) as error:
        raise DataError(f"{ini}: not a valid seqinfo.ini: {error}") from None
    if not parser.has_section("Sequence"):
        raise DataError(f"{ini}: no [Sequence] section")
    values = parser["Sequence"]

    def number(key: str, whole: bool) -> Any:
        if key not in values:
            return None
        text = values[key].strip()
        try:
            value = int(text) if whole else float(text)
        except ValueError:
            value = None
        if value is None or not math.isfinite(value) or value <= 0:
            kind = "a whole number above 0" if whole else "a number above 0"
            raise DataError(f"{ini}: {SEQINFO_KEYS[key]} = {text!r}: must be {kind}")
        return value

    imdir = values.get("imdir")
    return SeqInfo(
        frame_rate=number("framerate", whole=False),
        width=number("imwidth", whole=True),
        height=number("imheight", whole=True),
        length=number("seqlength", whole=True),
        imdir=imdir.strip() if imdir is not None else None,
        path=ini,
    )


class MotFormatWarning(UserWarning):
    """Something in a MOTChallenge file was dropped or changed, with a count."""


def read_mot_file(
    path: str | Path,
    *,
    num_frames: int | None = None,
    frame_size: tuple[int, int] | None = None,
    ignore_zero_confidence: bool = True,
    zero_based: bool = False,
    unique_ids: bool = True,
    keep_past: bool = False,
) -> GroundTruth:
    """Read a MOTChallenge file into a :class:`GroundTruth` (0-based frames, ``xyxy``).

    Parameters
    ----------
    path
        The ``gt.txt`` or result file.
    num_frames
        Length of the sequence; default: the last frame in the file.
    frame_size
        ``(height, width)``: boxes are clipped to it, and boxes wholly outside dropped.
    ignore_zero_confidence
        Drop rows whose 7th column is 0 (MOTChallenge ground-truth convention).
    zero_based
        The file numbers frames from 0 (otherwise such a file is an error).
    unique_ids
        An id repeated within one frame is an error.
    keep_past
        Boxes in frames past ``num_frames`` are kept (a result file's, to be counted
        as false positives) instead of dropped; either way a warning names the line.

    Raises
    ------
    DataError
        With the file and line: too few columns, a non-numeric field, a negative or
        NaN size, an id repeated within a frame, frames numbered from 0.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark is not data
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise DataError(f"{path}: cannot read: {error}") from None
    rows: list[tuple[float, ...]] = []
    lines: list[int] = []
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line:
            continue
        fields = [f.strip() for f in line.replace(";", ",").split(",")]
        if len(fields) < 6:
            raise DataError(
                f"{path}:{number}: {len(fields)} columns, need at least 6 "
                f"(frame, id, x, y, w, h): {line!r}"
            )
        try:
            values = tuple(_number(f) for f in fields[:7])
        except ValueError:
            bad = next(f for f in fields[:7] if not is_number(f))
            raise DataError(f"{path}:{number}: non-numeric field {bad!r} in {line!r}") from None
        w, h = values[4], values[5]
        if (
            math.isnan(w)
            or math.isnan(h)
            or w < 0
            or h < 0
            or not all(math.isfinite(v) for v in values[:6])
        ):
            raise DataError(f"{path}:{number}: negative, infinite or NaN box size in {line!r}")
        if values[0] != int(values[0]) or values[1] != int(values[1]):
            raise DataError(f"{path}:{number}: frame and id must be whole numbers: {line!r}")
        for name, value, text in (("frame", values[0], fields[0]), ("id", values[1], fields[1])):
            if abs(value) > _LARGEST:  # beyond it, a float no longer holds every integer
                raise DataError(
                    f"{path}:{number}: {name} {text} is too large (at most {_LARGEST:,})"
                )
        rows.append(values)
        lines.append(number)
    if not rows:
        return GroundTruth.empty(num_frames or 0)
    table = np.array([r[:6] + ((r[6],) if len(r) > 6 else (1.0,)) for r in rows])
    line_numbers = np.array(lines)
    frames = table[:, 0].astype(np.int64)
    if frames.min() < 0 or (frames.min() == 0 and not zero_based):
        first = int(line_numbers[np.argmin(frames)])
        raise DataError(
            f"{path}:{first}: frame {frames.min()}: MOTChallenge frames are numbered from 1; "
            "this file looks 0-based: add 1 to its frames (from Python, "
            "read_mot_file(..., zero_based=True) reads it as it is)"
        )
    frames = frames if zero_based else frames - 1
    keep = np.ones(len(table), bool)
    if ignore_zero_confidence:
        keep &= table[:, 6] != 0
    degenerate = keep & ((table[:, 4] == 0) | (table[:, 5] == 0))
    if degenerate.any():
        warnings.warn(
            f"{path}: dropped {int(degenerate.sum())} boxes with zero width or height",
            MotFormatWarning,
            stacklevel=2,
        )
    keep &= ~degenerate
    xyxy = np.stack(
        [table[:, 2], table[:, 3], table[:, 2] + table[:, 4], table[:, 3] + table[:, 5]], axis=1
    )
    if frame_size is not None:
        height, width = frame_size
        clipped = np.clip(xyxy, 0, [width, height, width, height])
        outside = keep & (
            ((clipped[:, 2] - clipped[:, 0]) <= 0) | ((clipped[:, 3] - clipped[:, 1]) <= 0)
        )
        changed = keep & ~outside & np.any(clipped != xyxy, axis=1)
        if changed.any() or outside.any():
            warnings.warn(
                f"{path}: clipped {int(changed.sum())} boxes running past the "
                f"{width}x{height} frame, dropped {int(outside.sum())} wholly outside it",
                MotFormatWarning,
                stacklevel=2,
            )
        keep &= ~outside
        xyxy = clipped
    ids = table[:, 1].astype(np.int64)
    frames, ids, xyxy, line_numbers = frames[keep], ids[keep], xyxy[keep], line_numbers[keep]
    if unique_ids and len(frames):
        order = np.lexsort((ids, frames))
        pairs = np.stack([frames[order], ids[order]], axis=1)
        repeated = np.nonzero(np.all(pairs[1:] == pairs[:-1], axis=1))[0]
        if repeated.size:
            at = order[repeated[0] + 1]
            raise DataError(
                f"{path}:{int(line_numbers[at])}: id {int(ids[at])} appears twice in frame "
                f"{int(frames[at]) + (0 if zero_based else 1)}"
            )
    if num_frames is not None and len(frames) and frames.max() >= num_frames:
        past = frames >= num_frames
        first = int(line_numbers[np.argmax(past)])
        fate = "counted as false positives" if keep_past else "dropped"
        warnings.warn(
            f"{path}:{first}: {int(past.sum())} boxes in frames past the sequence's "
            f"{num_frames} frames (the first on this line): {fate}",
            MotFormatWarning,
            stacklevel=2,
        )
        if not keep_past:
            frames, ids, xyxy = frames[~past], ids[~past], xyxy[~past]
    length = int(frames.max(initial=-1)) + 1
    if num_frames is not None:
        length = max(length, num_frames) if keep_past else num_frames
    return GroundTruth(frames, ids, xyxy, length)


def _number(text: str) -> float:
    """A field as a number, as MOTChallenge writes them: Python's own spellings that a
    file never means (``1_0`` for 10) are refused."""
    if "_" in text:
        raise ValueError(text)
    return float(text)


def is_number(text: str) -> bool:
    """Whether ``text`` is a number as MOTChallenge files and the project's CSVs write
    them (not ``1_0``)."""
    try:
        _number(text)
    except ValueError:
        return False
    return True


def write_mot_file(
    path: str | Path,
    frames: np.ndarray,
    ids: np.ndarray,
    xyxy: np.ndarray,
    *,
    scores: np.ndarray | None = None,
    ground_truth: bool = False,
) -> None:
    """Write ``frame,id,x,y,w,h,conf,-1,-1,-1`` rows (1-based frames), atomically.

    ``ground_truth=True`` writes VISO's own 10-column ground-truth layout
    (``...,1,-1,-1,-1``).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    conf = np.ones(len(frames)) if scores is None else np.asarray(scores, dtype=np.float64)
    lines = []
    for f, i, box, c in zip(frames, ids, np.asarray(xyxy).reshape(-1, 4), conf, strict=True):
        x, y = box[0], box[1]
        w, h = box[2] - box[0], box[3] - box[1]
        confidence = "1" if ground_truth else f"{c:.4g}"
        lines.append(
            f"{int(f) + 1},{int(i)},{_num(x)},{_num(y)},{_num(w)},{_num(h)},{confidence},-1,-1,-1"
        )
    atomic_write(path, "\n".join(lines) + ("\n" if lines else ""))


def _num(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:.2f}"
