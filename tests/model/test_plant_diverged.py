"""A state that is no longer finite stops the plant with a ModelError that says when; a finite
one steps on (the check is the step's own: the sum of the next state, as isfinite(sum(...)))."""

from __future__ import annotations

import math

import pytest

from hilbridge.errors import ModelError
from hilbridge.model.plant import Plant
from hilbridge.model.vehicle import load_vehicle


def _plant() -> Plant:
    plant = Plant(load_vehicle("adelaide_auv"), 1_000_000, 3)
    plant.set_command((5.0,) * len(plant.names))
    for _ in range(7):
        plant.step()
    return plant


@pytest.mark.parametrize(
    ("index", "value"),
    [(0, math.nan), (1, math.inf), (2, -math.inf), (6, 1e308), (11, math.nan)],
)
def test_a_state_not_finite_after_the_step_raises_with_its_time(index: int, value: float) -> None:
    plant = _plant()
    s = list(plant.state)
    s[index] = value
    plant.state = tuple(s)
    before = plant.thrust
    with pytest.raises(ModelError, match=r"the state diverged at t = 0\.007 s"):
        plant.step()
    assert plant.k == 7 and plant.thrust is before  # nothing of the failed step kept


def test_components_finite_whose_sum_overflows_raise_as_the_sum_does() -> None:
    plant = _plant()
    s = list(plant.state)
    s[0] = s[1] = 1.5e308  # each finite, their sum not: isfinite(sum(next)) says diverged
    plant.state = tuple(s)
    with pytest.raises(ModelError, match="diverged"):
        plant.step()


def test_large_finite_states_step_on() -> None:
    plant = _plant()
    s = list(plant.state)
    s[0], s[1] = 1e300, -1e300
    plant.state = tuple(s)
    plant.step()
    assert plant.state[0] == 1e300 and plant.k == 8
