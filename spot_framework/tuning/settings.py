"""A tune's settings as objects: how its space is explored, and what it is tuned for.

With :class:`spot_framework.jobs.Execution` (where the samples are scored) and
:class:`spot_framework.scoring.settings.Scoring` (how), they are everything
:func:`spot_framework.tuning.tune.tune_method` takes besides the method, the data and
the output folder.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

Surrogate = Literal["rf", "et", "gp", "ensemble", "rbf", "rbf+rf", "auto"]
"""The surrogate models sherlock may fit (see :mod:`spot_framework.tuning.explorers`)."""
DEFAULT_SURROGATE: Surrogate = "rbf+rf"

DEFAULT_POOL = 50_000
"""Candidates sherlock predicts per step on a larger space (see
:func:`spot_framework.tuning.explorers.sherlock`)."""


@dataclass(frozen=True)
class SherlockOptions:
    """sherlock's knobs (:mod:`spot_framework.tuning.explorers` explains each): the
    seed, the surrogate (one, or one per objective), the initial design's size
    (``None``: a quarter of a small budget), the schedule of steps, the optimistic
    step's ``kappa``, the spread step's ``margin``, the ``patience`` (samples in a row
    off the front before it stops), the objectives' log scale, the knobs' transform,
    the batch of proposals scored together, and the candidate ``pool``."""

    seed: int = 0
    surrogate: Surrogate | Sequence[Surrogate] = DEFAULT_SURROGATE
    initial: int | None = None
    schedule: Sequence[str] = ("exploit", "spread", "neighbour", "optimistic", "neighbour")
    kappa: float = 2.0
    margin: float = 1.0
    patience: int | None = None
    log_objectives: bool = True
    transform: Literal["scale", "rank"] = "rank"
    batch: int = 1
    pool: int | None = DEFAULT_POOL


@dataclass(frozen=True)
class ExplorerSettings:
    """How a space is explored.

    Parameters
    ----------
    strategy
        ``grid`` (every configuration, shared work), ``random`` or ``sherlock``.
    budget
        Samples per sequence: ``N``, or ``P%`` of the space; ``None``: all of it.
    seed
        The explorer's random seed.
    batch
        sherlock: configurations proposed per step and scored together (``None``: one
        per job). The samples depend on it, not on the executor.
    surrogate
        sherlock's surrogate model (``None``: :data:`DEFAULT_SURROGATE`).
    patience
        sherlock: stop after this many samples in a row that did not enter the front.
    pool
        sherlock, on a space larger than this: the candidates its models predict per
        step (a fresh random draw, with the measured front's neighbours); ``None``:
        all of them.
    """

    strategy: str = "grid"
    budget: str | None = None
    seed: int = 0
    batch: int | None = None
    surrogate: str | None = None
    patience: int | None = None
    pool: int | None = DEFAULT_POOL

    def batch_for(self, jobs: int) -> int:
        """The batch in effect: the one given, else one configuration per job."""
        return self.batch if self.batch is not None else jobs

    def pooled(self, size: int) -> bool:
        """Whether sherlock predicts a pool of candidates (not all) on this space."""
        return self.strategy == "sherlock" and self.pool is not None and size > self.pool

    def fingerprint(
        self,
        *,
        samples: int,
        batch: int,
        objectives: list[str],
        space: Mapping[str, Any],
        size: int,
    ) -> str:
        """What an exploration's choices depend on besides the scores: a resumed tune
        with the same fingerprint reuses a finished sequence's samples without
        replaying the explorer."""
        return json.dumps(
            {
                "strategy": self.strategy,
                "seed": self.seed,
                "samples": samples,
                "batch": batch,
                "surrogate": self.surrogate or DEFAULT_SURROGATE,
                "patience": self.patience,
                "objectives": list(objectives),
                # the pool changes the samples only on a space larger than it
                **({"pool": self.pool} if self.pooled(size) else {}),
                "space": {k: json.dumps(v, sort_keys=True, default=str) for k, v in space.items()},
            },
            sort_keys=True,
        )


@dataclass(frozen=True)
class TuneTargets:
    """What a tune is for: its objectives, a reference front to measure the found one
    against (ADRS), and an earlier tune's samples to transfer to these sequences."""

    objectives: tuple[str, ...] = ("precision", "recall")
    reference: Path | None = None
    transfer: Path | None = None


@dataclass(frozen=True)
class StudySettings:
    """A study's design: every method gets ``budget`` samples per sequence, explored
    with ``strategy`` (the whole grid where a space is no larger), on every dataset
    once per value of each sweep (``KEY=V1,V2,...``). ``groups``: ``(name, dataset)``
    pairs; with two groups or more, each method is also chosen on every group but one
    and scored on that one (held out across datasets). ``tune_window``: tunes and
    choices see each video's first N scored frames only (``window=N``); what is
    reported is full runs of what was chosen. ``tune_lead``: of the frames before the
    first scored one, the tunes see the last N only (``lead=N``)."""

    budget: int = 20
    strategy: str = "sherlock"
    sweeps: tuple[str, ...] = ()
    seed: int = 0
    pool: int | None = DEFAULT_POOL
    groups: tuple[tuple[str, str], ...] = ()
    tune_window: int | None = None
    tune_lead: int | None = None
