"""The truth's formatter: the memo of its tail gives ``fmt % values`` to the byte."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hilbridge.log.truth_format import FORMATTERS, TailMemo, truth_format

_N_HEAD = 19
_N_TAIL = 6 + 6 + 3  # thrust (6 thrusters), tau, current
_FLOAT = st.one_of(
    st.sampled_from([0.0, -0.0, 1.0, -1.0, 2.80499999416]),
    st.floats(allow_nan=False, allow_infinity=False),
)
_TAIL = st.tuples(*[_FLOAT] * _N_TAIL)


@settings(max_examples=60, deadline=None)
@given(
    heads=st.lists(st.tuples(*[_FLOAT] * _N_HEAD), min_size=1, max_size=12),
    tails=st.lists(_TAIL, min_size=1, max_size=4),
    picks=st.lists(st.integers(0, 3), min_size=1, max_size=40),
)
def test_the_memo_gives_the_plain_format_whatever_repeats(
    heads: list[tuple[float, ...]], tails: list[tuple[float, ...]], picks: list[int]
) -> None:
    # tails that repeat for a while, come back, differ only by the sign of a zero
    fmt = truth_format(6)
    memo = TailMemo(fmt, _N_HEAD, ',"thrust":')
    flipped = tuple(-v if v == 0.0 else v for v in tails[0])
    choices = [*tails, flipped]
    for k, pick in enumerate(picks):
        values = (*heads[k % len(heads)], *choices[pick % len(choices)])
        assert memo.format(values) == fmt % values
        assert FORMATTERS[fmt](values) == fmt % values


def test_a_bad_value_raises_as_the_plain_format_does() -> None:
    fmt = truth_format(6)
    memo = TailMemo(fmt, _N_HEAD, ',"thrust":')
    good = (0.5,) * (_N_HEAD + _N_TAIL)
    bad = (*good[:-1], "x")
    assert memo.format(good) == fmt % good
    assert memo.format(good) == fmt % good  # a repeat: its text kept
    with pytest.raises(TypeError):
        fmt % bad  # what the memo must raise too
    with pytest.raises(TypeError):
        memo.format(bad)
