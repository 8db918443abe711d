"""Warnings raised in workers travel back with the job's result."""

from __future__ import annotations

import pickle
import warnings

import pytest

from spot_framework._warnings import Relayed, call_relaying_warnings, relay


def _job(times: int) -> int:
    for _ in range(times):
        warnings.warn("the same thing again", RuntimeWarning, stacklevel=1)
    warnings.warn("once", UserWarning, stacklevel=1)
    return 7


def test_a_jobs_warnings_come_back_once_each_and_are_issued_where_relayed():
    result = call_relaying_warnings(_job, 5)
    assert result.value == 7
    assert [(c, m) for c, m, _, _ in result.warnings] == [
        (RuntimeWarning, "the same thing again"),
        (UserWarning, "once"),
    ]
    assert pickle.loads(pickle.dumps(result)) == result  # it crosses to the caller
    registry: dict = {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        assert relay(result, registry) == 7
        assert relay(result, registry) == 7  # a second cell's same warnings: once per run
    assert [(w.category, str(w.message)) for w in caught] == [
        (RuntimeWarning, "the same thing again"),
        (UserWarning, "once"),
    ]
    assert caught[0].filename == __file__


def test_a_job_that_raises_shows_its_warnings_itself_and_its_error_travels():
    def fails() -> None:
        warnings.warn("before the failure", UserWarning, stacklevel=1)
        raise ValueError("bad config")

    with warnings.catch_warnings(record=True) as caught, pytest.raises(ValueError, match="bad"):
        warnings.simplefilter("always")
        call_relaying_warnings(fails)
    assert [str(w.message) for w in caught] == ["before the failure"]


def test_a_warning_class_the_caller_could_not_find_comes_back_as_a_user_warning():
    class Local(Warning):
        """Not importable by its name: unpickled as is, it would fail the whole result."""

    def job() -> None:
        warnings.warn("from a local class", Local, stacklevel=1)

    result = call_relaying_warnings(job)
    assert result.warnings[0][:2] == (UserWarning, "Local: from a local class")
    assert isinstance(pickle.loads(pickle.dumps(result)), Relayed)
