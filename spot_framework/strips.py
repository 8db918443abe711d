"""A strip of a cell's frames, marked as scored: what ``report.html`` shows per cell.

Four frames spread over the scored part of the sequence, each scaled to at most
:data:`WIDTH` px wide, with the ground truth (thin green), the tracks the scoring
counts as true positives (blue), as false positives (red) and the ground truth it
counts as missed (magenta), under the sequence's protocol and size limit. Boxes are
drawn after scaling, at least 3 px on a side, so that objects a few pixels wide stay
visible. Written for every cell whose sequence has ground truth, as a JPEG under
``strips/`` (under a temporary name, renamed once whole).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

from spot_framework.files import temporary_path
from spot_framework.pipeline import FrameResult
from spot_framework.types import Frame, ImageArray

WIDTH = 320
FRAMES = 4
COLOURS = {  # BGR
    "truth": (60, 220, 60),
    "true positive": (255, 150, 40),
    "false positive": (40, 40, 255),
    "missed": (255, 60, 255),
}


def strip_frames(count: int, scored: range | None) -> list[int]:
    """The indices shown: :data:`FRAMES` spread evenly over the scored frames."""
    frames = scored if scored is not None else range(count)
    if len(frames) == 0:
        return []
    picks = [frames[(2 * k + 1) * len(frames) // (2 * FRAMES)] for k in range(FRAMES)]
    return sorted(set(picks))


class StripWriter:
    """Observer keeping the marked frames of one cell; ``close`` writes the strip."""

    def __init__(self, path: Path, *, truth: Any, count: int, scored: range | None) -> None:
        self.path = Path(path)
        self.truth = truth
        self.wanted = set(strip_frames(count, scored))
        self.scoring: Any = None
        self.tiles: list[np.ndarray] = []

    def bind_scoring(self, scoring: Any) -> None:
        """Mark the frames as this scoring observer counts them."""
        self.scoring = scoring

    def on_frame(self, frame: Frame, preprocessed: ImageArray, result: FrameResult) -> None:
        if frame.index not in self.wanted or self.truth is None:
            return
        from spot_framework.scoring.detection import frame_errors

        image = frame.image
        if image.dtype != np.uint8:
            image = cv2.normalize(image, None, 0, 255, cv2.NORM_MINMAX, cv2.CV_8U)
        if image.ndim == 2:
            image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        scale = min(1.0, WIDTH / image.shape[1])
        tile = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        gt = self.truth.for_frame(frame.index)
        tracks = result.tracks.xyxy.reshape(-1, 4)
        scorer = getattr(self.scoring, "scorer", None)
        protocol = scorer.protocol if scorer is not None else "final"
        limit = scorer.max_size if scorer is not None else None
        false, missed = frame_errors(gt.xyxy, tracks, protocol=protocol, max_size=limit)
        for box in gt.xyxy.reshape(-1, 4)[~missed]:
            _box(tile, box * scale, COLOURS["truth"])
        for box in gt.xyxy.reshape(-1, 4)[missed]:
            _box(tile, box * scale, COLOURS["missed"])
        for box, wrong in zip(tracks, false, strict=True):
            _box(tile, box * scale, COLOURS["false positive" if wrong else "true positive"])
        label = f"frame {frame.index + 1}"
        cv2.putText(tile, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 3)
        cv2.putText(tile, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1)
        self.tiles.append(tile)

    def close(self, *, complete: bool = True) -> None:
        if not complete or not self.tiles:
            return
        height = max(t.shape[0] for t in self.tiles)
        padded = [
            cv2.copyMakeBorder(t, 0, height - t.shape[0], 0, 4, cv2.BORDER_CONSTANT, value=0)
            for t in self.tiles
        ]
        strip = cv2.hconcat(padded)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        temporary = temporary_path(self.path, keep_suffix=True)
        if not cv2.imwrite(str(temporary), strip, [cv2.IMWRITE_JPEG_QUALITY, 85]):
            raise OSError(f"{self.path}: the strip could not be written")
        temporary.replace(self.path)


def _box(image: np.ndarray, box: np.ndarray, colour: tuple[int, int, int]) -> None:
    x0, y0, x1, y1 = (float(v) for v in box)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    half_w, half_h = max((x1 - x0) / 2, 1.5), max((y1 - y0) / 2, 1.5)
    start = (round(cx - half_w), round(cy - half_h))
    end = (round(cx + half_w), round(cy + half_h))
    cv2.rectangle(image, start, end, colour, 1)
