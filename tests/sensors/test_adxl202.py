"""ADXL202: noise, tilt, decoding, saturation, lever arm, and the paper's step mission."""

from __future__ import annotations

import itertools
import math
import pickle
import struct
from dataclasses import FrozenInstanceError, replace

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from hilbridge.mission import build_plan
from hilbridge.model.fast import FastModel, Wrench
from hilbridge.model.truth import Truth
from hilbridge.model.vehicle import Vehicle
from hilbridge.profiles import load_mission_profile
from hilbridge.profiles.sensors import Adxl202Profile
from hilbridge.scenarios.profile import Fault, FaultKind
from hilbridge.scenarios.timeline import FaultTimeline
from hilbridge.seeding import stream
from hilbridge.sensors.adxl202 import Adxl202, Adxl202Reading
from hilbridge.sensors.mounting import specific_force
from tests.sensors.helpers import SITE, G, truth

PERIOD_NS = 1_000_000


def shipped(vehicle: Vehicle) -> Adxl202Profile:
    profile = vehicle.profile.sensors.adxl202
    assert profile is not None
    return profile


def run(
    profile: Adxl202Profile, truths: list[Truth] | Truth, n: int = 0, seed: int = 1
) -> list[Adxl202Reading]:
    sensor = Adxl202(profile, SITE, stream(seed, "sensor.adxl202"))
    if isinstance(truths, Truth):
        truths = [truths] * n
    return [sensor.sample(tr, k * sensor.period_ns) for k, tr in enumerate(truths)]


def decoded(readings: list[Adxl202Reading], axis: int = 0) -> np.ndarray:
    return np.array([r.accel[axis] for r in readings])


def count_worth_m_s2(profile: Adxl202Profile, reading: Adxl202Reading, axis: int = 0) -> float:
    """One count of T1, as acceleration: g / (T2 counts · sensitivity)."""
    return G / (reading.t2_counts * profile.sensitivity_per_g[axis])


def test_period_is_r_set_over_125_megaohm(vehicle: Vehicle) -> None:
    sensor = Adxl202(replace(shipped(vehicle), r_set_ohm=250e3), SITE, stream(0, "x"))
    assert sensor.period_ns == 2_000_000  # 250 kΩ / 125 MΩ = 2 ms
    assert run(replace(shipped(vehicle), r_set_ohm=250e3), truth(), 1)[0].t2 == 2e-3


@pytest.mark.parametrize(("c_uf", "density"), [(0.1, 500.0), (0.47, 200.0)])
def test_at_rest_level_duty_is_zero_g_and_noise_matches_the_density(
    vehicle: Vehicle, c_uf: float, density: float
) -> None:
    profile = replace(shipped(vehicle), c_x_uf=c_uf, c_y_uf=c_uf, noise_density_ug_rthz=density)
    readings = run(profile, truth(), 30_000)
    bandwidth = 5.0 / c_uf  # f_-3dB = 5 µF / C
    expected_g = density * 1e-6 * math.sqrt(math.pi / 2 * bandwidth)  # N·√ENBW
    for axis, name in enumerate(("duty_x", "duty_y")):
        duty = np.array([getattr(r, name) for r in readings])
        sens = profile.sensitivity_per_g[axis]
        a = math.exp(-2 * math.pi * bandwidth * 1e-3)
        sigma_mean = expected_g * sens * math.sqrt((1 + a) / (1 - a) / duty.size)
        assert abs(duty.mean() - profile.zero_g_duty[axis]) < 5 * sigma_mean
        assert duty.std() / sens == pytest.approx(expected_g, rel=0.10)


@pytest.mark.parametrize("pitch_deg", [-30.0, 10.0, 45.0])
def test_tilt_reads_g_sin_theta(vehicle: Vehicle, pitch_deg: float) -> None:
    readings = run(shipped(vehicle), truth(attitude_deg=(0.0, pitch_deg, 0.0)), 5000)
    assert decoded(readings).mean() == pytest.approx(
        G * math.sin(math.radians(pitch_deg)), abs=0.01
    )
    assert decoded(readings, 1).mean() == pytest.approx(0.0, abs=0.01)


def test_roll_reads_on_the_y_axis(vehicle: Vehicle) -> None:
    # specific force along body y is −g·cos θ·sin φ: starboard down reads negative
    readings = run(shipped(vehicle), truth(attitude_deg=(20.0, 0.0, 0.0)), 5000)
    assert decoded(readings, 1).mean() == pytest.approx(-G * math.sin(math.radians(20.0)), abs=0.01)


