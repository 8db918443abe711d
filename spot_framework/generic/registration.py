"""Motion bookkeeping shared by the registration stages: from pairwise estimates to a
:class:`~spot_framework.types.Motion` per frame.

A registration stage keeps a *record* per frame (its features, or its image pyramid
and corners) and knows how to estimate the homography from one record into another.
:class:`MotionHistory` decides which pairs are estimated and composes the rest:

- ``chain``: each frame against the previous one; older frames by the product of the
  steps (``H_{t-k->t} = H_{t-1->t} H_{t-k->t-1}``). One estimate a frame. With
  ``reanchor > 0`` the oldest frame is also estimated directly every ``reanchor``
  frames and replaces the chained product.
- ``direct``: every history frame against the current one; a failed pair falls back to
  the chained product.
- ``keyframe``: each frame against a *keyframe*, the frame the estimates are anchored
  to; every other pair is composed through it (``H_{j->t} = H_{K->t} H_{K->j}^-1``).
  One estimate a frame, like ``chain``, but errors do not accumulate: while the
  keyframe stands, chaining the frame-to-frame homographies telescopes back to the
  direct estimate against the keyframe, so a still camera's product stays within one
  estimate's error of the identity however long the video. The current frame becomes
  the keyframe when the overlap with the old one falls below ``keyframe_overlap``, or
  when the estimate against it fails and the one against the previous frame does not.
  The last ``keyframes`` keyframes are kept, each with its place seen from the last
  frame, and each frame is estimated against the *oldest* of them it still overlaps
  by ``keyframe_overlap``: a shaking camera that comes back returns to its first
  keyframe, and the error a keyframe change brought in (one estimate's, made on the
  frame that was farthest out) leaves with it, where a single keyframe would keep it
  for the rest of the video (CDnet's cameraJitter/traffic: ``benchmarks/check_jitter.py``).

A failed estimate falls back to the chained product, then to the identity, and is
flagged in ``Motion.success``; nothing raises.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any, Generic, Literal, TypeVar

import numpy as np

from spot_framework.types import FloatArray, Motion

Record = TypeVar("Record")
Mode = Literal["chain", "direct", "keyframe"]


def plausible(homography: FloatArray, max_scale_change: float) -> bool:
    """Finite, not degenerate, area scaled by at most ``max_scale_change``, near-affine."""
    if not np.all(np.isfinite(homography)) or abs(homography[2, 2]) < 1e-12:
        return False
    h = homography / homography[2, 2]
    area = float(np.linalg.det(h[:2, :2]))
    limit = max_scale_change
    return (1 - limit) <= area <= (1 + limit) and float(np.abs(h[2, :2]).max()) < 1e-3


def overlap(homography: FloatArray, width: int, height: int) -> float:
    """About how much of a frame still overlaps its image under ``homography`` (0-1).

    From the corners' largest horizontal and vertical displacement: cheap, and exact
    for a translation.
    """
    corners = np.array([[0, 0, 1], [width, 0, 1], [width, height, 1], [0, height, 1]], float)
    mapped = corners @ homography.T
    mapped = mapped[:, :2] / mapped[:, 2:]
    shift = np.abs(mapped - corners[:, :2]).max(axis=0)
    return float(max(0.0, 1 - shift[0] / width) * max(0.0, 1 - shift[1] / height))


class MotionHistory(Generic[Record]):
    """Homographies of the ``history`` earlier frames into the current one.

    ``estimate(earlier, current, guess)`` returns the homography mapping the earlier
    record's frame into the current one's, or None when it is unreliable; ``guess`` is
    the same pair's homography one frame ago (a starting point for a search; a stage
    may ignore it).
    """

    def __init__(
        self,
        estimate: Callable[[Record, Record, FloatArray], FloatArray | None],
        *,
        history: int,
        mode: Mode = "chain",
        reanchor: int = 0,
        keyframe_overlap: float = 0.8,
        keyframes: int = 1,
    ) -> None:
        self._estimate = estimate
        self.history = history
        self.mode = mode
        self.reanchor = reanchor
        self.keyframe_overlap = keyframe_overlap
        self.keyframe_pool = max(1, keyframes)
        self.reset()

    @classmethod
    def of(
        cls, estimate: Callable[[Record, Record, FloatArray], FloatArray | None], config: Any
    ) -> MotionHistory[Record]:
        """The bookkeeping a registration stage's config asks for (its ``history``,
        ``mode``, ``reanchor``, ``keyframe_overlap`` and ``keyframes`` fields)."""
        return cls(
            estimate,
            history=config.history,
            mode=config.mode,
            reanchor=config.reanchor,
            keyframe_overlap=config.keyframe_overlap,
            keyframes=getattr(config, "keyframes", 1),
        )

    def reset(self) -> None:
        self._records: deque[Record] = deque(maxlen=self.history)
        self._chain: list[FloatArray] = []  # the earlier frames into the last one
        self._chain_ok: list[bool] = []
        self._frames_seen = 0
        self._keyframe: Record | None = None
        self._from_keyframe: FloatArray = np.eye(3)  # the keyframe into the last frame
        # the keyframes kept, oldest first, each with its map into the last frame
        self._pool: list[tuple[Record, FloatArray]] = []
        self.keyframes = 0  # keyframes chosen since the reset (for tests and reports)
        self.returns = 0  # returns to an older keyframe kept in the pool

    def to_last(self, lag: int) -> FloatArray | None:
        """The homography from ``lag`` frames before the last one registered into it,
        or None when it is not known (fewer frames, or a failed estimate)."""
        if not 1 <= lag <= len(self._chain) or not self._chain_ok[lag - 1]:
            return None
        return self._chain[lag - 1]

    def update(self, current: Record, size: tuple[int, int]) -> Motion:
        """Register ``current`` (of a ``(width, height)`` frame); its Motion."""
        self._frames_seen += 1
        count = len(self._records)
        if count == 0:
            self._records.append(current)
            self._set_keyframe(current, np.eye(3))
            return Motion.empty()
        if self.mode == "keyframe":
            homographies, success = self._keyframe_motion(current, count, size)
        else:
            homographies, success = self._pairwise_motion(current, count)
        homographies = [h / h[2, 2] for h in homographies]
        self._chain, self._chain_ok = homographies, success
        self._records.append(current)
        return Motion(np.array(homographies), np.array(success, dtype=bool))

    def _chained(self, step: FloatArray | None, count: int) -> tuple[list[FloatArray], list[bool]]:
        ok = step is not None
        step_h = step if step is not None else np.eye(3)
        chained = [step_h] + [step_h @ h for h in self._chain[: count - 1]]
        return chained, [ok] + [ok and flag for flag in self._chain_ok[: count - 1]]

    def _pairwise_motion(self, current: Record, count: int) -> tuple[list[FloatArray], list[bool]]:
        guess = self._chain[0] if self._chain else np.eye(3)
        step = self._estimate(self._records[-1], current, guess)
        homographies, success = self._chained(step, count)
        if self.mode == "direct":
            for lag in range(2, count + 1):
                # the pair one frame ago was lag - 1 apart: its guess is that frame's
                # homography from the same earlier frame, one step further
                guess = self._chain[lag - 2] if lag - 2 < len(self._chain) else np.eye(3)
                direct = self._estimate(self._records[-lag], current, guess)
                if direct is not None:
                    homographies[lag - 1] = direct
                success[lag - 1] = direct is not None
        elif self.reanchor and self._frames_seen % self.reanchor == 0 and count > 1:
            direct = self._estimate(self._records[0], current, homographies[count - 1])
            if direct is not None:
                homographies[count - 1] = direct
                success[count - 1] = True
        return homographies, success

    def _keyframe_motion(
        self, current: Record, count: int, size: tuple[int, int]
    ) -> tuple[list[FloatArray], list[bool]]:
        assert self._keyframe is not None
        from_keyframe = self._return_to_older(current, size)
        if from_keyframe is None:
            from_keyframe = self._estimate(self._keyframe, current, self._from_keyframe)
        if from_keyframe is None:
            # lost the keyframe: the previous frame, and the current one anchors from now on
            guess = self._chain[0] if self._chain else np.eye(3)
            step = self._estimate(self._records[-1], current, guess)
            homographies, success = self._chained(step, count)
            self._follow(step)
            self._set_keyframe(current, np.eye(3))
            return homographies, success
        # the last frame's place seen from the keyframe: H_{last->t} = H_{K->t} H_{K->last}^-1
        step = from_keyframe @ np.linalg.inv(self._from_keyframe)
        homographies, success = self._chained(step, count)
        self._follow(step)
        if overlap(from_keyframe, *size) < self.keyframe_overlap:
            self._set_keyframe(current, np.eye(3))
        else:
            self._from_keyframe = from_keyframe
            self._pool[-1] = (self._keyframe, from_keyframe)
        return homographies, success

    def _return_to_older(self, current: Record, size: tuple[int, int]) -> FloatArray | None:
        """The estimate against the oldest kept keyframe older than the current one that
        the last frame still overlaps by ``keyframe_overlap``, which becomes the
        keyframe again (and the keyframes after it are dropped); None when there is
        none, or its estimate fails."""
        for position, (record, to_last) in enumerate(self._pool[:-1]):
            if overlap(to_last, *size) < self.keyframe_overlap:
                continue
            found = self._estimate(record, current, to_last)
            if found is None:
                return None
            del self._pool[position + 1 :]
            self._keyframe, self._from_keyframe = record, to_last
            self.returns += 1
            return found
        return None

    def _follow(self, step: FloatArray | None) -> None:
        """Move every kept keyframe's map on to the current frame by ``step``
        (H_{K->t} = H_{last->t} H_{K->last}); a keyframe whose place is lost (no step)
        is forgotten."""
        if step is None:
            self._pool = []
            return
        self._pool = [(record, step @ to_last) for record, to_last in self._pool]

    def _set_keyframe(self, record: Record, from_keyframe: FloatArray) -> None:
        self._keyframe = record
        self._from_keyframe = from_keyframe
        self._pool.append((record, from_keyframe))
        del self._pool[: -self.keyframe_pool]
        self.keyframes += 1
