"""Scoring a batch of a method's configurations: in this process or on a pool, shared
work by default, each sample timed alone for the ``seconds`` objective."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from spot_framework.datasets.cache import FrameCache, sequence_for
from spot_framework.jobs import Execution, Job, JobExecutor, time_limit
from spot_framework.methods import Method
from spot_framework.scoring.detection import DetectionCounts
from spot_framework.scoring.families import metric_table, score_families
from spot_framework.tuning.grid import evaluate_shared
from spot_framework.tuning.log import SampleLog, config_key

_WARMED: set[tuple[str, str]] = set()  # (dataset, sequence) this process has timed on

Scores = tuple[list[tuple[int, int, int]], float, dict[int, str], list[dict[str, Any]]]
"""A batch's counts per configuration, its cost per configuration, its failures, and
each configuration's scores of the score families that are tune objectives."""


def objective_families() -> list[Any]:
    """The plugins' score families with a tune objective among their metrics: the
    shared-work tree gives them every configuration's frames."""
    return [
        family
        for family in score_families().plugins()
        if any("objective" in metric.show for metric in family.metrics)
    ]


class BatchTimeout(BaseException):
    """A batch ran past ``--cell-timeout``. Not an ``Exception``: the shared-work tree
    takes those for a stage's failure of some configurations, and lets this through."""


def _limited(seconds: float | None, score: Callable[[], Scores]) -> Scores | None:
    """``score()``, or ``None`` if it ran past ``seconds``."""
    try:
        with time_limit(seconds, BatchTimeout):
            return score()
    except BatchTimeout:
        return None


def _timed_scores(
    method: Method,
    configs: list[dict[str, Any]],
    dataset: str,
    sequence: Any,
    scoring: tuple[str, float | None],
    alone: bool,
) -> tuple[list[DetectionCounts], float, dict[int, str], list[dict[str, Any]]]:
    """Score a batch through the shared-work tree; its cost per configuration (and
    the failures, and the objective families' scores of each configuration).

    ``alone`` (one configuration, timed for the ``seconds`` objective): frames the
    process keeps in memory are read before the clock starts, so that the first
    configuration on a sequence is not charged for decoding or rendering it, and the
    first configuration a process times on a sequence is run once untimed before (it
    was charged with the process's one-off costs, 19 ms against 6 for a small
    frame-differencing configuration). ``scoring``: the protocol and the size limit
    (None: the sequence's own).
    """
    from spot_framework.datasets.cache import CachedSequence

    protocol, max_size = scoring
    families = objective_families()

    def score(failures: dict[int, str], figures: list[dict[str, Any]]) -> list[DetectionCounts]:
        return evaluate_shared(
            method, configs, sequence, protocol=protocol, max_size=max_size,
            failures=failures, families=families, figures=figures,
        )  # fmt: skip

    if alone and isinstance(sequence, CachedSequence):
        for _ in sequence.frames():
            continue
    if alone and (dataset, sequence.name) not in _WARMED:
        score({}, [])
        _WARMED.add((dataset, sequence.name))
    start = time.perf_counter()
    failures: dict[int, str] = {}
    figures: list[dict[str, Any]] = []
    counts = score(failures, figures)
    return counts, (time.perf_counter() - start) / max(len(configs), 1), failures, figures


def _evaluate_job(
    method_toml: str,
    configs: list[dict[str, Any]],
    dataset: str,
    sequence_name: str,
    scoring: tuple[str, float | None],
    reuse: bool = False,
    alone: bool = False,
    timeout: float | None = None,
) -> Scores | None:
    """One batch of configurations on one sequence, in a pool or cluster worker;
    ``None`` if it ran past ``timeout`` seconds.

    ``reuse``: keep the sequence and its frames in this worker for the next jobs
    (pool workers, which end with the tune). ``alone``: see :func:`_timed_scores`.
    """
    import tomllib

    from spot_framework.methods import parse_method, resolve

    method = resolve(parse_method(tomllib.loads(method_toml)))
    # a pool worker scores many jobs on the same sequences: open each once and replay
    # its frames (a pool lives for one tune; Dask workers outlive it, and do not)
    sequence = sequence_for(dataset, sequence_name, reuse=reuse)

    def score() -> Scores:
        counts, cost, failures, figures = _timed_scores(
            method, configs, dataset, sequence, scoring, alone
        )
        return [(c.tp, c.fp, c.fn) for c in counts], cost, failures, figures

    return _limited(timeout, score)


def _warn_failed(sequence: str, batch: list[dict[str, Any]], failures: dict[int, str]) -> None:
    """Say which configurations raised; they are scored as a failed run cell is."""
    import warnings

    for index, error in sorted(failures.items()):
        warnings.warn(
            f"{sequence}: configuration {batch[index]} failed ({error}); it is scored as a "
            "failed run: its frames from the failure on count their boxes as missed",
            stacklevel=2,
        )


KILLED = "killed its worker process (a crash inside a stage, or the out-of-memory killer)"
TIMED_OUT = "ran past {seconds} s alone (--cell-timeout)"


