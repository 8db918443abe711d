"""Scoring a batch of a method's configurations: in this process or on a pool, shared
work by default, each sample timed alone for the ``seconds`` objective."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from spot_framework._warnings import call_relaying_warnings, relay
from spot_framework.datasets.cache import FrameCache, sequence_for
from spot_framework.methods import Method
from spot_framework.scoring.detection import DetectionCounts
from spot_framework.tuning.grid import evaluate_shared
from spot_framework.tuning.log import SampleLog, _config_key

_WARMED: set[tuple[str, str]] = set()  # (dataset, sequence) this process has timed on


def _timed_scores(
    method: Method,
    configs: list[dict[str, Any]],
    dataset: str,
    sequence: Any,
    scoring: tuple[str, float | None],
    alone: bool,
) -> tuple[list[DetectionCounts], float, dict[int, str]]:
    """Score a batch through the shared-work tree; its cost per configuration.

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

    def score(failures: dict[int, str]) -> list[DetectionCounts]:
        return evaluate_shared(
            method, configs, sequence, protocol=protocol, max_size=max_size, failures=failures
        )

    if alone and isinstance(sequence, CachedSequence):
        for _ in sequence.frames():
            continue
    if alone and (dataset, sequence.name) not in _WARMED:
        score({})
        _WARMED.add((dataset, sequence.name))
    start = time.perf_counter()
    failures: dict[int, str] = {}
    counts = score(failures)
    return counts, (time.perf_counter() - start) / max(len(configs), 1), failures


def _evaluate_job(
    method_toml: str,
    configs: list[dict[str, Any]],
    dataset: str,
    sequence_name: str,
    scoring: tuple[str, float | None],
    reuse: bool = False,
    alone: bool = False,
) -> tuple[list[tuple[int, int, int]], float, dict[int, str]]:
    """One batch of configurations on one sequence, in a pool or cluster worker.

    ``reuse``: keep the sequence and its frames in this worker for the next jobs
    (pool workers, which end with the tune). ``alone``: see :func:`_timed_scores`.
    """
    import tomllib

    import cv2

    from spot_framework.methods import parse_method, resolve

    cv2.setNumThreads(1)  # parallel jobs share the cores
    method = resolve(parse_method(tomllib.loads(method_toml)))
    # a pool worker scores many jobs on the same sequences: open each once and replay
    # its frames (a pool lives for one tune; Dask workers outlive it, and do not)
    sequence = sequence_for(dataset, sequence_name, reuse=reuse)
    counts, cost, failures = _timed_scores(method, configs, dataset, sequence, scoring, alone)
    return [(c.tp, c.fp, c.fn) for c in counts], cost, failures


def _warn_failed(sequence: str, batch: list[dict[str, Any]], failures: dict[int, str]) -> None:
    """Say which configurations raised; they are scored as a failed run cell is."""
    import warnings

    for index, error in sorted(failures.items()):
        warnings.warn(
            f"{sequence}: configuration {batch[index]} failed ({error}); it is scored as a "
            "failed run: its frames from the failure on count their boxes as missed",
            stacklevel=2,
        )


