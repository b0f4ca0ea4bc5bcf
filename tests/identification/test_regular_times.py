"""A fixed-rate sensor's sentences put back on its grid: the phase of the earliest-read ones,
not of the typical reader's lateness (a sentence is only ever read late)."""

from __future__ import annotations

import numpy as np

from hilbridge.identification.trial import regular_times


def test_the_grid_sits_on_the_earliest_samples_not_the_typical_lateness() -> None:
    rng = np.random.default_rng(7)
    true = 0.0371 + 0.1 * np.arange(460)  # a 10 Hz compass over 46 s
    late = rng.uniform(0.0, 0.008, len(true))  # a loaded reader: 0-8 ms late, 4 ms typical
    late[rng.choice(len(true), 5, replace=False)] += 0.03  # and a few stalls
    fitted = regular_times(true + late)
    err = fitted - true
    # the least-squares line alone runs ~4 ms behind; every grid time is within half a ms
    # (the scatter gone: what is left is the fitted period's error over the 46 s)
    assert float(np.max(np.abs(err))) < 0.5e-3, (float(np.median(err)), float(np.ptp(err)))


def test_a_lost_sample_is_skipped_by_its_slot() -> None:
    true = 0.5 + 0.1 * np.arange(100)
    kept = np.delete(true, [40, 41])
    fitted = regular_times(kept + 0.001)
    assert np.allclose(fitted, np.delete(true, [40, 41]) + 0.001, atol=1e-4)