class Evaluator:
    """Scores configurations on a sequence, each once: in process, or on an executor."""

    BATCH = 512  # configurations per shared-work tree (bounds memory)

    def __init__(
        self,
        method: Method,
        log: SampleLog,
        *,
        scoring: tuple[str, float | None],
        execution: Execution,
        progress: Callable[[int, int, str | None], None] | None,
        total: int,
        alone: bool = False,
    ) -> None:
        # alone: each configuration scored and timed by itself (the seconds objective
        # is a configuration's own cost, not its share of a shared-work batch)
        self.alone = alone
        self.method = method
        self.log = log
        self.scoring = scoring
        self.progress = progress
        self.total = total
        self.best_f1: float | None = None  # of every sample scored here (progress shows it)
        self.execution = execution
        self.jobs = JobExecutor(execution)
        self.reuse = not execution.dask  # pool workers end with the tune
        self.toml = method.resolved_spec().to_toml()
        self.frames = FrameCache()  # in process: each sequence rendered or read once
        self.derived = metric_table()

    def close(self) -> None:
        self.jobs.close()

    def measure(self, dataset: str, sequence: Any, configs: Sequence[Mapping[str, Any]]) -> None:
        name = sequence.name
        todo: dict[str, dict[str, Any]] = {}
        for config in configs:
            key = config_key(name, config)
            if key not in self.log.rows:
                todo.setdefault(key, dict(config))
        if not todo:
            return
        pending = list(todo.values())
        inline = self.execution.inline
        size = self.BATCH if inline else min(self.BATCH, -(-len(pending) // self.execution.jobs))
        size = 1 if self.alone else size
        batches = [pending[i : i + size] for i in range(0, len(pending), size)]
        # in this process: the sequence object given, its frames kept for the tune
        cached = self.frames.wrap(sequence, (dataset, name)) if inline else None
        # a batch whose worker died (alone, or on every Dask retry) is tried again
        # configuration by configuration; one that dies by itself is logged as a run
        # that produced nothing
        while batches:
            work = [self._job(dataset, name, cached, i, batch) for i, batch in enumerate(batches)]
            batches = []
            for done in self.jobs.run(work):
                batch = done.job.args[-1] if inline else done.job.args[1]
                if done.died is not None:
                    if len(batch) == 1:
                        self._log_nothing(sequence, batch[0], KILLED)
                    else:
                        batches += [[config] for config in batch]
                    continue
                if done.value is None:  # past --cell-timeout: each alone, then logged
                    if len(batch) == 1:
                        self._log_nothing(sequence, batch[0], TIMED_OUT)
                    else:
                        batches += [[config] for config in batch]
                    continue
                counts, cost, failed, figures = done.value
                _warn_failed(name, batch, failed)
                self._log(name, batch, counts, cost, figures)

    def _job(
        self, dataset: str, name: str, cached: Any, index: int, batch: list[dict[str, Any]]
    ) -> Job:
        if cached is not None:
            return Job(str(index), self._score_here, (dataset, cached, batch), group=name)
        arguments = (
            self.toml, batch, dataset, name, self.scoring, self.reuse, self.alone,
            self.execution.timeout,
        )  # fmt: skip
        return Job(str(index), _evaluate_job, arguments, group=name)

    def _score_here(self, dataset: str, cached: Any, batch: list[dict[str, Any]]) -> Scores | None:
        def score() -> Scores:
            scores, cost, failures, figures = _timed_scores(
                self.method, batch, dataset, cached, self.scoring, self.alone
            )
            return [(c.tp, c.fp, c.fn) for c in scores], cost, failures, figures

        return _limited(self.execution.timeout, score)

    def _log_nothing(self, sequence: Any, config: dict[str, Any], why: str) -> None:
        """A configuration that produced nothing (``why``): every box missed."""
        import warnings

        truth = sequence.ground_truth
        boxes = sum(len(truth.for_frame(i)) for i in range(truth.num_frames)) if truth else 0
        seconds = f"{self.execution.timeout:g}" if self.execution.timeout else "-"
        warnings.warn(
            f"{sequence.name}: configuration {config} {why.format(seconds=seconds)}; it is "
            "scored as a run that produced nothing: every box missed",
            stacklevel=2,
        )
        # the families' scores of a run that produced nothing are not computed: NaN
        nothing = {k: float("nan") for f in objective_families() for k in f.fields()}
        self._log(sequence.name, [config], [(0, 0, boxes)], float("nan"), [nothing])

    def _log(
        self,
        name: str,
        batch: list[dict[str, Any]],
        counts: list[tuple[int, int, int]],
        cost: float,
        figures: list[dict[str, Any]],
    ) -> None:
        figures = figures or [{} for _ in batch]
        for config, (tp, fp, fn), extra in zip(batch, counts, figures, strict=True):
            scores = DetectionCounts(tp, fp, fn)
            self.log.add(
                {
                    "key": config_key(name, config),
                    "sequence": name,
                    **config,
                    "precision": scores.precision,
                    "recall": scores.recall,
                    "f1": scores.f1,
                    "tp": tp,
                    "fp": fp,
                    "fn": fn,
                    "seconds": cost,
                    **self.derived.from_counts(scores),  # plugins' objectives
                    **extra,  # the plugins' score families'
                }
            )
            if not math.isnan(scores.f1):
                self.best_f1 = max(scores.f1, self.best_f1 or 0.0)
            if self.progress is not None:
                note = None if self.best_f1 is None else f"best F1 so far {self.best_f1:.3f}"
                self.progress(len(self.log.rows), self.total, note)
