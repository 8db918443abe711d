"""The annotated preview video of a cell: H.264 in MP4, which plays in every browser,
on GitHub and in VS Code.

Drawn on each frame: the ground truth (thin green boxes), each track in a colour of
its own with its id and a trail of its last centres, and a caption with the method,
the sequence and the frame number, over a key of the colours. Encoded with PyAV's
libx264 (the ``preview`` extra: ``pip install "spot-framework[preview]"``); without
it, VP9 in MP4 through OpenCV (plays in Chrome and Firefox, not in Safari), and a
warning says so. The file is written under a temporary name and renamed once
complete, so a killed run never leaves a truncated video.
"""

from __future__ import annotations

import warnings
from collections import deque
from fractions import Fraction
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from spot_framework.datasets.base import GroundTruth
from spot_framework.files import temporary_path
from spot_framework.pipeline import FrameResult
from spot_framework.types import Frame, ImageArray

TRAIL = 12
"""Centres of a track drawn behind it."""
TRUTH = (60, 220, 60)  # BGR


def track_colour(ident: int) -> tuple[int, int, int]:
    """A bright BGR colour of a track id's own: hues spread by the golden ratio, so
    that ids close in number get far-apart colours."""
    hue = int((int(ident) * 0.618033988749895 % 1.0) * 180)
    pixel = np.array([[[hue, 220, 255]]], np.uint8)
    b, g, r = cv2.cvtColor(pixel, cv2.COLOR_HSV2BGR)[0, 0]
    return int(b), int(g), int(r)


class PreviewWriter:
    """Observer writing the annotated preview of one cell."""

    def __init__(
        self,
        path: Path,
        *,
        truth: GroundTruth | None,
        fps: float,
        label: str = "",
        sequence: str = "",
    ) -> None:
        self.path = Path(path)
        self.temporary = temporary_path(self.path, keep_suffix=True)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.truth = truth
        self.fps = fps
        self.caption = " | ".join(t for t in (label, sequence) if t)
        self.codec = ""  # "h264" or "vp9", once the first frame is written
        self._encoder: _Encoder | None = None
        self._trails: dict[int, deque[tuple[int, int]]] = {}

    def on_frame(self, frame: Frame, preprocessed: ImageArray, result: FrameResult) -> None:
        image = frame.image
        if image.dtype != np.uint8:
            image = cv2.normalize(image, None, 0, 255, cv2.NORM_MINMAX, cv2.CV_8U)
        image = image.copy() if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        self._draw(image, frame.index, result)
        if self._encoder is None:
            self._encoder = _Encoder.open(self.temporary, image.shape[1], image.shape[0], self.fps)
            self.codec = self._encoder.codec
        self._encoder.write(image)

    def _draw(self, image: np.ndarray, index: int, result: FrameResult) -> None:
        if self.truth is not None:
            for x0, y0, x1, y1 in self.truth.for_frame(index).xyxy.astype(int):
                cv2.rectangle(image, (x0 - 1, y0 - 1), (x1, y1), TRUTH, 1)
        seen = set()
        for (x0, y0, x1, y1), ident in zip(
            result.tracks.xyxy.astype(int), result.tracks.ids, strict=True
        ):
            ident = int(ident)
            seen.add(ident)
            colour = track_colour(ident)
            trail = self._trails.setdefault(ident, deque(maxlen=TRAIL))
            trail.append(((x0 + x1) // 2, (y0 + y1) // 2))
            if len(trail) > 1:
                points = np.array(trail, np.int32).reshape(-1, 1, 2)
                cv2.polylines(image, [points], False, colour, 1, cv2.LINE_AA)
            cv2.rectangle(image, (x0 - 2, y0 - 2), (x1 + 1, y1 + 1), colour, 1)
            _text(image, str(ident), (x0, max(y0 - 4, 8)), colour, 0.35)
        for gone in set(self._trails) - seen:  # a track not reported now loses its trail
            del self._trails[gone]
        _text(image, f"{self.caption} | frame {index + 1}".lstrip(" |"), (4, 12), (255, 255, 255))
        _text(image, "ground truth", (4, 26), TRUTH)
        _text(image, "tracks: a colour per id", (4, 40), track_colour(1))

    def close(self, *, complete: bool = True) -> None:
        renamed = False
        try:
            if self._encoder is not None:
                self._encoder.close()
            if complete and self.temporary.exists():
                self.temporary.replace(self.path)
                renamed = True
        finally:  # a temporary not renamed is removed, also when encoding fails
            if not renamed:
                self.temporary.unlink(missing_ok=True)


def _text(
    image: np.ndarray,
    text: str,
    where: tuple[int, int],
    colour: tuple[int, int, int],
    scale: float = 0.4,
) -> None:
    """Text with a dark outline, readable on any background."""
    cv2.putText(image, text, where, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(image, text, where, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)


class _Encoder:
    """H.264 through PyAV when it is installed, else VP9 through OpenCV; both in MP4."""

    def __init__(self, codec: str, write: Any, close: Any) -> None:
        self.codec = codec
        self.write = write
        self.close = close

    @classmethod
    def open(cls, path: Path, width: int, height: int, fps: float) -> _Encoder:
        try:
            import av
        except ImportError:
            warnings.warn(
                "preview: PyAV is not installed (pip install 'spot-framework[preview]'), so "
                "the preview is VP9, which Safari does not play; with it, H.264",
                stacklevel=3,
            )
            return cls._opencv(path, width, height, fps)
        container = av.open(str(path), mode="w", format="mp4")
        stream = container.add_stream("libx264", rate=Fraction(fps).limit_denominator(1001))
        # H.264 in yuv420p needs even sides: the last row or column is repeated
        even_w, even_h = width + width % 2, height + height % 2
        stream.width, stream.height, stream.pix_fmt = even_w, even_h, "yuv420p"
        stream.options = {"crf": "23", "preset": "veryfast"}

        def write(image: np.ndarray) -> None:
            if (even_w, even_h) != (width, height):
                image = cv2.copyMakeBorder(
                    image, 0, even_h - height, 0, even_w - width, cv2.BORDER_REPLICATE
                )
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="bgr24")
            for packet in stream.encode(frame):
                container.mux(packet)

        def close() -> None:
            for packet in stream.encode():
                container.mux(packet)
            container.close()

        return cls("h264", write, close)

    @classmethod
    def _opencv(cls, path: Path, width: int, height: int, fps: float) -> _Encoder:
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"VP90"), fps, (width, height))
        codec = "vp9"
        if not writer.isOpened():  # an OpenCV built without VP9: MPEG-4 Part 2, at least
            writer = cv2.VideoWriter(
                str(path), cv2.VideoWriter.fourcc(*"mp4v"), fps, (width, height)
            )
            codec = "mpeg4"
        return cls(codec, writer.write, writer.release)
