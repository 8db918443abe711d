"""One benchmark cell: a method run over one sequence, scored, its tracks kept.

:func:`run_cell` is what every executor runs, in-process or in a worker. Scoring,
track collection, recording and previews are observers of the pipeline: it calls
them and knows nothing about them.
"""

from __future__ import annotations

import time
import traceback
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from spot_framework.datasets.base import GroundTruth
from spot_framework.datasets.base import Sequence as VideoSequence
from spot_framework.datasets.cdnet import PixelTruth
from spot_framework.errors import is_stage_failure
from spot_framework.methods import Method
from spot_framework.pipeline import FrameResult, Observer, Pipeline
from spot_framework.scoring.detection import DetectionCounts
from spot_framework.scoring.families import (
    SCORE_KEYS,
    Finished,
    PixelFrame,
    ScoreFamily,
    SequencePairs,
    SequenceSettings,
    score_families,
)
from spot_framework.scoring.sequence import SequenceScorer
from spot_framework.scoring.settings import Scoring
from spot_framework.types import Frame, ImageArray


@dataclass
class CellResult:
    """The outcome of one method on one sequence.

    ``scores`` holds every score family's fields for the sequence
    (:mod:`spot_framework.scoring.families`), in the row's order. A cell without
    ground truth (``video:``, ``images:``) or without a result (a failed cell) has no
    score: the built-in scores are ``None`` (``null`` in JSON, "-" in tables), and it
    is left out of rankings and dataset aggregates.
    """

    method: str
    dataset: str
    sequence: str
    frames: int = 0
    scores: dict[str, Any] = field(default_factory=lambda: dict.fromkeys(SCORE_KEYS))
    counts: dict[str, Any] | None = None  # what the dataset figures are combined from
    seconds: float = 0.0
    fps: float = 0.0
    status: str = "ok"
    protocol: str = "final"
    max_size: float | None = None
    mot_threshold: float | None = None  # the IoU of a MOT match (1e-7: any overlap)
    error: str | None = None
    stage_seconds: dict[str, float] = field(default_factory=dict)
    scaled: dict[str, Any] | None = None
    """The object size the sequence declared and the ``[scale]`` values it gave the
    method (``None``: none scaled)."""

    def as_row(self) -> dict[str, Any]:
        """The cell as results.json holds it: its names, then every score, then how it
        ran (a cell whose method was not scaled says nothing of it)."""
        row: dict[str, Any] = {
            "method": self.method,
            "dataset": self.dataset,
            "sequence": self.sequence,
            "frames": self.frames,
            **self.scores,
            "counts": self.counts,
            "seconds": self.seconds,
            "fps": self.fps,
            "status": self.status,
            "protocol": self.protocol,
            "max_size": self.max_size,
            "mot_threshold": self.mot_threshold,
            "error": self.error,
            "stage_seconds": dict(self.stage_seconds),
        }
        if self.scaled is not None:
            row["scaled"] = self.scaled
        return row


def unproduced(seen: int, stop: int, scored: range | None) -> Iterator[int]:
    """The scored frames (all, if ``scored`` is ``None``) after ``seen``, the last one
    produced, and before ``stop``: frames skipped (``on_error=skip``) or never reached,
    whose boxes are missed."""
    return (index for index in range(seen + 1, stop) if scored is None or index in scored)


class ScoringObserver:
    """Scores each frame against the ground truth as the pipeline produces it (only
    the frames of ``scored``, when the sequence scores some frames only)."""

    def __init__(
        self, truth: GroundTruth, scorer: SequenceScorer, scored: range | None = None
    ) -> None:
        self.truth = truth
        self.scorer = scorer
        self.scored = scored
        self.last = DetectionCounts()
        self.seen = -1  # the last frame index the pipeline produced

    def on_frame(self, frame: Frame, preprocessed: ImageArray, result: FrameResult) -> None:
        self.miss_until(frame.index)  # frames skipped since the last (``on_error=skip``)
        self.seen = frame.index
        if self.scored is not None and frame.index not in self.scored:
            return
        gt = self.truth.for_frame(frame.index)
        tracks = result.tracks
        self.last = self.scorer.update(gt.ids, gt.xyxy, tracks.ids, tracks.xyxy, frame.index)

    def miss_until(self, stop: int) -> None:
        """Count the ground truth of the frames after the last one produced and before
        ``stop`` as missed: frames skipped, or never reached."""
        empty = np.zeros(0, np.int64), np.zeros((0, 4))
        for index in unproduced(self.seen, min(stop, self.truth.num_frames), self.scored):
            gt = self.truth.for_frame(index)
            self.scorer.update(gt.ids, gt.xyxy, *empty, index)
        self.seen = max(self.seen, stop - 1)


class PixelObserver:
    """Hands each scored frame's final mask and its CDnet-style pixel labels to the
    pixel-level score families."""

    def __init__(self, truth: PixelTruth, families: Sequence[ScoreFamily]) -> None:
        self.truth = truth
        self.states = [family.start(SequenceSettings()) for family in families]
        self.seen = -1

    def on_frame(self, frame: Frame, preprocessed: ImageArray, result: FrameResult) -> None:
        self._miss_until(frame.index)  # frames skipped since the last (``on_error=skip``)
        self.seen = frame.index
        if self.truth.scored(frame.index):
            self._update(frame.index, result.mask)

    def _update(self, index: int, mask: np.ndarray | None) -> None:
        labels = self.truth.labels(index)
        mask = np.zeros(labels.shape[:2], bool) if mask is None else mask
        pixels = PixelFrame(index, mask, labels, self.truth.roi)
        for state in self.states:
            state.update(pixels)

    def _miss_until(self, stop: int) -> None:
        for index in range(self.seen + 1, stop):
            if self.truth.scored(index):
                self._update(index, None)
        self.seen = max(self.seen, stop - 1)

    def finish(self, last: int) -> list[Finished]:
        """Each family's figures, with the scored frames up to ``last`` that the method
        never produced (skipped or never reached) counted as detecting nothing."""
        self._miss_until(last + 1)
        return [state.finish(SequencePairs()) for state in self.states]


