"""Recording observer: an MCAP file for Foxglove (the preview video is ``preview``'s).

MCAP choice: protobuf messages with Foxglove's own schemas
(``foxglove-schemas-protobuf``, registered through ``mcap-protobuf-support``'s
``register_schema``), so that Foxglove recognises ``foxglove.CompressedImage`` and
``foxglove.ImageAnnotations`` with no set-up; ``/metrics`` is a JSON channel (with a
JSON schema), which Foxglove's plot panel reads field by field.

Topics: ``/image`` (JPEG by default, quality 90, about a seventh of PNG's size;
PNG, lossless, on request, for targets too faint for JPEG), ``/foreground`` (the
final mask, always PNG: lossless and small), ``/detections`` and ``/ground_truth``
(boxes as closed line loops, a colour per topic), ``/tracks`` (a colour per track
id, the preview's, with the id as text), ``/errors`` (on scored frames: the tracks
the scoring counts as false positives, in red, and the ground-truth boxes it counts
as missed, in magenta, each labelled), ``/metrics`` (per-frame tp/fp/fn and stage
timings). ``log_time`` is the frame's time from a fixed start, 2000-01-01T00:00:00Z
(:data:`START_NS`), at the sequence's frame rate: the same file for the same run,
and a date Foxglove shows as one. ``foxglove_layout()`` is the path of a Foxglove
layout for these topics, shipped with the package. A metadata record,
``spot-framework``, says what made the file: method (label and full config as TOML),
dataset spec, sequence and project version. Files are written under a temporary name
and renamed once complete, so a killed run never leaves a truncated file.
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from spot_framework import strict_json
from spot_framework.datasets.base import GroundTruth
from spot_framework.files import temporary_path
from spot_framework.pipeline import FrameResult
from spot_framework.preview import track_colour
from spot_framework.types import Frame, ImageArray

COLOURS = {  # RGBA in [0, 1]
    "/ground_truth": (0.1, 0.9, 0.2, 1.0),
    "/detections": (1.0, 0.75, 0.1, 1.0),
    "/tracks": (0.2, 0.6, 1.0, 1.0),
    "false positive": (1.0, 0.15, 0.15, 1.0),
    "missed": (1.0, 0.2, 1.0, 1.0),
}
START_NS = 946_684_800 * 1_000_000_000
"""The log time of a sequence's first frame: 2000-01-01T00:00:00Z."""


def _rgba(bgr: tuple[int, int, int]) -> tuple[float, float, float, float]:
    b, g, r = bgr
    return r / 255, g / 255, b / 255, 1.0


def foxglove_layout() -> Path:
    """The Foxglove layout shipped for recorded cells (image with every annotation
    topic, the foreground, per-frame counts)."""
    from importlib import resources

    return Path(str(resources.files("spot_framework") / "data" / "foxglove" / "layout.json"))


METRICS_SCHEMA = {
    "type": "object",
    "properties": {
        "frame": {"type": "integer"},
        "tp": {"type": "integer"},
        "fp": {"type": "integer"},
        "fn": {"type": "integer"},
        "detections": {"type": "integer"},
        "tracks": {"type": "integer"},
        "ms": {"type": "object"},
    },
}


