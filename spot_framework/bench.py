"""One benchmark cell: a method run over one sequence, scored, its tracks kept.

:func:`run_cell` is what every executor runs, in-process or in a worker. Scoring,
track collection, recording and previews are observers of the pipeline: it calls
them and knows nothing about them.
"""

from __future__ import annotations

import math
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from spot_framework.datasets.base import GroundTruth
from spot_framework.datasets.base import Sequence as VideoSequence
from spot_framework.methods import Method
from spot_framework.pipeline import FrameResult, Observer, Pipeline
from spot_framework.scoring.detection import DetectionCounts, ProtocolName
from spot_framework.scoring.sequence import CELL_SCORES, SequenceScorer
from spot_framework.types import Frame, ImageArray


@dataclass
class CellResult:
    """The outcome of one method on one sequence."""

    method: str
    dataset: str
    sequence: str
    frames: int = 0
    precision: float = 0.0
    recall: float = 0.0
    f1: float = 0.0
    tp: int = 0
    fp: int = 0
    fn: int = 0
    mota: float = math.nan
    motp: float = math.nan
    idf1: float = math.nan
    idsw: int = 0
    hota: float = math.nan
    deta: float = math.nan
    assa: float = math.nan
    seconds: float = 0.0
    fps: float = 0.0
    status: str = "ok"
    protocol: str = "final"
    max_size: float | None = None
    error: str | None = None
    stage_seconds: dict[str, float] = field(default_factory=dict)

    def as_row(self) -> dict[str, Any]:
        return asdict(self)


class ScoringObserver:
    """Scores each frame against the ground truth as the pipeline produces it."""

    def __init__(self, truth: GroundTruth, scorer: SequenceScorer) -> None:
        self.truth = truth
        self.scorer = scorer
        self.last = DetectionCounts()

    def on_frame(self, frame: Frame, preprocessed: ImageArray, result: FrameResult) -> None:
        gt = self.truth.for_frame(frame.index)
        self.last = self.scorer.update(gt.ids, gt.xyxy, result.tracks.ids, result.tracks.xyxy)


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
    protocol: ProtocolName = "final",
    max_size: float | None = None,
    mot_threshold: float = 1e-7,
    on_frame: Callable[[int], None] | None = None,
    label: str | None = None,
    observers: Sequence[Observer] = (),
    collector: TrackCollector | None = None,
) -> CellResult:
    """Run ``method`` over ``sequence`` and score it; a raising stage fails the cell only.

    Frames with ground truth but no output (the method's warm-up included, or frames
    after a failure) count their boxes as missed.
    """
    limit = max_size if max_size is not None else sequence.max_target_size
    result = CellResult(
        label or method.name, dataset, sequence.name, protocol=protocol, max_size=limit
    )
    truth = sequence.ground_truth
    scorer = SequenceScorer(protocol=protocol, max_size=limit, mot_threshold=mot_threshold)
    watchers: list[Observer] = []
    if truth is not None:
        scoring = ScoringObserver(truth, scorer)
        watchers.append(scoring)
        for observer in observers:  # a recorder logs each frame's counts beside its boxes
            bind = getattr(observer, "bind_scoring", None)
            if bind is not None:
                bind(scoring)
    if collector is not None:
        watchers.append(collector)
    watchers.extend(observers)
    stage_seconds: dict[str, float] = {}
    start = time.perf_counter()
    try:
        pipeline = Pipeline(method)
        for frame_result in pipeline.run(sequence.frames(), observers=watchers):
            result.frames += 1
            for kind, seconds in frame_result.seconds.items():
                stage_seconds[kind] = stage_seconds.get(kind, 0.0) + seconds
            if on_frame is not None:
                on_frame(frame_result.index)
    except Exception as error:  # a plugin's failure is this cell's, not the run's
        frames = traceback.extract_tb(error.__traceback__)
        where = f" at {frames[-1].filename}:{frames[-1].lineno}" if frames else ""
        result.status = "failed"
        result.error = f"{type(error).__name__}: {error}{where}"
    result.seconds = time.perf_counter() - start
    # fps of the method itself: reading or rendering the frames is not its cost
    busy = sum(stage_seconds.values())
    result.fps = result.frames / busy if busy > 0 else 0.0
    result.stage_seconds = stage_seconds
    if truth is not None:
        # frames the method never produced are misses
        empty = np.zeros(0, np.int64), np.zeros((0, 4))
        for index in range(scorer.frames, truth.num_frames):
            gt = truth.for_frame(index)
            scorer.update(gt.ids, gt.xyxy, *empty)
        scores = scorer.result()
        for key in CELL_SCORES:
            setattr(result, key, scores[key])
    return result
