"""Explorers of a discrete design space: random sampling and Sherlock-style active learning.

A design space here is a finite set of candidate configurations, each described by a
numeric feature vector (its knob values), and an objective that returns M values for
any candidate, at a cost. The explorer decides which candidates to evaluate.

``sherlock`` follows Gautier et al. (2022): a space-filling initial sample, surrogate
models of every objective fitted to what has been evaluated, the Pareto set
predicted by the surrogates, and a schedule of acquisition steps. It takes two
objectives, or three (e.g. precision, recall and the run time): the hypervolume
gains are exact in both cases (:func:`~spot_framework.tuning.pareto.hypervolume_gains`).

Surrogates (``surrogate``; the default is ``rbf+rf``): ``rf``, a random forest
whose spread across trees gives the uncertainty (``et``: extremely randomised
trees, the same way); ``rbf``, a thin-plate-spline radial basis interpolant
(uncertainty: distance to the nearest sample); ``rbf+rf``, both averaged, their
disagreement added to the forest's spread (the original Sherlock also pairs an RBF
model with a forest); ``gp``, a Gaussian process (Matern 5/2 plus white noise), and
``ensemble``, GP and forest averaged (slow: the GP's kernel is refitted every step).

``surrogate`` may also name one model per objective, in order: ``("rbf", "rbf+rf")``
models the first objective with the interpolant alone, which suits a deterministic,
smooth one such as a run time, and the second with both. ``auto`` makes that
choice from the samples, at every step and for each objective: the interpolant
alone while its leave-one-out predictions of the samples agree with them (Spearman
correlation at least ``SMOOTH_AGREEMENT``, 0.85), both models otherwise and below 3
(d + 1) samples for d knobs. It was the default for a while: on SLAMBench it is a
little better than ``rbf+rf``, on Spot's own design spaces much worse (see
benchmarks/results/tuning.md), so ``rbf+rf`` is the default again.

Objectives are modelled after a transform (``transform``): ``rank`` (the default), a
Gaussian copula, the normal scores of the ranks of the measured values (log values
first where all are positive), so that a few extreme values such as failed runs
do not dominate the fit of the differences that decide the front; or ``scale``, the
log values scaled to [0, 1]. Both are monotone, so the measured front is the same.

The steps of the schedule:

- *exploit*: the candidate whose predicted objectives would add the most hypervolume
  to the front measured so far;
- *explore*: among the candidates the surrogates predict to be Pareto-optimal, the one
  they are least sure of;
- *expand*: the candidate farthest from everything evaluated (space filling);
- *optimistic*: as exploit, on the predictions less ``kappa`` standard deviations
  (default 2);
- *expected*: the candidate with the largest expected hypervolume improvement, each
  prediction a normal distribution (mean and spread), in closed form (Emmerich et
  al. 2016); not in the default schedule (on SLAMBench it did no better than
  *optimistic*, see benchmarks/results/tuning.md);
- *neighbour*: among the candidates one knob away from a measured Pareto point, the
  one with the largest optimistic hypervolume gain (a discrete local search);
- *spread*: the predicted-Pareto candidate farthest, in objective space, from the
  measured front (coverage of the whole front);
- *ahead*: the candidate predicted (optimistically) to beat its nearest measured front
  point by the largest margin on its worse objective (experimental).

A step that finds no predicted gain explores instead.

With ``batch`` > 1, each fit of the surrogates serves ``batch`` steps of the schedule,
handed to ``prefetch`` together (scored in parallel): every proposal after the first
assumes the earlier ones land at their predicted objectives ("kriging believer",
Ginsbourger et al. 2010), so it joins the believed front and leaves the candidates.
``batch=1`` is the one-at-a-time explorer.

It stops at the budget, or when ``patience`` samples in a row have not changed the
measured front.

References
----------
Gautier, Q., Althoff, A., Crutchfield, C. L., Kastner, R. (2022). Sherlock: A
Multi-Objective Design Space Exploration Framework. ACM TODAES 27(4), 33.
Emmerich, M., Yang, K., Deutz, A., Wang, H., Fonseca, C. M. (2016). A multicriteria
generalization of Bayesian global optimization. Advances in Stochastic and
Deterministic Global Optimization, Springer.
Emmerich, M., Deutz, A., Klinkenberg, J. W. (2011). Hypervolume-based expected
improvement: monotonicity properties and exact computation. IEEE Congress on
Evolutionary Computation, 2147-2154.
Ginsbourger, D., Le Riche, R., Carraro, L. (2010). Kriging is well-suited to
parallelize optimization. Computational Intelligence in Expensive Optimization
Problems, Springer, 131-162.
Rippa, S. (1999). An algorithm for selecting a good value for the parameter c in
radial basis function interpolation. Advances in Computational Mathematics 11,
193-210.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, get_args

import numpy as np

from spot_framework.errors import UsageError
from spot_framework.specs import split_names
from spot_framework.tuning.pareto import (
    expected_hypervolume_gains_2d,
    hypervolume_gains,
    pareto_mask,
)
from spot_framework.tuning.settings import (
    ExplorerSettings,
    SherlockOptions,
    Surrogate,
)
from spot_framework.types import FloatArray

Objective = Callable[[int], Sequence[float]]
Prefetch = Callable[[list[int]], None]
"""Told of samples that will be asked for next, so that it can score them together."""


@dataclass
class Exploration:
    """What an explorer evaluated, in order."""

    indices: list[int] = field(default_factory=list)
    values: list[list[float]] = field(default_factory=list)
    actions: list[str] = field(default_factory=list)

    def array(self) -> FloatArray:
        return np.asarray(self.values, np.float64).reshape(len(self.values), -1)


def _normalise(features: FloatArray) -> FloatArray:
    low, high = features.min(axis=0), features.max(axis=0)
    span = np.where(high > low, high - low, 1.0)
    result: FloatArray = (features - low) / span
    return result


def farthest_points(
    features: FloatArray, count: int, rng: np.random.Generator, chosen: Sequence[int] = ()
) -> list[int]:
    """Greedy maximin (farthest-point) sampling, a space-filling design."""
    selected = list(chosen)
    distance = np.full(len(features), np.inf)
    for index in selected:
        distance = np.minimum(distance, np.linalg.norm(features - features[index], axis=1))
    if not selected:
        first = int(rng.integers(len(features)))
        selected.append(first)
        distance = np.linalg.norm(features - features[first], axis=1)
        count -= 1
    for _ in range(max(count, 0)):
        candidate = int(np.argmax(distance))
        if distance[candidate] <= 0:
            break
        selected.append(candidate)
        distance = np.minimum(distance, np.linalg.norm(features - features[candidate], axis=1))
    return selected[len(chosen) :]


def random_search(
    features: FloatArray,
    objective: Objective,
    budget: int,
    *,
    seed: int = 0,
    done: Exploration | None = None,
    prefetch: Prefetch | None = None,
) -> Exploration:
    """Uniform sampling without replacement.

    The samples do not depend on one another: ``prefetch`` receives them all at once
    (to score them in parallel) before ``objective`` is asked for each.
    """
    rng = np.random.default_rng(seed)
    result = done or Exploration()
    taken = set(result.indices)
    chosen = [int(i) for i in rng.permutation(len(features)) if int(i) not in taken]
    chosen = chosen[: max(budget - len(result.indices), 0)]
    if prefetch is not None and chosen:
        prefetch(chosen)
    for index in chosen:
        result.indices.append(int(index))
        result.values.append(list(objective(int(index))))
        result.actions.append("random")
    return result


class _Model:
    """Per-objective surrogate: mean and standard deviation for every candidate."""

    def __init__(self, kind: Surrogate, seed: int) -> None:
        self.kind = kind
        self.seed = seed

    def predict(
        self, x_train: FloatArray, y_train: FloatArray, x_all: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        if self.kind == "auto":
            smooth = rbf_loo_agreement(x_train, y_train) >= SMOOTH_AGREEMENT
            return _Model("rbf" if smooth else "rbf+rf", self.seed).predict(x_train, y_train, x_all)
        means, stds = [], []
        if self.kind in ("rf", "et", "ensemble", "rbf+rf"):
            from sklearn.ensemble import ExtraTreesRegressor, RandomForestRegressor

            trees = ExtraTreesRegressor if self.kind == "et" else RandomForestRegressor
            forest = trees(n_estimators=40, min_samples_leaf=1, random_state=self.seed, n_jobs=1)
            forest.fit(x_train, y_train)
            # the trees' own dtype, checked once rather than by each of the 40 trees
            # (their checks were a tenth of the explorer's time on Spot's space)
            x_trees = np.ascontiguousarray(x_all, dtype=np.float32)
            per_tree = np.stack(
                [tree.predict(x_trees, check_input=False) for tree in forest.estimators_]
            )
            means.append(per_tree.mean(axis=0))
            stds.append(per_tree.std(axis=0))
        if self.kind in ("rbf", "rbf+rf"):
            prediction = _rbf_predict(x_train, y_train, x_all)
            if prediction is None and self.kind == "rbf":  # too few samples: uninformed
                means.append(np.full(len(x_all), float(np.mean(y_train))))
                stds.append(np.full(len(x_all), float(np.std(y_train)) + 1e-9))
            elif prediction is not None and self.kind == "rbf+rf":
                # the two models' disagreement is uncertainty too
                stds[0] = np.sqrt(stds[0] ** 2 + ((prediction - means[0]) / 2) ** 2)
                stds.append(stds[0])
                means.append(prediction)
            elif prediction is not None:
                from scipy.spatial import cKDTree

                # distance to the nearest sample: a k-d tree, not an (all x samples x
                # knobs) array (77 % of the explorer's time on a 14,400-candidate space)
                nearest = cKDTree(x_train).query(x_all, k=1)[0]
                stds.append(nearest * np.std(y_train))
                means.append(prediction)
        if self.kind in ("gp", "ensemble"):
            import warnings

            from sklearn.exceptions import ConvergenceWarning
            from sklearn.gaussian_process import GaussianProcessRegressor
            from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

            kernel = ConstantKernel(1.0) * Matern(
                length_scale=np.ones(x_train.shape[1]), nu=2.5
            ) + WhiteKernel(1e-3)
            process = GaussianProcessRegressor(
                kernel=kernel, normalize_y=True, random_state=self.seed, n_restarts_optimizer=0
            )
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                process.fit(x_train, y_train)
            mean, std = process.predict(x_all, return_std=True)
            means.append(mean)
            stds.append(std)
        return np.mean(means, axis=0), np.mean(stds, axis=0)


RBF_SMOOTHING = 1e-3
"""The interpolant's smoothing, per sample (the same for its fit and its leave-one-out
agreement, so that ``auto`` judges the model it then uses)."""


def _rbf_predict(x_train: FloatArray, y_train: FloatArray, x_all: FloatArray) -> FloatArray | None:
    """A smoothed thin-plate-spline interpolant; ``None`` with too few samples for it."""
    from scipy.interpolate import RBFInterpolator

    if len(x_train) < x_train.shape[1] + 2:  # its linear term needs d + 1 points
        return None
    try:
        rbf = RBFInterpolator(
            x_train, y_train, kernel="thin_plate_spline", smoothing=RBF_SMOOTHING * len(x_train)
        )
    except (ValueError, np.linalg.LinAlgError):  # degenerate layout of the samples
        return None
    prediction: FloatArray = rbf(x_all)
    return prediction


SMOOTH_AGREEMENT = 0.85
"""``auto`` models an objective by the interpolant alone once the Spearman correlation
of its leave-one-out predictions with the measured values reaches this."""


def rbf_loo_agreement(x_train: FloatArray, y_train: FloatArray) -> float:
    """Spearman correlation between the samples and the interpolant's leave-one-out
    predictions of them (-1 below 3 (d + 1) samples: too few to tell).

    The leave-one-out predictions come from one solve of the interpolant's system
    (Rippa 1999): the residual of sample i left out is c_i / (M^-1)_ii.
    """
    from scipy.stats import spearmanr

    n, d = x_train.shape
    if n < 3 * (d + 1) or np.ptp(y_train) == 0:  # too few to tell a fluke from a fit
        return -1.0
    r = np.linalg.norm(x_train[:, None] - x_train[None], axis=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        kernel = np.where(r > 0, r**2 * np.log(r), 0.0)  # thin-plate spline
    poly = np.hstack([np.ones((n, 1)), x_train])
    smoothed = kernel + RBF_SMOOTHING * n * np.eye(n)
    system = np.block([[smoothed, poly], [poly.T, np.zeros((d + 1, d + 1))]])
    try:
        inverse = np.linalg.inv(system)
    except np.linalg.LinAlgError:  # degenerate layout of the samples
        return -1.0
    coefficients = inverse[:n, :n] @ y_train
    diagonal = np.diag(inverse)[:n]
    if np.any(np.abs(diagonal) < 1e-12):
        return -1.0
    held_out = y_train - coefficients / diagonal
    return float(spearmanr(held_out, y_train)[0])


def _hypervolume_gain(front: FloatArray, candidates: FloatArray, bound: FloatArray) -> FloatArray:
    """Hypervolume each candidate would add to ``front`` (2 or 3 objectives, minimised)."""
    return hypervolume_gains(front, candidates, bound)


@dataclass(frozen=True)
class _Predictions:
    """The surrogates' predictions of the open candidates (scaled objectives,
    minimised): ``open_`` their rows of ``x`` (the features), ``mean`` and ``std``
    one row each."""

    x: FloatArray
    open_: np.ndarray
    mean: FloatArray
    std: FloatArray


@dataclass(frozen=True)
class _Front:
    """The measured front (scaled, minimised), the rows of ``x`` it came from, the
    hypervolume's reference point, and the objectives' measured range."""

    points: FloatArray
    rows: np.ndarray
    bound: FloatArray
    high: FloatArray
    low: FloatArray


def _acquire(
    action: str, predicted_: _Predictions, measured: _Front, kappa: float
) -> tuple[int | None, str]:
    """One schedule step: the position in ``open_`` it picks (None: expand), and the
    action that picked it (``explore`` when the step found no predicted gain)."""
    x, open_, mean, std = predicted_.x, predicted_.open_, predicted_.mean, predicted_.std
    front, front_rows, bound = measured.points, measured.rows, measured.bound
    high, low = measured.high, measured.low
    choice: int | None = None
    if action in ("exploit", "optimistic"):
        predicted = mean if action == "exploit" else mean - kappa * std
        gains = _hypervolume_gain(front, predicted, bound)
        if gains.max() > 0:
            choice = int(np.argmax(gains))
    elif action == "expected":
        gains = expected_hypervolume_gains_2d(front, mean, std, bound)
        if gains.max() > 0:
            choice = int(np.argmax(gains))
    elif action == "neighbour":
        # one knob away from a measured front point: a discrete local search
        differs = (x[open_][:, None, :] != x[front_rows][None, :, :]).sum(axis=2)
        near = np.flatnonzero((differs == 1).any(axis=1))
        if near.size:
            optimistic = mean[near] - kappa * std[near]
            gains = _hypervolume_gain(front, optimistic, bound)
            pick = np.argmax(gains) if gains.max() > 0 else np.argmin(optimistic.sum(axis=1))
            choice = int(near[pick])
    elif action == "spread":
        # the predicted-Pareto candidate farthest (in objective space) from the
        # measured front: covers the whole front, which is what ADRS rewards
        on_front = pareto_mask(np.vstack([front, mean]), ["min"] * mean.shape[1])[len(front) :]
        pool = np.flatnonzero(on_front)
        if pool.size:
            gaps = np.linalg.norm(mean[pool][:, None, :] - front[None, :, :], axis=2)
            choice = int(pool[np.argmax(gaps.min(axis=1))])
    elif action in ("ahead", "ahead-mean"):
        # how far ahead of the measured front a candidate is predicted to land, in
        # relative terms (log objectives, unscaled): the Chebyshev margin by which
        # it beats its nearest front point, which is what ADRS credits
        span = np.where(high > low, high - low, 1.0)
        spread_ = std if action == "ahead" else 0.0
        predicted = (mean - kappa * spread_) * span + low
        measured_front = front * span + low
        margins = (measured_front[None, :, :] - predicted[:, None, :]).max(axis=2).min(axis=1)
        if margins.max() > 0:
            choice = int(np.argmax(margins))
    if choice is None and action != "expand":
        # nothing predicted to improve (or an explore step): look where the
        # surrogates are least sure among the predicted Pareto candidates
        on_front = pareto_mask(np.vstack([front, mean]), ["min"] * mean.shape[1])[len(front) :]
        pool = np.flatnonzero(on_front) if on_front.any() else np.arange(open_.size)
        doubt = std[pool].sum(axis=1)
        if doubt.max() <= 0:
            # no information at all (e.g. every sample so far scored the same):
            # argmax would walk the candidates in order; fill the space instead
            return None, "expand"
        choice = int(pool[np.argmax(doubt)])
        action = "explore"
    return choice, action


ACTIONS = (
    "exploit",
    "explore",
    "expand",
    "optimistic",
    "expected",
    "neighbour",
    "spread",
    "ahead",
    "ahead-mean",
)
"""The steps a sherlock schedule may name (see the module docstring)."""


def _candidate_pool(
    x: FloatArray, open_: np.ndarray, front_rows: np.ndarray, pool: int, rng: np.random.Generator
) -> np.ndarray:
    """``pool`` open candidates drawn at random, with every open one a knob away from a
    measured front point, in ascending order."""
    drawn = open_[rng.choice(open_.size, pool, replace=False)]
    near = np.zeros(open_.size, bool)
    candidates = x[open_]
    for row in front_rows:  # one front point at a time: no (open x front x knobs) array
        near |= (candidates != x[row]).sum(axis=1) == 1
    pooled: np.ndarray = np.union1d(drawn, open_[near])
    return pooled


def initial_size(budget: int) -> int:
    """The default size of sherlock's initial design: 14 points, or a quarter of a
    budget under 56 (at least 4)."""
    return max(4, min(14, budget // 4))


def sherlock(
    features: FloatArray,
    objective: Objective,
    directions: Sequence[str],
    budget: int,
    options: SherlockOptions = SherlockOptions(),
    *,
    done: Exploration | None = None,
    prefetch: Prefetch | None = None,
) -> Exploration:
    """Active learning over a finite design space (see the module docstring).

    ``options``: the explorer's knobs (:class:`SherlockOptions`). ``options.pool``: on
    a space with more open candidates than this, each fit of the
    surrogates predicts only a fresh random draw of ``pool`` of them, plus every open
    candidate one knob away from a measured Pareto point (the *neighbour* step's own
    ground); ``None``: every candidate, every step. Below it nothing changes.
    """
    seed, surrogate, initial, schedule = (
        options.seed, options.surrogate, options.initial, options.schedule
    )  # fmt: skip
    kappa, margin, patience, log_objectives = (
        options.kappa, options.margin, options.patience, options.log_objectives
    )  # fmt: skip
    transform, batch, pool = options.transform, options.batch, options.pool
    if len(directions) not in (2, 3):
        raise ValueError(
            f"the sherlock explorer's hypervolume steps take two or three objectives, "
            f"got {len(directions)}"
        )
    m = len(directions)
    if m != 2 and "expected" in schedule:
        raise ValueError("the 'expected' step takes two objectives")
    unknown = sorted(set(schedule) - set(ACTIONS))
    if unknown or not schedule:
        raise ValueError(
            f"unknown schedule step(s) {', '.join(unknown) or '(none given)'}: "
            f"use {', '.join(ACTIONS)}"
        )
    rng = np.random.default_rng(seed)
    x = _normalise(np.asarray(features, np.float64))
    count = len(x)
    budget = min(budget, count)
    result = done or Exploration()
    signs = np.array([1.0 if d == "min" else -1.0 for d in directions])

    def evaluate(index: int, action: str) -> None:
        result.indices.append(index)
        result.values.append(list(objective(index)))
        result.actions.append(action)

    first = initial if initial is not None else initial_size(budget)
    design = farthest_points(
        x, min(first, budget) - len(result.indices), rng, chosen=result.indices
    )
    if prefetch is not None and design:
        prefetch(design)  # the initial design in one batch (in parallel with --jobs)
    for index in design:
        evaluate(index, "initial")
    kinds = [surrogate] * m if isinstance(surrogate, str) else list(surrogate)
    if len(kinds) != m:
        raise ValueError(f"one surrogate, or one per objective ({m}): got {len(kinds)}")
    models = [_Model(kind, seed) for kind in kinds]
    unchanged = 0
    step = 0
    while len(result.indices) < budget:
        measured = result.array()
        # model log-objectives where all are positive (time, error): relative accuracy
        target = np.log(measured) if log_objectives and np.all(measured > 0) else measured
        target = target * signs  # minimise everything
        if transform == "rank":
            # Gaussian copula: normal scores of the ranks, so that a few extreme
            # values (failed runs) do not swamp the differences that decide the front
            from scipy.stats import norm, rankdata

            ranks = np.stack([rankdata(column) for column in target.T], axis=1)
            target = norm.ppf((ranks - 0.5) / len(target))
        low, high = target.min(axis=0), target.max(axis=0)
        scaled = (target - low) / np.where(high > low, high - low, 1.0)
        sampled = np.zeros(count, bool)
        sampled[result.indices] = True
        open_ = np.flatnonzero(~sampled)
        if open_.size == 0:
            break
        on_measured_front = pareto_mask(scaled, ["min"] * m)
        front = scaled[on_measured_front]
        front_rows = np.asarray(result.indices)[on_measured_front]
        if pool is not None and open_.size > pool:
            open_ = _candidate_pool(x, open_, front_rows, pool, rng)
        mean = np.zeros((open_.size, m))
        std = np.zeros((open_.size, m))
        for j in range(m):
            mean[:, j], std[:, j] = models[j].predict(x[result.indices], scaled[:, j], x[open_])
        bound = np.maximum(scaled.max(axis=0), mean.max(axis=0)) + margin
        picks: list[tuple[int, str]] = []
        for _ in range(min(batch, budget - len(result.indices))):
            action = schedule[step % len(schedule)]
            step += 1
            if np.any(high > low):
                position, action = _acquire(
                    action,
                    _Predictions(x, open_, mean, std),
                    _Front(front, front_rows, bound, high, low),
                    kappa,
                )
            else:  # every sample scored the same: the models know nothing yet
                position, action = None, "expand"
            if position is None:  # expand: space filling
                chosen = result.indices + [index for index, _ in picks]
                choice = farthest_points(x, 1, rng, chosen=chosen)[0]
                position_ = np.flatnonzero(open_ == choice)
                position = int(position_[0]) if position_.size else None
            else:
                choice = int(open_[position])
            picks.append((int(choice), action))
            if position is not None and len(picks) < batch:
                # the rest of the batch believes this pick lands where predicted
                # ("kriging believer"): on the front, and no longer a candidate
                believed = np.vstack([front, mean[position]])
                front = believed[pareto_mask(believed, ["min"] * m)]
                keep = np.arange(open_.size) != position
                open_, mean, std = open_[keep], mean[keep], std[keep]
            if open_.size == 0:
                break
        if prefetch is not None and len(picks) > 1:
            prefetch([index for index, _ in picks])  # scored together (in parallel)
        stop = False
        for choice, action in picks:
            evaluate(choice, action)
            if patience is not None:
                latest = result.array() * signs
                improved = bool(pareto_mask(latest, ["min"] * m)[-1])
                unchanged = 0 if improved else unchanged + 1
                if unchanged >= patience:
                    stop = True
                    break
        if stop:
            break
    return result


def check_sherlock_objectives(strategy: str, objectives: Sequence[str], option: str) -> None:
    if strategy == "sherlock" and len(objectives) not in (2, 3):
        raise UsageError(
            f"--strategy sherlock explores two or three objectives; {option} gives "
            f"{len(objectives)}"
        )


def parse_budget(text: str | None, size: int) -> int:
    """``N`` samples or ``P%`` of the space (default: the whole space)."""
    if text is None:
        return size
    try:
        if text.endswith("%"):
            percent = float(text[:-1])
            value = int(round(percent / 100 * size))
        else:
            percent, value = None, int(text)
    except ValueError:
        raise UsageError(f"--budget must be a number or a percentage, got {text!r}") from None
    if percent is not None and percent > 100:
        raise UsageError(f"--budget {text}: a share of the space is at most 100%")
    if value < 1:
        raise UsageError(f"--budget {text!r} is less than one sample of {size}")
    if value > size:
        import warnings

        warnings.warn(
            f"--budget {text} is more than the {size} configurations of the space: "
            f"all {size} are tried",
            stacklevel=2,
        )
    return min(value, size)


def warn_partial_grid(strategy: str, chosen: int, size: int) -> None:
    """A grid cut short is the first configurations in the grid's order (the first
    values of the first knobs only), not a sample of the space: say so."""
    if strategy == "grid" and chosen < size:
        import warnings

        warnings.warn(
            f"--strategy grid with a budget of {chosen} of {size} tries the first {chosen} "
            "configurations in grid order, not a sample of the whole space (use --strategy "
            "random or sherlock for that)",
            stacklevel=3,
        )


def knob_features(configs: Sequence[dict[str, Any]], keys: list[str]) -> np.ndarray:
    """One row per configuration, one column per knob: its value where every value of
    the knob is a number, else the value's index among the knob's distinct values (as
    text, sorted). A :class:`~spot_framework.methods.SpaceGrid` is read by its knobs'
    grids, without making its dicts."""
    from spot_framework.methods import SpaceGrid

    if isinstance(configs, SpaceGrid) and set(keys) <= set(configs.keys):
        levels = configs.levels()
        grid_columns = []
        for key in keys:
            position = configs.keys.index(key)
            grid = configs.grids[position]
            if all(isinstance(v, int | float) and not isinstance(v, bool) for v in grid):
                per_level = np.asarray(grid, np.float64)
            else:
                distinct = sorted({str(v) for v in grid})
                per_level = np.asarray([distinct.index(str(v)) for v in grid], np.float64)
            grid_columns.append(per_level[levels[position]])
        return np.stack(grid_columns, axis=1) if grid_columns else np.zeros((len(configs), 0))
    columns = []
    for key in keys:
        values = [c[key] for c in configs]
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
            columns.append(np.asarray(values, np.float64))
        else:  # categorical: its index among the distinct values
            distinct = sorted({str(v) for v in values})
            columns.append(np.asarray([distinct.index(str(v)) for v in values], np.float64))
    return np.stack(columns, axis=1) if columns else np.zeros((len(configs), 0))


def explore(
    settings: ExplorerSettings,
    features: np.ndarray,
    objective: Callable[[int], Sequence[float]],
    directions: list[str],
    budget: int,
    *,
    prefetch: Callable[[list[int]], None] | None = None,
    batch: int = 1,
) -> Exploration:
    """``budget`` samples of the space (``features``, one row per configuration) by the
    settings' strategy (random or sherlock), ``batch`` proposals scored together."""
    strategy, seed, done = settings.strategy, settings.seed, Exploration()
    surrogate, patience, pool = settings.surrogate, settings.patience, settings.pool
    if strategy == "random":
        return random_search(features, objective, budget, seed=seed, done=done, prefetch=prefetch)
    if strategy == "sherlock":
        extra: dict[str, Any] = {}
        if surrogate is not None:
            kinds = split_names(surrogate)
            if len(kinds) not in (1, len(directions)) or any(
                kind not in get_args(Surrogate) for kind in kinds
            ):
                raise UsageError(
                    f"--surrogate {surrogate!r}: choose from {', '.join(get_args(Surrogate))}, "
                    f"or one per objective ({len(directions)}), comma-separated"
                )
            extra["surrogate"] = kinds[0] if len(kinds) == 1 else tuple(kinds)
        if patience is not None:
            extra["patience"] = patience
        if prefetch is not None:
            extra["prefetch"] = prefetch
        if batch > 1:
            extra["batch"] = batch
        prefetched = extra.pop("prefetch", None)
        return sherlock(
            features,
            objective,
            directions,
            budget,
            SherlockOptions(seed=seed, pool=pool, **extra),
            done=done,
            prefetch=prefetched,
        )
    raise UsageError(f"unknown strategy {strategy!r}: grid, random or sherlock")