class McapRecorder:
    """Writes every frame, mask, box and track of one cell to an MCAP file."""

    def __init__(
        self,
        path: Path,
        *,
        truth: GroundTruth | None,
        scoring: Any = None,
        image_format: str = "jpeg",
        quality: int = 90,
        metadata: dict[str, str] | None = None,
    ) -> None:
        from mcap.writer import CompressionType, Writer

        if image_format not in ("jpeg", "png"):
            raise ValueError(f"image format must be 'jpeg' or 'png', got {image_format!r}")
        self.image_format, self.quality = image_format, quality
        self.path = Path(path)
        # one per process: two runs writing the same cell never share a temporary file
        self.temporary = temporary_path(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.temporary, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="spot-framework")
        if metadata:
            self._writer.add_metadata(name="spot-framework", data=dict(metadata))
        self._channels: dict[str, int] = {}
        self.truth = truth
        self.scoring = scoring
        self.annotations_written: dict[str, int] = {}

    def bind_scoring(self, scoring: Any) -> None:
        """Log the per-frame counts of this scoring observer on ``/metrics``."""
        self.scoring = scoring

    def _channel(self, topic: str, message_class: Any) -> int:
        if topic not in self._channels:
            from mcap_protobuf.schema import register_schema

            schema = register_schema(self._writer, message_class)
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding="protobuf", schema_id=schema
            )
        return self._channels[topic]

    def _json_channel(self, topic: str) -> int:
        if topic not in self._channels:
            schema = self._writer.register_schema(
                name="spot.FrameMetrics",
                encoding="jsonschema",
                data=json.dumps(METRICS_SCHEMA).encode(),
            )
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding="json", schema_id=schema
            )
        return self._channels[topic]

    def _write(self, topic: str, message: Any, time_ns: int) -> None:
        channel = self._channel(topic, type(message))
        self._writer.add_message(
            channel_id=channel,
            log_time=time_ns,
            publish_time=time_ns,
            data=message.SerializeToString(),
        )

    @staticmethod
    def _stamp(message: Any, time_ns: int) -> None:
        message.timestamp.seconds = time_ns // 1_000_000_000
        message.timestamp.nanos = time_ns % 1_000_000_000

    def _image(self, topic: str, image: np.ndarray, time_ns: int, *, lossless: bool) -> None:
        from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage

        kind = "png" if lossless or self.image_format == "png" else "jpeg"
        options = [cv2.IMWRITE_JPEG_QUALITY, self.quality] if kind == "jpeg" else []
        ok, encoded = cv2.imencode(f".{kind}", image, options)
        if not ok:
            raise OSError(f"{self.path}: {kind.upper()} encoding failed")
        message = CompressedImage(frame_id="camera", format=kind, data=encoded.tobytes())
        self._stamp(message, time_ns)
        self._write(topic, message, time_ns)

    def _boxes(
        self,
        topic: str,
        xyxy: np.ndarray,
        ids: np.ndarray | None,
        time_ns: int,
        *,
        colours: list[tuple[float, float, float, float]] | None = None,
        labels: list[str] | None = None,
    ) -> None:
        """Boxes as closed line loops, in the topic's colour or one each; a text per box
        (its id, or its label)."""
        from foxglove_schemas_protobuf.Color_pb2 import Color
        from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations
        from foxglove_schemas_protobuf.Point2_pb2 import Point2
        from foxglove_schemas_protobuf.PointsAnnotation_pb2 import PointsAnnotation
        from foxglove_schemas_protobuf.TextAnnotation_pb2 import TextAnnotation

        boxes = np.asarray(xyxy, np.float64).reshape(-1, 4)
        message = ImageAnnotations()
        for index, (x0, y0, x1, y1) in enumerate(boxes):
            r, g, b, a = colours[index] if colours is not None else COLOURS[topic]
            colour = Color(r=r, g=g, b=b, a=a)
            loop = PointsAnnotation(
                type=PointsAnnotation.LINE_LOOP,
                outline_color=colour,
                thickness=1.0,
                points=[
                    Point2(x=x0, y=y0),
                    Point2(x=x1, y=y0),
                    Point2(x=x1, y=y1),
                    Point2(x=x0, y=y1),
                ],
            )
            self._stamp(loop, time_ns)
            message.points.append(loop)
            words = labels[index] if labels is not None else None
            if words is None and ids is not None:
                words = str(int(ids[index]))
            if words is not None:
                text = TextAnnotation(
                    position=Point2(x=x0, y=max(y0 - 2, 0)),
                    text=words,
                    font_size=10.0,
                    text_color=colour,
                    background_color=Color(a=0.0),
                )
                self._stamp(text, time_ns)
                message.texts.append(text)
        self.annotations_written[topic] = self.annotations_written.get(topic, 0) + len(
            message.points
        )
        self._write(topic, message, time_ns)

    def _errors(self, frame: Frame, result: FrameResult, time_ns: int) -> None:
        """``/errors``: what the scoring counts against the method on this frame."""
        scorer = getattr(self.scoring, "scorer", None)
        scored = getattr(self.scoring, "scored", None)
        if self.truth is None or scorer is None:
            return
        if scored is not None and frame.index not in scored:
            return
        from spot_framework.scoring.detection import frame_errors

        gt = self.truth.for_frame(frame.index)
        false, missed = frame_errors(
            gt.xyxy, result.tracks.xyxy, protocol=scorer.protocol, max_size=scorer.max_size
        )
        boxes = np.vstack(
            [result.tracks.xyxy.reshape(-1, 4)[false], gt.xyxy.reshape(-1, 4)[missed]]
        )
        kinds = ["false positive"] * int(false.sum()) + ["missed"] * int(missed.sum())
        self._boxes(
            "/errors", boxes, None, time_ns, colours=[COLOURS[k] for k in kinds], labels=kinds
        )

    def on_frame(self, frame: Frame, preprocessed: ImageArray, result: FrameResult) -> None:
        time_ns = START_NS + int(round(frame.timestamp * 1e9))
        self._image("/image", frame.image, time_ns, lossless=False)
        self._image("/foreground", result.mask.astype(np.uint8) * 255, time_ns, lossless=True)
        self._boxes("/detections", result.detections.xyxy, None, time_ns)
        self._boxes(
            "/tracks",
            result.tracks.xyxy,
            result.tracks.ids,
            time_ns,
            colours=[_rgba(track_colour(int(i))) for i in result.tracks.ids],
        )
        if self.truth is not None:
            gt = self.truth.for_frame(frame.index)
            self._boxes("/ground_truth", gt.xyxy, gt.ids, time_ns)
        self._errors(frame, result, time_ns)
        counts = getattr(self.scoring, "last", None)
        metrics = {
            "frame": frame.index + 1,
            "detections": len(result.detections),
            "tracks": len(result.tracks),
            "ms": {k: round(v * 1e3, 3) for k, v in result.seconds.items()},
        }
        if counts is not None:
            metrics.update(tp=counts.tp, fp=counts.fp, fn=counts.fn)
        channel = self._json_channel("/metrics")
        self._writer.add_message(
            channel_id=channel,
            log_time=time_ns,
            publish_time=time_ns,
            data=strict_json.dumps(metrics).encode(),
        )

    def close(self, *, complete: bool = True) -> None:
        """Finish the file; rename it to its final name only when ``complete``. The
        temporary file is removed whenever it is not renamed, also when finishing it
        fails (a full disk)."""
        renamed = False
        try:
            self._writer.finish()  # type: ignore[no-untyped-call]
            self._file.close()
            if complete:
                self.temporary.replace(self.path)
                renamed = True
        finally:
            if not renamed:
                with contextlib.suppress(OSError):
                    self._file.close()
                self.temporary.unlink(missing_ok=True)
