"""The benchmark: methods x sequences, each cell run and scored on its own.

This is the in-process core of ``spot-bench run``: :func:`run_cell` runs one method
over one sequence and scores it. Executors, resumable results and reports build on it.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

from spot_framework.datasets.base import Sequence
from spot_framework.methods import Method
from spot_framework.pipeline import Pipeline
from spot_framework.scoring.detection import DetectionCounts, ProtocolName, count_frame


@dataclass
class CellResult:
    """The outcome of one method on one sequence."""

    method: str
    dataset: str
    sequence: str
    frames: int = 0
    tp: int = 0
    fp: int = 0
    fn: int = 0
    precision: float = 0.0
    recall: float = 0.0
    f1: float = 0.0
    seconds: float = 0.0
    fps: float = 0.0
    protocol: str = "final"
    status: str = "ok"
    error: str | None = None
    stage_seconds: dict[str, float] = field(default_factory=dict)

    def as_row(self) -> dict[str, Any]:
        return asdict(self)


def run_cell(
    method: Method,
    sequence: Sequence,
    *,
    dataset: str,
    protocol: ProtocolName = "final",
    max_size: float | None = None,
    on_frame: Callable[[int], None] | None = None,
    label: str | None = None,
) -> CellResult:
    """Run ``method`` over ``sequence`` and score it; a raising stage fails the cell only.

    Frames with ground truth but no output (the method's warm-up included) count
    their boxes as missed.
    """
    result = CellResult(label or method.name, dataset, sequence.name, protocol=protocol)
    truth = sequence.ground_truth
    limit = max_size if max_size is not None else sequence.max_target_size
    counts = DetectionCounts()
    stage_seconds: dict[str, float] = {}
    start = time.perf_counter()
    try:
        pipeline = Pipeline(method)
        for frame_result in pipeline.run(sequence.frames()):
            result.frames += 1
            for kind, seconds in frame_result.seconds.items():
                stage_seconds[kind] = stage_seconds.get(kind, 0.0) + seconds
            if truth is not None:
                counts += count_frame(
                    truth.for_frame(frame_result.index).xyxy,
                    frame_result.tracks.xyxy,
                    protocol=protocol,
                    max_size=limit,
                )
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
    if truth is not None and result.status == "ok":
        # frames the method never produced (none when it ran to the end) are misses
        for index in range(result.frames, truth.num_frames):
            counts += DetectionCounts(fn=len(truth.for_frame(index)))
    result.tp, result.fp, result.fn = counts.tp, counts.fp, counts.fn
    result.precision, result.recall, result.f1 = counts.precision, counts.recall, counts.f1
    return result
