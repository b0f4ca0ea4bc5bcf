"""IMU: specific force and rates in z-down body axes (rest, tilt, turn, lever arm, mounting),
noise and drift statistics against the profile's densities, saturation, resolution,
determinism by seed, and /sensors/imu in a real MCAP from `hilbridge sim`."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hilbridge.cli import main
from hilbridge.log.reader import open_log
from hilbridge.log.sensor_schemas import SENSOR_SCHEMAS
from hilbridge.model.truth import Truth
from hilbridge.profiles import load_vehicle_profile
from hilbridge.profiles.sensors import ImuProfile
from hilbridge.seeding import stream
from hilbridge.sensors.imu import Imu, ImuReading
from tests.sensors.helpers import SITE, G, schema_errors, truth

SHIPPED = load_vehicle_profile("bluerov2_heavy").sensors.imu
assert SHIPPED is not None
#: the shipped part with every error switched off, at CO: readings are the exact truth
IDEAL = replace(
    SHIPPED,
    position_m=(0.0, 0.0, 0.0),
    gyro_noise_density_dps_rthz=0.0,
    gyro_bias_sigma_dps=0.0,
    gyro_bias_walk_dps_per_rts=0.0,
    gyro_resolution_dps=0.0,
    accel_noise_density_ug_rthz=0.0,
    accel_bias_sigma_mg=0.0,
    accel_bias_walk_mg_per_rts=0.0,
    accel_resolution_mg=0.0,
)


def sample(profile: ImuProfile, tr: Truth, seed: int = 1) -> ImuReading:
    return Imu(profile, SITE, stream(seed, "sensor.imu")).sample(tr, 0)


def run(profile: ImuProfile, tr: Truth, n: int, seed: int = 1) -> list[ImuReading]:
    imu = Imu(profile, SITE, stream(seed, "sensor.imu"))
    return [imu.sample(tr, k * imu.period_ns) for k in range(n)]


def at(profile: ImuProfile, position: tuple[float, float, float], **kw: object) -> ImuProfile:
    return replace(profile, position_m=position, **kw)  # type: ignore[arg-type]


def test_at_rest_level_reads_minus_g_on_z() -> None:
    r = sample(at(IDEAL, (0.1, -0.2, 0.3)), truth())
    assert r.accel_m_s2 == pytest.approx((0.0, 0.0, -G), abs=1e-12)
    assert r.gyro_rad_s == (0.0, 0.0, 0.0)
    assert not r.saturated


@pytest.mark.parametrize("theta_deg", [5.0, 20.0, 60.0, -30.0])
def test_pitched_nose_up_reads_plus_g_sin_theta_on_x(theta_deg: float) -> None:
    """f = −R(Θ)ᵀ·[0, 0, g] = g·[sin θ, −cos θ sin φ, −cos θ cos φ] at rest: nose up (θ > 0),
    the forward axis points partly up and reads +g sin θ."""
    th = math.radians(theta_deg)
    r = sample(IDEAL, truth(attitude_deg=(0.0, theta_deg, 45.0)))
    assert r.accel_m_s2 == pytest.approx((G * math.sin(th), 0.0, -G * math.cos(th)), abs=1e-12)


def test_rolled_to_starboard_reads_minus_g_sin_phi_on_y() -> None:
    phi = math.radians(25.0)
    r = sample(IDEAL, truth(attitude_deg=(25.0, 0.0, 0.0)))
    assert r.accel_m_s2 == pytest.approx((0.0, -G * math.sin(phi), -G * math.cos(phi)), abs=1e-12)


def test_steady_turn_centripetal_and_lever_arm() -> None:
    """u = 1 m/s, r = 0.5 rad/s, ν̇ = 0: at CO the specific force has ω × v = [0, r·u, 0]
    (toward the centre, to starboard); 0.2 m ahead of CO, ω × (ω × r) adds −r²·x on x."""
    turning = truth(nu=(1.0, 0.0, 0.0, 0.0, 0.0, 0.5))
    at_co = sample(IDEAL, turning)
    assert at_co.accel_m_s2 == pytest.approx((0.0, 0.5, -G), abs=1e-12)
    assert at_co.gyro_rad_s == pytest.approx((0.0, 0.0, 0.5), abs=1e-15)
    ahead = sample(at(IDEAL, (0.2, 0.0, 0.0)), turning)
    assert ahead.accel_m_s2 == pytest.approx((-0.25 * 0.2, 0.5 + 0.0, -G), abs=1e-12)
    assert ahead.gyro_rad_s == at_co.gyro_rad_s  # one rate for the whole rigid body


def test_angular_acceleration_at_a_lever_arm() -> None:
    """ω̇ × r: ṙ = 2 rad/s² at 0.2 m ahead gives 0.4 m/s² to starboard; q̇ = 1 rad/s² at 0.3 m
    below CO gives +0.3 m/s² forward."""
    spin_up = truth(nu_dot=(0.0, 0.0, 0.0, 0.0, 0.0, 2.0))
    assert sample(at(IDEAL, (0.2, 0.0, 0.0)), spin_up).accel_m_s2 == pytest.approx(
        (0.0, 0.4, -G), abs=1e-12
    )
    pitch_up = truth(nu_dot=(0.0, 0.0, 0.0, 0.0, 1.0, 0.0))
    assert sample(at(IDEAL, (0.0, 0.0, 0.3)), pitch_up).accel_m_s2 == pytest.approx(
        (0.3, 0.0, -G), abs=1e-12
    )


def test_linear_acceleration_adds_to_gravity() -> None:
    surging = truth(nu_dot=(0.6, 0.0, -0.2, 0.0, 0.0, 0.0))
    assert sample(IDEAL, surging).accel_m_s2 == pytest.approx((0.6, 0.0, -0.2 - G), abs=1e-12)


def test_mounting_orientation() -> None:
    """Yawed 90° in the body, the sensor's x is the body's y; upside down (rolled 180°) its z
    points up and reads +g at rest."""
    turning = truth(nu=(1.0, 0.0, 0.0, 0.1, 0.0, 0.5))
    yawed = sample(replace(IDEAL, orientation_deg=(0.0, 0.0, 90.0)), turning)
    assert yawed.accel_m_s2 == pytest.approx((0.5, 0.0, -G), abs=1e-12)
    assert yawed.gyro_rad_s == pytest.approx((0.0, -0.1, 0.5), abs=1e-12)
    flipped = sample(replace(IDEAL, orientation_deg=(180.0, 0.0, 0.0)), truth())
    assert flipped.accel_m_s2 == pytest.approx((0.0, 0.0, G), abs=1e-12)


def test_white_noise_matches_the_density_allan_deviation() -> None:
    """σ per sample = N/√Δt; the Allan deviation of white noise at τ is N/√τ."""
    profile = replace(IDEAL, gyro_noise_density_dps_rthz=0.004, accel_noise_density_ug_rthz=100.0)
    readings = run(profile, truth(), 50_000)
    dt = 1e-3
    gyro = np.array([r.gyro_rad_s for r in readings])
    accel = np.array([r.accel_m_s2 for r in readings]) - np.array([0.0, 0.0, -G])
    n_gyro = math.radians(0.004)
    n_accel = 100e-6 * 9.80665
    np.testing.assert_allclose(gyro.std(axis=0), n_gyro / math.sqrt(dt), rtol=0.02)
    np.testing.assert_allclose(accel.std(axis=0), n_accel / math.sqrt(dt), rtol=0.02)
    for data, density in ((gyro, n_gyro), (accel, n_accel)):
        for m in (10, 100):  # τ = 10 ms, 100 ms
            clusters = data[: len(data) // m * m].reshape(-1, m, 3).mean(axis=1)
            adev = np.sqrt(0.5 * np.mean(np.diff(clusters, axis=0) ** 2, axis=0))
            np.testing.assert_allclose(adev, density / math.sqrt(m * dt), rtol=0.1)


def test_bias_random_walk_steps_and_turn_on_spread() -> None:
    walk = replace(IDEAL, gyro_bias_walk_dps_per_rts=0.01, accel_bias_walk_mg_per_rts=0.5)
    readings = run(walk, truth(), 20_000)
    steps_g = np.diff(np.array([r.gyro_bias_rad_s for r in readings]), axis=0)
    steps_a = np.diff(np.array([r.accel_bias_m_s2 for r in readings]), axis=0)
    np.testing.assert_allclose(steps_g.std(axis=0), math.radians(0.01) * math.sqrt(1e-3), rtol=0.03)
    np.testing.assert_allclose(steps_a.std(axis=0), 0.5e-3 * 9.80665 * math.sqrt(1e-3), rtol=0.03)
    # the readings carry the bias (no noise here): reading = truth + bias
    last = readings[-1]
    assert last.gyro_rad_s == pytest.approx(last.gyro_bias_rad_s, abs=1e-15)
    assert np.array(last.accel_m_s2) - np.array(last.accel_bias_m_s2) == pytest.approx(
        [0.0, 0.0, -G], abs=1e-12
    )
    # turn-on biases over many seeds: 1σ as the profile says, independent of the walk
    biased = replace(IDEAL, gyro_bias_sigma_dps=0.5, accel_bias_sigma_mg=5.0)
    first = [sample(biased, truth(), seed) for seed in range(600)]
    np.testing.assert_allclose(
        np.std([r.gyro_bias_rad_s for r in first], axis=0), math.radians(0.5), rtol=0.1
    )
    np.testing.assert_allclose(
        np.std([r.accel_bias_m_s2 for r in first], axis=0), 5e-3 * 9.80665, rtol=0.1
    )


def test_same_seed_same_readings_other_seed_other() -> None:
    tr = truth(nu=(0.2, 0.0, 0.0, 0.0, 0.0, 0.1))
    a, b, c = run(SHIPPED, tr, 500, 7), run(SHIPPED, tr, 500, 7), run(SHIPPED, tr, 500, 8)
    assert [r.to_json() for r in a] == [r.to_json() for r in b]
    assert [r.gyro_rad_s for r in a] != [r.gyro_rad_s for r in c]


def test_saturation_and_resolution() -> None:
    fast_spin = truth(nu=(0.0, 0.0, 0.0, 0.0, 0.0, math.radians(2500.0)))
    r = sample(IDEAL, fast_spin)
    assert r.saturated and r.gyro_rad_s[2] == pytest.approx(math.radians(2000.0))
    coarse = replace(IDEAL, accel_resolution_mg=10.0, gyro_resolution_dps=1.0)
    q = sample(coarse, truth(nu=(0.0, 0.0, 0.0, 0.0, 0.0, math.radians(10.4))))
    step = 10e-3 * 9.80665
    assert q.accel_m_s2[2] / step == pytest.approx(round(-G / step), abs=1e-9)
    assert q.gyro_rad_s[2] == pytest.approx(math.radians(10.0))
    assert not q.saturated


def test_message_matches_its_schema() -> None:
    r = run(SHIPPED, truth(nu=(0.3, 0.0, 0.0, 0.0, 0.0, 0.05)), 3)[-1]
    msg = json.loads(r.to_json())
    assert schema_errors(msg, SENSOR_SCHEMAS["hilbridge.sensors.Imu"]) == []
    assert msg["t"] == pytest.approx(2e-3)
    assert msg["gyro_rad_s"] == pytest.approx(list(r.gyro_rad_s), rel=1e-8)


def test_sim_logs_the_imu_of_a_vehicle_that_has_one(tmp_path: Path) -> None:
    out = tmp_path / "bluerov.mcap"
    code = main(
        ["sim", "--vehicle", "bluerov2_heavy", "--duration", "3", "--out", str(out), "--quiet"]
    )
    assert code == 0
    log = open_log(out)
    imu = [m.data for m in log.iter_messages(["/sensors/imu"])]
    assert len(imu) == 3001  # 1 kHz from t = 0 to 3 s
    # the first second is at rest at the surface: less its bias, the accelerometer reads -g
    # on z (the noise averages out over 900 samples to ~0.1 mm/s²)
    still = np.array([np.subtract(m["accel_m_s2"], m["accel_bias_m_s2"]) for m in imu[:900]])
    np.testing.assert_allclose(still.mean(axis=0), [0.0, 0.0, -G], atol=0.002)
    # diving from t = 1 s: the vehicle accelerates down, z reads less than g in magnitude
    assert np.mean([m["accel_m_s2"][2] for m in imu[1001:1100]]) > -G + 0.1


def test_draws_taken_twelve_at_once_are_the_streams_own_order() -> None:
    """``Normals.take(n)`` gives what n calls give, across the blocks' ends too (BLOCK is not
    a multiple of 12), so the IMU's twelve draws a sample are the stream's, in its order."""
    from hilbridge.sensors.noise import BLOCK, Normals

    one, many = Normals(stream(5, "imu")), Normals(stream(5, "imu"))
    calls = [one() for _ in range(3 * BLOCK)]
    taken: list[float] = []
    while len(taken) + 12 <= len(calls):
        taken += many.take(12)
    assert BLOCK % 12 and taken == calls[: len(taken)]
    assert many.take(0) == []


def test_measure_is_the_sample_without_its_object() -> None:
    a, b = (Imu(SHIPPED, SITE, stream(9, "imu")) for _ in range(2))
    for k in range(50):
        t = truth(nu=(0.1 * k, 0.0, 0.2, 0.01, -0.02, 0.03), nu_dot=(0.5, 0.0, 0.0, 0.0, 0.1, 0.0))
        r = a.sample(t, k)
        assert b.measure(t) == (
            r.gyro_rad_s,
            r.accel_m_s2,
            r.gyro_bias_rad_s,
            r.accel_bias_m_s2,
            r.saturated,
        )
