"""The benchmarks' round-robin timing: a ratio taken within rounds does not see a common drift."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmjax.bench.common import interleave, paired_ratios


def _contender(rate: float, speed: list[float], calls: list[str], name: str):
    """A timer whose rate is ``rate`` times the machine's speed at the moment it is called."""

    def timer() -> float:
        calls.append(name)
        return rate * speed[(len(calls) - 1) // 2]

    return timer


@settings(deadline=None, max_examples=50)
@given(
    fast=st.floats(1.0, 1e4), slow=st.floats(1.0, 1e4),
    speeds=st.lists(st.floats(0.25, 4.0), min_size=1, max_size=6),
)
def test_ratio_within_rounds_ignores_a_drift_both_contenders_share(fast, slow, speeds):
    calls: list[str] = []
    timers = {"a": _contender(fast, speeds, calls, "a"), "b": _contender(slow, speeds, calls, "b")}
    rates = interleave(timers, len(speeds))
    assert calls == ["a", "b"] * len(speeds)  # each contender once per round, in turn
    ratios = paired_ratios(rates["a"], rates["b"])
    assert ratios["median"] == pytest.approx(fast / slow)
    assert ratios["min"] == pytest.approx(fast / slow) and ratios["max"] == pytest.approx(fast / slow)
    assert len(ratios["per_round"]) == len(speeds)


def test_paired_ratios_refuses_series_that_do_not_pair():
    with pytest.raises(ValueError, match="same, non-zero length"):
        paired_ratios([1.0, 2.0], [1.0])
    with pytest.raises(ValueError, match="same, non-zero length"):
        paired_ratios([], [])
