"""Run a method over frames, lazily, one frame at a time.

The pipeline calls the six stages in order and yields a :class:`FrameResult` per
frame. Anything that wants to see the intermediate values (a recorder, a preview
writer, a live viewer) is an :class:`Observer`: the pipeline calls it and knows
nothing else about it.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator, Sequence
from concurrent import futures
from dataclasses import dataclass, field
from functools import partial
from typing import Any, Protocol

import numpy as np

from spot_framework.errors import StageContractError
from spot_framework.stages import STAGE_KINDS, StageKind
from spot_framework.threads import Worker, budget
from spot_framework.types import Detections, Foreground, Frame, ImageArray, Motion, Tracks


@dataclass(frozen=True)
class FrameResult:
    """Everything the pipeline produced for one frame.

    Attributes
    ----------
    index : int
        The frame's index in its sequence.
    motion : Motion
        The registration stage's output.
    foreground : Foreground
        The background model's output, before denoising.
    mask : ndarray, shape (H, W), dtype bool
        The final mask, after the denoiser.
    detections : Detections
        The regions found in ``mask``.
    tracks : Tracks
        The associator's reported tracks.
    seconds : dict
        Wall-clock seconds spent in each stage kind for this frame.
    """

    index: int
    motion: Motion
    foreground: Foreground
    mask: np.ndarray
    detections: Detections
    tracks: Tracks
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def total_seconds(self) -> float:
        return sum(self.seconds.values())


class Observer(Protocol):
    """Sees every frame the pipeline processes (all methods are optional)."""

    def on_frame(self, frame: Frame, preprocessed: ImageArray, result: FrameResult) -> None:
        """Called after each frame, with its raw and preprocessed image."""


class _Named(Protocol):
    @property
    def name(self) -> str: ...


class BuildableStage(Protocol):
    """One stage of a composition: its kind, its entry's name, a fresh instance."""

    @property
    def kind(self) -> StageKind: ...

    @property
    def entry(self) -> _Named: ...

    def build(self) -> Any: ...


class Composition(Protocol):
    """What a pipeline runs: a stage of each kind (a resolved
    :class:`~spot_framework.methods.Method` is one)."""

    @property
    def stages(self) -> tuple[BuildableStage, ...]: ...


def _as_frame(item: Frame | ImageArray, index: int, fps: float) -> Frame:
    if isinstance(item, Frame):
        return item
    return Frame(index=index, image=np.asarray(item), timestamp=index / fps)


_CONTRACT: dict[str, tuple[str, Any]] = {
    "preprocessor": ("an image", np.uint8),
    "background": ("a mask", np.bool_),
    "denoiser": ("a mask", np.bool_),
}


def check_output(kind: str, name: str, output: Any, size: tuple[int, int]) -> None:
    """A stage's output on a sequence's first frame against its kind's contract
    (docs/writing-plugins.md); a :class:`StageContractError` naming the stage if not.

    Images and masks keep the frame's ``size`` (H, W), else every box would be scored
    in the wrong coordinates; masks have two dimensions; an image is uint8 (a float
    image, on another scale, would meet thresholds meant for 0-255) and a mask bool.
    Other kinds' outputs are checked by their types (:class:`Detections`, :class:`Tracks`).
    """
    if kind not in _CONTRACT:
        return
    what, dtype = _CONTRACT[kind]
    value = np.asarray(output.mask if isinstance(output, Foreground) else output)
    height, width = size
    shape = value.shape
    dims = (2,) if what == "a mask" else (2, 3)
    if len(shape) not in dims or shape[:2] != (height, width):
        got = "x".join(str(n) for n in shape[1::-1]) if len(shape) >= 2 else str(shape)
        raise StageContractError(
            f"{kind} stage {name!r} returned {what} of {got} for a {width}x{height} frame: "
            "a stage's images and masks keep the frame's size"
        )
    if value.dtype != dtype:
        raise StageContractError(
            f"{kind} stage {name!r} returned {what} of dtype {value.dtype}: a {kind}'s "
            f"output is {np.dtype(dtype).name} (docs/writing-plugins.md)"
        )


FOREGROUND_LAG = 2
"""Frames between the mask a registration observes and the frame it then registers."""

OVERLAP_FROM = 0.001
"""Seconds of preprocessing and registration a frame, from which :meth:`Pipeline.run`
overlaps them with the later stages by default."""