def test_decoding_the_counts_is_within_one_count_of_the_duty_cycle(vehicle: Vehicle) -> None:
    profile = replace(shipped(vehicle), noise_density_ug_rthz=0.0, counter_clock_error_ppm=137.0)
    rng = np.random.default_rng(5)
    truths = [
        truth(nu_dot=(float(a), float(b), 0, 0, 0, 0))
        for a, b in rng.uniform(-1.9 * G, 1.9 * G, (3000, 2))
    ]
    readings = run(profile, truths)
    phases = set()
    for r in readings:
        phases.add(r.t2_counts)
        for axis, duty in enumerate((r.duty_x, r.duty_y)):
            analog = (duty - profile.zero_g_duty[axis]) / profile.sensitivity_per_g[axis] * G
            assert abs(r.accel[axis] - analog) < count_worth_m_s2(profile, r, axis)
    assert phases == {2000, 2001}  # the clock error walks the counter's phase


def test_a_clock_error_cancels_in_t1_over_t2(vehicle: Vehicle) -> None:
    base = replace(shipped(vehicle), noise_density_ug_rthz=0.0)
    tr = truth(nu_dot=(1.5 * G, 0, 0, 0, 0, 0))
    off = run(replace(base, counter_clock_error_ppm=5000.0), tr, 1)[0]
    exact = run(replace(base, counter_clock_error_ppm=0.0), tr, 1)[0]
    one_count = count_worth_m_s2(base, exact)
    assert abs(off.accel[0] - exact.accel[0]) < one_count
    # a decoder of T1 alone with the nominal clock would be 0.5 % off: many counts
    t1_only = (off.t1_counts_x / (base.counter_clock_hz * off.t2) - 0.5) / 0.15 * G
    assert abs(t1_only - exact.accel[0]) > 5 * one_count


def test_decoder_calibration_differs_from_the_part(vehicle: Vehicle) -> None:
    # a decoder that assumes the datasheet's nominal 12.5 %/g for a 15 %/g part reads 20 % high
    profile = replace(
        shipped(vehicle), noise_density_ug_rthz=0.0, decoder_sensitivity_per_g=(0.125, 0.125)
    )
    r = run(profile, truth(nu_dot=(1.0, 0, 0, 0, 0, 0)), 1)[0]
    one_count = G / (r.t2_counts * 0.125)
    assert r.accel[0] == pytest.approx(1.0 * 0.15 / 0.125, abs=one_count)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_saturates_at_full_scale(vehicle: Vehicle, sign: float) -> None:
    profile = shipped(vehicle)
    readings = run(profile, truth(nu_dot=(sign * 3.0 * G, 0, 0, 0, 0, 0)), 500)
    assert readings[-1].specific_force[0] == pytest.approx(sign * 3.0 * G)
    duty = np.array([r.duty_x for r in readings])
    assert np.all(duty == profile.zero_g_duty[0] + sign * 2.0 * profile.sensitivity_per_g[0])
    one_count = count_worth_m_s2(profile, readings[-1])
    assert np.all(np.abs(decoded(readings) - sign * 2.0 * G) < one_count)


def test_spinning_off_centre_reads_the_centripetal_acceleration(vehicle: Vehicle) -> None:
    omega, x, y = 2.0, 0.2, 0.1
    profile = replace(shipped(vehicle), position_m=(x, y, 0.0), noise_density_ug_rthz=0.0)
    r = run(profile, truth(nu=(0, 0, 0, 0, 0, omega)), 1)[0]
    # ω × (ω × r) = −ω²·(x, y) for a yaw rate ω
    assert r.specific_force == pytest.approx((-(omega**2) * x, -(omega**2) * y))
    assert abs(r.accel[0] + omega**2 * x) < count_worth_m_s2(profile, r)


def test_angular_acceleration_off_centre_reads_tangentially(vehicle: Vehicle) -> None:
    profile = replace(shipped(vehicle), position_m=(0.3, 0.0, 0.0), noise_density_ug_rthz=0.0)
    r = run(profile, truth(nu_dot=(0, 0, 0, 0, 0, 3.0)), 1)[0]
    assert r.specific_force == pytest.approx((0.0, 3.0 * 0.3))  # ω̇ × r


def test_mounting_orientation_turns_the_axes(vehicle: Vehicle) -> None:
    # yawed 90°: the sensor's x axis is the body's y axis
    profile = replace(shipped(vehicle), orientation_deg=(0.0, 0.0, 90.0), noise_density_ug_rthz=0.0)
    r = run(profile, truth(nu_dot=(0.0, 2.0, 0, 0, 0, 0)), 1)[0]
    assert r.specific_force == pytest.approx((2.0, 0.0), abs=1e-12)


