"""A step after ``truth_now()`` (an autopilot link's answer) takes the derivative that call
evaluated as its first RK4 stage: the same states to the bit as a plant that never asked, and
one evaluation fewer; a changed state (a restart) is never taken for the old one."""

from __future__ import annotations

from hilbridge.model.plant import Plant
from hilbridge.model.vehicle import load_vehicle


def _run(ask: bool) -> tuple[list[tuple[float, ...]], int]:
    plant = Plant(load_vehicle("bluerov2_heavy"), 1_000_000, 3)
    calls = 0
    derivative = plant.fast.derivative

    def counted(*args):  # type: ignore[no-untyped-def]
        nonlocal calls
        calls += 1
        return derivative(*args)

    raw_step = plant._raw_step

    def counted_step(*args):  # type: ignore[no-untyped-def]
        # the step evaluates the derivative in its 4 RK4 stages (written out, no calls), the
        # first only if no k1 is given
        nonlocal calls
        calls += 3 if args[7] is not None else 4
        return raw_step(*args)

    plant.fast.derivative = counted  # type: ignore[method-assign]
    plant._raw_step = counted_step
    states = []
    for k in range(300):
        plant.set_command([20.0, -15.0, 10.0, -5.0, 8.0, -8.0, 4.0, -4.0])
        plant.step(833_333 if k % 3 else None)  # frames of two lengths
        if ask:
            states.append(plant.truth_now().nu_dot)
        if k == 150:
            plant.reset_vehicle()  # the state after it is not the one truth_now saw
        states.append(plant.state)
    return states, calls


def test_a_step_after_truth_now_is_the_same_to_the_bit_and_one_evaluation_cheaper() -> None:
    plain, plain_calls = _run(ask=False)
    asked, asked_calls = _run(ask=True)
    assert asked[1::2] == plain  # every state, exactly
    assert plain_calls == 4 * 300
    # 300 truth_now() evaluations, each taken by the next step but two: the one before the
    # restart (another state) and the last (no step follows)
    assert asked_calls == plain_calls + 2