class Pipeline:
    """The stages of one method, instantiated, with their state across frames.

    Parameters
    ----------
    method
        A resolved method (see :func:`spot_framework.load_method`).
    """

    def __init__(self, method: Composition) -> None:
        self.method = method
        self.stages: dict[StageKind, Any] = {s.kind: s.build() for s in method.stages}
        self.names: dict[StageKind, str] = {s.kind: s.entry.name for s in method.stages}
        self._checked = False
        # a registration that asks for the foreground (``observe_foreground``) gets
        # frame n - 2's final mask before it registers frame n: the latest one that is
        # always finished, serial or overlapped, so both runs give the same results
        self._observes = callable(getattr(self.stages["registration"], "observe_foreground", None))
        self._masks: dict[int, np.ndarray] = {}
        self._fronts = self._backs = 0

    def reset(self) -> None:
        """Forget all state: the next frame starts a new sequence."""
        for stage in self.stages.values():
            stage.reset()
        self._checked = False
        self._masks = {}
        self._fronts = self._backs = 0

    def _hint(self) -> np.ndarray | None:
        """The mask handed with the next frame to register (FOREGROUND_LAG frames back)."""
        number = self._fronts
        self._fronts += 1
        return self._masks.get(number - FOREGROUND_LAG) if self._observes else None

    def process(self, frame: Frame, observers: Sequence[Observer] = ()) -> FrameResult:
        """Run every stage on one frame."""
        return self._back(self._front(frame, self._hint()), observers)

    def _front(self, frame: Frame, foreground: np.ndarray | None) -> _Front:
        """The preprocessor and the registration on one frame (``foreground``: the mask
        an observing registration is handed first, or None)."""
        clock = time.perf_counter
        stages = self.stages
        start = clock()
        image = stages["preprocessor"].preprocess(frame.image)
        seconds = {"preprocessor": (now := clock()) - start}
        if foreground is not None:
            stages["registration"].observe_foreground(foreground)
        motion = stages["registration"].register(image)
        seconds["registration"] = clock() - now
        return _Front(frame, image, motion, seconds)

    def _back(self, front: _Front, observers: Sequence[Observer]) -> FrameResult:
        """The background model, the denoiser, the regions and the associator on the
        frame :meth:`_front` prepared, then the observers."""
        frame, image, motion, seconds = front.frame, front.image, front.motion, front.seconds
        clock = time.perf_counter
        stages = self.stages
        start = clock()
        foreground = stages["background"].apply(image, motion)
        seconds["background"] = (now := clock()) - start
        mask = stages["denoiser"].denoise(foreground.mask)
        seconds["denoiser"] = (start := clock()) - now
        if self._observes:
            self._masks[self._backs] = mask
            self._masks.pop(self._backs - FOREGROUND_LAG, None)
            self._backs += 1
        if not self._checked:
            size = frame.image.shape[:2]
            outputs: dict[StageKind, Any] = {
                "preprocessor": image, "background": foreground, "denoiser": mask
            }  # fmt: skip
            for kind, output in outputs.items():
                check_output(kind, self.names[kind], output, size)
            self._checked = True
        detections = stages["regions"].extract(mask)
        seconds["regions"] = (now := clock()) - start
        tracks = stages["associator"].associate(detections, motion)
        seconds["associator"] = clock() - now

        result = FrameResult(frame.index, motion, foreground, mask, detections, tracks, seconds)
        for observer in observers:
            observer.on_frame(frame, image, result)
        return result

    def run(
        self,
        frames: Iterable[Frame | ImageArray],
        *,
        observers: Sequence[Observer] = (),
        fps: float = 10.0,
        reset: bool = True,
        overlap: bool | None = None,
    ) -> Iterator[FrameResult]:
        """Yield one result per frame; frames are pulled one at a time.

        Parameters
        ----------
        frames
            :class:`Frame` objects or bare uint8 arrays (indexed from 0 at ``fps``).
        observers
            Called after each frame (see :class:`Observer`).
        fps
            Frame rate used to time-stamp bare arrays.
        reset
            Reset every stage first (a new sequence).
        overlap
            Read, preprocess and register frame ``t + 1`` on a second thread while the
            later stages process frame ``t``. Each stage sees the same frames in the
            same order either way, so the results are the same; an error is raised
            where the serial run would raise it, after the frames before it are
            yielded. ``None`` (the default) decides on the second frame: overlap when
            the cell's thread budget (:func:`spot_framework.threads.budget`) is at
            least two and that frame's preprocessing and registration took at least
            :data:`OVERLAP_FROM` seconds (handing a frame to the thread costs about a
            tenth of a millisecond: on small frames, or with no registration, it
            would cost more than it saves).
        """
        if reset:
            self.reset()
        source = enumerate(frames)
        if overlap is None:
            for index, item in source:
                front = self._front(_as_frame(item, index, fps), self._hint())
                yield self._back(front, observers)
                if index >= 1:
                    cost = front.seconds["preprocessor"] + front.seconds["registration"]
                    overlap = cost >= OVERLAP_FROM and budget() > 1
                    break
        if overlap:
            yield from self._overlapped(source, observers, fps)
            return
        for index, item in source:
            yield self.process(_as_frame(item, index, fps), observers)

    def _overlapped(
        self,
        source: Iterator[tuple[int, Frame | ImageArray]],
        observers: Sequence[Observer],
        fps: float,
    ) -> Iterator[FrameResult]:
        def front(hint: np.ndarray | None) -> _Front | None:
            """The next frame, read and registered, or None at the end."""
            item = next(source, None)
            return None if item is None else self._front(_as_frame(item[1], item[0], fps), hint)

        worker = Worker("spot-pipeline-front")
        finished = False
        try:
            pending = worker.submit(partial(front, self._hint()))
            futures.wait([pending])  # an interrupt or a cell's time limit is raised here
            prepared, failure = _outcome(pending)
            while prepared is not None:
                pending = worker.submit(partial(front, self._hint()))
                result = self._back(prepared, observers)
                # frame t + 1 is ready before frame t is yielded: nothing of this
                # pipeline runs while the consumer has control (a benchmark timing
                # another method between frames times that method alone)
                futures.wait([pending])
                prepared, next_failure = _outcome(pending)
                yield result
                failure = next_failure
            if failure is not None:  # raised where the serial run would raise it
                raise failure
            finished = True
        except GeneratorExit:  # the consumer stopped early
            finished = True
            raise
        finally:
            # once finished or stopped, the frame in flight ends before the stages are
            # used again (a consumer may reset and rerun); on an error or an interrupt it
            # is left to its daemon thread (it may be the call that never returns)
            worker.close(wait=finished)


def _outcome(done: futures.Future[_Front | None]) -> tuple[_Front | None, BaseException | None]:
    """A finished front's frame, or the exception it raised."""
    failure = done.exception()
    return (None, failure) if failure is not None else (done.result(), None)


@dataclass(frozen=True)
class _Front:
    """A frame after the preprocessor and the registration."""

    frame: Frame
    image: ImageArray
    motion: Motion
    seconds: dict[str, float]


__all__ = ["STAGE_KINDS", "Composition", "FrameResult", "Observer", "Pipeline"]
