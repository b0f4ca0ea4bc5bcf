"""The real-time clock's wait: hybrid (sleep, then spin), sleep only or spin only, chosen by
``--wait`` or ``$HILBRIDGE_WAIT`` (tests/conftest.py sets it to sleep for the suite; these tests
set it themselves)."""

from __future__ import annotations

import pytest

from hilbridge.runtime.clock import WAIT_ENV, RealtimeClock, make_clock, resolve_wait

MS = 1_000_000


def test_the_option_wins_over_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(WAIT_ENV, "sleep")
    assert resolve_wait("hybrid") == "hybrid"
    assert resolve_wait(None) == "sleep"
    monkeypatch.setenv(WAIT_ENV, "")
    assert resolve_wait(None) == "hybrid"  # set but empty: the default
    monkeypatch.delenv(WAIT_ENV)
    assert resolve_wait(None) == "hybrid"
    assert resolve_wait("sleep") == "sleep"


def test_an_unknown_wait_is_refused_naming_where_it_came_from(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv(WAIT_ENV, "spinning")
    with pytest.raises(ValueError, match=r"HILBRIDGE_WAIT: unknown wait 'spinning' \(hybrid, s"):
        resolve_wait(None)
    with pytest.raises(ValueError, match=r"--wait: unknown wait 'busy'"):
        resolve_wait("busy")
    with pytest.raises(ValueError, match="unknown wait 'nap'"):
        RealtimeClock(wait="nap")  # type: ignore[arg-type]


@pytest.mark.parametrize("wait", ["hybrid", "sleep", "spin"])
def test_each_wait_reaches_every_deadline(wait: str) -> None:
    clock = make_clock("realtime", wait)  # type: ignore[arg-type]
    assert isinstance(clock, RealtimeClock) and clock.wait == wait
    for k in range(1, 21):
        late = clock.wait_until(k * MS)
        assert late >= 0 and clock.now_ns() >= k * MS  # behaviour only: no timing bound


def test_only_the_hybrid_wait_reads_the_thread_cpu_clock() -> None:
    # the hybrid reads it in its spare time before the spin (an overrun's on-CPU share); a
    # sleep has no spin to hide that system call in, so it leaves the reference unset
    hybrid, sleep = RealtimeClock(wait="hybrid"), RealtimeClock(wait="sleep")
    hybrid.wait_until(5 * MS)
    sleep.wait_until(5 * MS)
    assert hybrid.spin_cpu_ns >= 0 and hybrid.spin_at_ns > 0
    assert sleep.spin_cpu_ns == -1 and sleep.spin_ns == 0
    assert hybrid.spin_ns == 500_000


def test_the_spin_wait_never_sleeps(monkeypatch: pytest.MonkeyPatch) -> None:
    # a whole core: the wait spins to each deadline, however far, and (with the spin's spare
    # time) reads the thread CPU clock as the hybrid does
    import time

    slept: list[float] = []
    monkeypatch.setattr(time, "sleep", slept.append)
    spin, hybrid = RealtimeClock(wait="spin"), RealtimeClock(wait="hybrid")
    assert resolve_wait("spin") == "spin"
    spin.wait_until(20 * MS)
    assert not slept and spin.now_ns() >= 20 * MS and spin.spin_cpu_ns >= 0
    hybrid.wait_until(spin.now_ns() + 20 * MS)  # its own t0 is earlier: 20 ms ahead at least
    assert slept and slept[0] > 0.015  # the hybrid sleeps all but its last 0.5 ms
