"""Dataset statistics and export in VISO's own layout."""

from __future__ import annotations

import configparser
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2

from spot_framework.datasets.base import Sequence
from spot_framework.datasets.mot import write_mot_file
from spot_framework.datasets.scenes import luminance
from spot_framework.files import atomic_open, atomic_write


@dataclass
class SequenceStats:
    """What ``spot-bench dataset stats`` reports for one sequence."""

    sequence: str
    frames: int
    height: int
    width: int
    fps: float
    tracks: int
    boxes: int
    boxes_per_frame: float
    mean_width: float
    mean_height: float
    mean_luminance: float | None
    scored: str | None = None
    """Which frames are scored and why, for a sequence scored on part of its frames
    (a CDnet video's temporal ROI)."""

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


def sequence_stats(sequence: Sequence, *, with_luminance: bool = True) -> SequenceStats:
    """Counts, mean target size and mean thesis "luminance" (reads every frame once)."""
    truth = sequence.ground_truth
    height, width = sequence.size
    frames = sequence.num_frames
    scored = getattr(sequence, "scored_why", None) or None
    if truth is None or len(truth) == 0:
        return SequenceStats(
            sequence.name, frames, height, width, sequence.fps, 0, 0, 0.0, 0.0, 0.0, None, scored
        )
    wh = truth.xyxy[:, 2:] - truth.xyxy[:, :2]
    lum = None
    if with_luminance:
        total, count = 0.0, 0
        for frame in sequence.frames():
            values = luminance(frame.image, truth.for_frame(frame.index).xyxy)
            total += float(values.sum())
            count += int(values.size)
        lum = total / count if count else None
    return SequenceStats(
        sequence.name,
        frames,
        height,
        width,
        sequence.fps,
        int(truth.track_ids.size),
        len(truth),
        len(truth) / max(frames, 1),
        float(wh[:, 0].mean()),
        float(wh[:, 1].mean()),
        lum,
        scored,
    )


def export_viso(sequence: Sequence, out: Path, *, quality: int = 95) -> Path:
    """Write ``out/img/000001.jpg ...``, ``out/gt/gt.txt`` (10 columns) and seqinfo.ini."""
    images = out / "img"
    images.mkdir(parents=True, exist_ok=True)
    for frame in sequence.frames():
        path = images / f"{frame.index + 1:06d}.jpg"
        ok, encoded = cv2.imencode(".jpg", frame.image, [cv2.IMWRITE_JPEG_QUALITY, quality])
        if not ok:
            raise OSError(f"{path}: JPEG encoding failed")
        atomic_write(path, encoded.tobytes())
    truth = sequence.ground_truth
    if truth is not None:
        write_mot_file(
            out / "gt" / "gt.txt", truth.frames, truth.ids, truth.xyxy, ground_truth=True
        )
    info = configparser.ConfigParser()
    info.optionxform = str  # type: ignore[assignment,method-assign]
    height, width = sequence.size
    info["Sequence"] = {
        "name": sequence.name,
        "imDir": "img",
        "frameRate": f"{sequence.fps:g}",
        "seqLength": str(sequence.num_frames),
        "imWidth": str(width),
        "imHeight": str(height),
        "imExt": ".jpg",
    }
    with atomic_open(out / "seqinfo.ini", "w") as handle:
        info.write(handle, space_around_delimiters=False)
    return out


__all__ = ["SequenceStats", "export_viso", "sequence_stats"]