def test_the_step_mission_decodes_to_the_true_surge_acceleration(vehicle: Vehicle) -> None:
    """The paper's experiment (Table VI, set 1): what the onboard decoder gets from the duty
    cycles is the true surge acceleration plus the sensor's noise, nothing else."""
    plan = build_plan(load_mission_profile("step_thrust"), vehicle.thrusters)
    fast = FastModel(vehicle)
    dt, dt_ns = 1e-3, 1_000_000
    lag = fast.lag_factors(dt)
    state: tuple[float, ...] = (0.0,) * 12
    tau: Wrench = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    profile = replace(shipped(vehicle), position_m=(0.0, 0.0, 0.0))
    sensor = Adxl202(profile, SITE, stream(0, "sensor.adxl202"))
    true_a, measured = [], []
    for k in range(plan.duration_ns // dt_ns):
        t_ns = k * dt_ns
        tau_cmd = fast.wrench(plan.segments[plan.segment_index_at(t_ns)].command_n)
        nxt, deriv, tau_next = fast.step(state, tau, tau_cmd, (0.0, 0.0, 0.0), dt, lag)
        tr = Truth(t_ns, state[:6], state[6:], deriv[6:], (0.0,) * 6, (0.0,) * 6, (0.0, 0.0, 0.0))
        true_a.append(deriv[6])
        measured.append(sensor.sample(tr, t_ns).accel[0])
        state, tau = nxt, tau_next
    truth_a, meas = np.array(true_a), np.array(measured)
    assert 0.3 < truth_a.max() <= 0.6  # the run is the paper's, up to its 0.6 m/s² limit
    residual = meas - truth_a
    sigma_g = sensor.noise_sigma_g[0]
    count_g = 1.0 / (sensor.counts_per_period * profile.sensitivity_per_g[0])
    expected = G * math.sqrt(sigma_g**2 + count_g**2 / 12)  # noise and counter quantization
    # the counter's truncation leaves a bias below 0.1 count when its phase walks (the
    # profile's clock error), and the correlated noise averages down slowly
    a = math.exp(-2 * math.pi * sensor.bandwidth_hz[0] * 1e-3)
    sigma_mean = G * sigma_g * math.sqrt((1 + a) / (1 - a) / residual.size)
    assert abs(residual.mean()) < 0.1 * G * count_g + 4 * sigma_mean
    assert residual.std() == pytest.approx(expected, rel=0.15)
    # 1 s means follow the steps of the truth
    blocks = residual[: residual.size // 1000 * 1000].reshape(-1, 1000).mean(axis=1)
    sigma_block = sigma_mean * math.sqrt(residual.size / 1000)
    assert np.max(np.abs(blocks)) < 0.1 * G * count_g + 5 * sigma_block


_COMPONENT = st.one_of(
    st.sampled_from([0.0, -0.0, 1e-300, -1e-300]), st.floats(-50.0, 50.0, allow_nan=False)
)
_VECTOR = st.tuples(*[_COMPONENT] * 6)


@settings(max_examples=40, deadline=None)
@example(  # f_x is -0.0 and f_y is not zero: the sum 1·f0 + 0·f1 + 0·f2 is +0.0
    orientation=(0.0, 0.0, 0.0),
    truths=[
        (
            (0.0, 0.0, 1.0, 0.0, -0.0, 0.0),
            (0.0, 1.0, 1.0, 0.0, -0.0, 0.0),
            (-0.0, 1.0, 0.0, 0.0, -0.0, -0.0),
        )
    ],
)
@given(
    orientation=st.sampled_from([(0.0, 0.0, 0.0), (0.0, 0.0, 90.0), (10.0, -20.0, 30.0)]),
    truths=st.lists(st.tuples(_VECTOR, _VECTOR, _VECTOR), min_size=1, max_size=40),
)
def test_the_message_is_the_readings_and_the_specific_force_the_mountings(
    vehicle: Vehicle,
    orientation: tuple[float, float, float],
    truths: list[tuple[tuple[float, ...], ...]],
) -> None:
    """sample_json (the suite's path: a level mount's shortcut, the decoder's texts kept) gives
    sample(...).to_json() of a twin sensor to the byte, and the specific force is
    mounting.specific_force projected on the sensor's axes to the bit, signed zeros included."""
    profile = replace(shipped(vehicle), orientation_deg=orientation, position_m=(0.1, -0.2, 0.3))
    fast, slow, deferred, formed = (
        Adxl202(profile, SITE, stream(4, "sensor.adxl202")) for _ in range(4)
    )
    ux, uy = fast._ax, fast._ay
    for k, (eta, nu, nu_dot) in enumerate(truths):
        tr = Truth(k * PERIOD_NS, eta, nu, nu_dot, (0.0,) * 6, (0.0,) * 6, (0.0, 0.0, 0.0))
        reading = slow.sample(tr, k * PERIOD_NS)
        message = fast.sample_json(tr, k * PERIOD_NS)
        assert message == reading.to_json()
        # sample_form (what the suite hands a recorder process) formats into the same bytes
        form, form_values = deferred.sample_form(tr, k * PERIOD_NS)
        assert (form % form_values).encode() == message
        # the form the recorder process formats (the emulator's path) is the same bytes, and
        # the reading sample() sets slot by slot is the one the dataclass's __init__ makes
        fmt, values = reading.json_form()
        assert (fmt % values).encode() == message
        # sample_formed (the emulator's step): that reading and that form, from one call
        again, fmt_again, values_again = formed.sample_formed(tr, k * PERIOD_NS)
        assert again == reading and repr(again) == repr(reading)
        assert (fmt_again, values_again) == (fmt, values)
        assert [repr(v) for v in values_again] == [repr(v) for v in values]  # ±0.0 alike
        built = Adxl202Reading(*(getattr(reading, name) for name in Adxl202Reading._fields))
        assert built == reading and repr(built) == repr(reading)
        f = specific_force(tr, profile.position_m, SITE.gravity_m_s2)
        expected = tuple(u[0] * f[0] + u[1] * f[1] + u[2] * f[2] for u in (ux, uy))
        assert [struct.pack("<d", c) for c in reading.specific_force] == [
            struct.pack("<d", c) for c in expected
        ]


@pytest.mark.parametrize("orientation", [(0.0, 0.0, 0.0), (-0.0, -0.0, -0.0)])
def test_a_run_in_the_plane_of_surge_reads_the_projection_signed_zeros_included(
    vehicle: Vehicle, orientation: tuple[float, float, float]
) -> None:
    """No sway, roll or yaw (the paper's experiment): the lateral specific force is a signed
    zero that sample_json's level shortcuts (no trigonometry of a zero angle, no f·z when
    f·y is zero) must give to the bit, as mounting.specific_force projected does: every sign
    of every zero of y, z, roll, pitch, yaw, v, w, p, r, v̇, ṗ, ṙ, with u and u̇ of each sign
    (u̇ zero too)."""
    profile = replace(shipped(vehicle), orientation_deg=orientation)
    fast, slow = (Adxl202(profile, SITE, stream(5, "sensor.adxl202")) for _ in range(2))
    ux, uy = fast._ax, fast._ay
    k = 0
    for z in itertools.product((0.0, -0.0), repeat=12):
        for u, du in itertools.product((0.5, -0.5), (0.3, -0.3, 0.0, -0.0)):
            eta = (1.0, z[0], z[1], z[2], z[3], z[4])
            nu = (u, z[5], z[6], z[7], 0.0, z[8])
            nu_dot = (du, z[9], 0.0, z[10], 0.0, z[11])
            tr = Truth(k * PERIOD_NS, eta, nu, nu_dot, (0.0,) * 6, (0.0,) * 6, (0.0, 0.0, 0.0))
            reading = slow.sample(tr, k * PERIOD_NS)
            assert fast.sample_json(tr, k * PERIOD_NS) == reading.to_json()
            f = specific_force(tr, profile.position_m, SITE.gravity_m_s2)
            expected = tuple(a[0] * f[0] + a[1] * f[1] + a[2] * f[2] for a in (ux, uy))
            assert struct.pack("<2d", *reading.specific_force) == struct.pack("<2d", *expected)
            k += 1


def test_a_reading_is_an_immutable_value_that_a_fault_can_bias(vehicle: Vehicle) -> None:
    """The reading sample() builds with tuple.__new__ is the one its constructor makes: equal
    by value, immutable, pickled whole, and a scenario's sensor.bias_step on ``accel`` (a
    named tuple's _replace, not dataclasses.replace) biases that field alone."""
    reading = run(shipped(vehicle), truth(attitude_deg=(0.0, 10.0, 0.0)), 3)[-1]
    assert isinstance(reading, Adxl202Reading)
    again = Adxl202Reading(**reading._asdict())
    assert again == reading and hash(again) == hash(reading) and repr(again) == repr(reading)
    assert reading != reading._replace(t2_counts=reading.t2_counts + 1)
    assert pickle.loads(pickle.dumps(reading)) == reading
    # AttributeError: what the frozen dataclass raised too (FrozenInstanceError is one)
    assert issubclass(FrozenInstanceError, AttributeError)
    with pytest.raises(AttributeError):
        reading.accel = (0.0, 0.0)  # type: ignore[misc]
    faults = FaultTimeline(
        (Fault(FaultKind.SENSOR_BIAS_STEP, 0.0, 1.0, "adxl202", "accel", 0.5),), seed=0
    )
    faults.advance(0)
    biased = faults.reading("adxl202", reading)
    assert isinstance(biased, Adxl202Reading)
    assert biased.accel == (reading.accel[0] + 0.5, reading.accel[1] + 0.5)
    assert biased._replace(accel=reading.accel) == reading
    assert b'"accel":[' in biased.to_json() and biased.to_json() != reading.to_json()