class _Evaluator:
    """Scores configurations on a sequence, each once: in process, or on an executor."""

    BATCH = 512  # configurations per shared-work tree (bounds memory)

    def __init__(
        self,
        method: Method,
        log: SampleLog,
        *,
        scoring: tuple[str, float | None],
        executor: str,
        jobs: int,
        progress: Callable[[int, int], None] | None,
        total: int,
        alone: bool = False,
    ) -> None:
        from spot_framework import runner

        # alone: each configuration scored and timed by itself (the seconds objective
        # is a configuration's own cost, not its share of a shared-work batch)
        self.alone = alone
        self.method = method
        self.log = log
        self.scoring = scoring
        self.progress = progress
        self.total = total
        self.jobs = jobs
        self.executor = executor
        self.pool, self.inline, self.release = runner.make_executor(executor, jobs)
        self.reuse = not executor.startswith("dask://")  # pool workers end with the tune
        self.toml = method.resolved_spec().to_toml()
        self.frames = FrameCache()  # in process: each sequence rendered or read once
        self.shown: dict[Any, Any] = {}  # the workers' warnings, each shown once per tune

    def close(self) -> None:
        self.release()

    def measure(self, dataset: str, sequence: Any, configs: Sequence[Mapping[str, Any]]) -> None:
        name = sequence.name
        todo: dict[str, dict[str, Any]] = {}
        for config in configs:
            key = _config_key(name, config)
            if key not in self.log.rows:
                todo.setdefault(key, dict(config))
        if not todo:
            return
        pending = list(todo.values())
        size = self.BATCH if self.inline else min(self.BATCH, -(-len(pending) // self.jobs))
        size = 1 if self.alone else size
        batches = [pending[i : i + size] for i in range(0, len(pending), size)]
        if self.inline:
            cached = self.frames.wrap(sequence, (dataset, name))
            for batch in batches:
                scores, cost, failures = _timed_scores(
                    self.method, batch, dataset, cached, self.scoring, self.alone
                )
                _warn_failed(name, batch, failures)
                self._log(name, batch, [(c.tp, c.fp, c.fn) for c in scores], cost)
            return
        from concurrent import futures
        from concurrent.futures.process import BrokenProcessPool

        from spot_framework import runner

        # a worker that dies (a segfault, a kill) breaks the pool and every batch in
        # flight: their configurations are then scored one at a time on a fresh pool,
        # and one that dies alone is logged as a run that produced nothing. A batch
        # whose submission finds the pool broken never ran: it waits for the fresh pool.
        alone = False
        while batches:
            window, batches = (batches[:1], batches[1:]) if alone else (batches, [])
            submitted: dict[futures.Future[Any], list[dict[str, Any]]] = {}
            unsent: list[list[dict[str, Any]]] = []
            for batch in window:
                job = (self.toml, batch, dataset, name, self.scoring, self.reuse, self.alone)
                if not unsent:
                    try:
                        future = self.pool.submit(call_relaying_warnings, _evaluate_job, *job)
                        submitted[future] = batch
                        continue
                    except BrokenProcessPool:
                        if self.executor != "process":
                            raise
                unsent.append(batch)
            broken: list[list[dict[str, Any]]] = []
            for future in futures.as_completed(submitted):
                try:
                    counts, cost, failed = relay(future.result(), self.shown)
                except BrokenProcessPool:
                    if self.executor != "process":
                        raise
                    broken.append(submitted[future])
                    continue
                except Exception as error:
                    if not runner.killed_dask_worker(error):
                        raise
                    # Dask retried the batch on other workers itself, and the cluster
                    # goes on: its configurations are tried one by one, in parallel
                    killed = submitted[future]
                    if len(killed) == 1:
                        self._log_died(sequence, killed[0])
                    else:
                        batches += [[config] for config in killed]
                    continue
                _warn_failed(name, submitted[future], failed)
                self._log(name, submitted[future], counts, cost)
            if broken or unsent:
                self.release()
                self.pool, _, self.release = runner.make_executor(self.executor, self.jobs)
                for batch in broken:
                    if alone and len(batch) == 1:  # one configuration, dead by itself
                        self._log_died(sequence, batch[0])
                    else:
                        batches = [[config] for config in batch] + batches
                batches = unsent + batches
                alone = alone or bool(broken)

    def _log_died(self, sequence: Any, config: dict[str, Any]) -> None:
        import warnings

        truth = sequence.ground_truth
        boxes = sum(len(truth.for_frame(i)) for i in range(truth.num_frames)) if truth else 0
        warnings.warn(
            f"{sequence.name}: configuration {config} killed its worker process (a crash "
            "inside a stage, or the out-of-memory killer); it is scored as a run that "
            "produced nothing: every box missed",
            stacklevel=2,
        )
        self._log(sequence.name, [config], [(0, 0, boxes)], float("nan"))

    def _log(
        self,
        name: str,
        batch: list[dict[str, Any]],
        counts: list[tuple[int, int, int]],
        cost: float,
    ) -> None:
        for config, (tp, fp, fn) in zip(batch, counts, strict=True):
            scores = DetectionCounts(tp, fp, fn)
            self.log.add(
                {
                    "key": _config_key(name, config),
                    "sequence": name,
                    **config,
                    "precision": scores.precision,
                    "recall": scores.recall,
                    "f1": scores.f1,
                    "tp": tp,
                    "fp": fp,
                    "fn": fn,
                    "seconds": cost,
                }
            )
            if self.progress is not None:
                self.progress(len(self.log.rows), self.total)