class TrackCollector:
    """Keeps every reported track box, for the MOTChallenge output file."""

    def __init__(self) -> None:
        self.frames: list[np.ndarray] = []
        self.ids: list[np.ndarray] = []
        self.boxes: list[np.ndarray] = []

    def on_frame(self, frame: Frame, preprocessed: ImageArray, result: FrameResult) -> None:
        tracks = result.tracks
        self.frames.append(np.full(len(tracks), frame.index, np.int64))
        self.ids.append(np.asarray(tracks.ids))
        self.boxes.append(np.asarray(tracks.xyxy))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if not self.frames:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 4))
        return (
            np.concatenate(self.frames),
            np.concatenate(self.ids),
            np.concatenate(self.boxes).reshape(-1, 4),
        )


def run_cell(
    method: Method,
    sequence: VideoSequence,
    *,
    dataset: str,
    scoring: Scoring = Scoring(),
    label: str | None = None,
    observers: Sequence[Observer] = (),
    score_failed: bool = False,
) -> CellResult:
    """Run ``method`` over ``sequence`` and score it; a raising stage fails the cell only.

    ``scoring``: the protocol, the size limit (``None``: the sequence's own) and the
    MOT threshold. ``observers`` see every frame after it is scored (a recorder, a
    track collector, progress). Frames with ground truth but no output (the method's
    warm-up included) count their boxes as missed. A failed cell has no score, unless
    ``score_failed``: then it is scored as a run that stopped where it failed (its
    later boxes missed), as tuning scores a configuration that raises.
    """
    protocol, mot_threshold = scoring.protocol, scoring.mot_threshold
    # the method's [scale] values follow the objects' size the dataset declares
    object_size: float | None = getattr(sequence, "object_size", None)
    scaled = method.scaled_values(object_size)
    method = method.with_overrides(scaled) if scaled else method
    limit = scoring.max_size if scoring.max_size is not None else sequence.max_target_size
    result = CellResult(
        label or method.name,
        dataset,
        sequence.name,
        protocol=protocol,
        max_size=limit,
        mot_threshold=mot_threshold,
    )
    if scaled:
        source = getattr(sequence, "object_size_source", None) or "declared"
        result.scaled = {"object_size": object_size, "source": source, "values": scaled}
    truth = sequence.ground_truth
    families = score_families()
    scorer = SequenceScorer(protocol, limit, mot_threshold, families=families)
    frames_scored: range | None = getattr(sequence, "scored_frames", None)
    pixel_truth: PixelTruth | None = getattr(sequence, "pixel_truth", None)
    pixels = None if pixel_truth is None else PixelObserver(pixel_truth, families.at("pixels"))
    watchers: list[Observer] = [] if pixels is None else [pixels]
    scored = None
    if truth is not None:
        scored = ScoringObserver(truth, scorer, frames_scored)
        watchers.append(scored)
        for observer in observers:  # a recorder logs each frame's counts beside its boxes
            bind = getattr(observer, "bind_scoring", None)
            if bind is not None:
                bind(scored)
    watchers.extend(observers)
    stage_seconds: dict[str, float] = {}
    decided = 0  # frames the background model decided (not in its warm-up)
    start = time.perf_counter()
    try:
        pipeline = Pipeline(method)
        for frame_result in pipeline.run(sequence.frames(), observers=watchers):
            result.frames += 1
            decided += frame_result.foreground.ready
            for kind, seconds in frame_result.seconds.items():
                stage_seconds[kind] = stage_seconds.get(kind, 0.0) + seconds
    except BaseException as error:  # a plugin's failure is this cell's, not the run's
        if not is_stage_failure(error):
            raise
        frames = traceback.extract_tb(error.__traceback__)
        where = f" at {frames[-1].filename}:{frames[-1].lineno}" if frames else ""
        result.status = "failed"
        what: object = error
        if isinstance(error, SystemExit):
            what = f"a stage called sys.exit({error})"
        elif isinstance(error, KeyboardInterrupt):
            what = "a stage raised it (no Ctrl-C was pressed)"
        result.error = f"{type(error).__name__}: {what}{where}"
    result.seconds = time.perf_counter() - start
    if result.status == "ok" and result.frames and not decided:
        warnings.warn(
            f"{result.method} on {sequence.name}: no decision in any of its {result.frames} "
            "frames (the sequence is shorter than the method's warm-up?): every box is "
            "counted as missed",
            stacklevel=2,
        )
    # fps of the method itself: reading or rendering the frames is not its cost
    busy = sum(stage_seconds.values())
    result.fps = result.frames / busy if busy > 0 else 0.0
    result.stage_seconds = stage_seconds
    if scored is not None and truth is not None and (result.status == "ok" or score_failed):
        scored.miss_until(truth.num_frames)  # frames the method never produced are misses
        scores = scorer.result()
        # each family's fields, in the families' order (one a family left out: none)
        result.scores = {k: scores.get(k) for f in families.at("boxes") for k in f.fields()}
        result.counts = scores["counts"]
    if pixels is not None and (result.status == "ok" or score_failed):
        for finished in pixels.finish(sequence.num_frames - 1):
            result.scores |= finished.figures
            result.counts = {**(result.counts or {}), **finished.counts}
    return result
