"""The study's bootstrap intervals and paired comparisons, against a direct computation:
every resample of a small case enumerated, each with its probability."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from spot_framework.tuning.study_lines import comparisons
from spot_framework.tuning.uncertainty import bootstrap_interval, paired_share

VALUES = [0.2, 0.5, 0.55, 0.9]
OTHER = [0.1, 0.6, 0.4, 0.7]


def _exact_means(values: list[float]) -> np.ndarray:
    """The mean of every one of the n^n equally likely resamples with replacement."""
    data = np.asarray(values)
    draws = np.array(list(itertools.product(range(len(data)), repeat=len(data))))
    return data[draws].mean(axis=1)


def test_the_interval_is_the_exact_bootstrap_distributions_percentiles() -> None:
    means = _exact_means(VALUES)  # 256 resamples, each of probability 1/256
    exact_low, exact_high = np.percentile(means, [2.5, 97.5])
    low, high = bootstrap_interval(VALUES, resamples=200_000, seed=1)  # type: ignore[misc]
    # Monte Carlo against the enumeration: the resampled distribution is discrete
    # (steps of 0.0125 here), so its percentiles agree to within a step
    assert low == pytest.approx(exact_low, abs=0.0125)
    assert high == pytest.approx(exact_high, abs=0.0125)
    assert low < np.mean(VALUES) < high


def test_the_paired_share_is_the_exact_share_of_resamples() -> None:
    difference = np.asarray(VALUES) - np.asarray(OTHER)
    means = _exact_means(list(difference))
    exact = np.mean(means > 0) + 0.5 * np.mean(means == 0)
    assert paired_share(VALUES, OTHER, resamples=200_000, seed=2) == pytest.approx(exact, abs=0.005)
    # a method against itself: every resample a tie
    assert paired_share(VALUES, VALUES) == 0.5
    # above on every sequence: every resample
    assert paired_share([v + 0.01 for v in VALUES], VALUES) == 1.0


def test_one_sequence_has_no_interval_and_unpaired_scores_are_refused() -> None:
    assert bootstrap_interval([0.4]) is None
    with pytest.raises(ValueError, match="same sequences"):
        paired_share([0.1, 0.2], [0.3])


def test_comparisons_rank_by_held_out_f1_and_pair_on_common_sequences() -> None:
    rows = [
        {"method": m, "dataset": "d", "sequence": f"s{i}", "heldout_f1": v}
        for m, scores in (("a", VALUES), ("b", OTHER), ("c", [v - 0.3 for v in VALUES]))
        for i, v in enumerate(scores)
    ]
    found = comparisons(rows)
    assert [(c["method"], c["over"]) for c in found] == [("a", "b"), ("b", "c")]
    assert found[0]["share"] == pytest.approx(paired_share(VALUES, OTHER))
    assert not found[0]["supported"]  # a is above b on average, not on every resample
    assert found[1]["sequences"] == 4
