"""The renderer: the light model's numbers, determinism, colour, open water, an eye out of the
water, and the profile sections' checks."""

from __future__ import annotations

import hashlib
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hilbridge.errors import ProfileError
from hilbridge.profiles import load_environment_profile, load_vehicle_profile
from hilbridge.profiles.sensors import StereoCameraProfile
from hilbridge.vision.render import ALBEDO, LUMA
from hilbridge.vision.spec import CameraSpec
from tests.conftest import PROFILES, VEHICLE_TOML
from tests.vision.helpers import facing_wall, renderer

AT_CO = StereoCameraProfile(position_m=(0.0, 0.0, 0.0))


@pytest.mark.parametrize("distance_m", [0.5, 2.0, 5.5])
def test_a_wall_pixel_is_the_beer_lambert_radiance(distance_m: float) -> None:
    """The centre pixel of a plain wall (texture 0.5) square on at Z, at depth z:
    Σ_k luma_k·(ρ_k·0.5·e^(−K_k z)·e^(−c_k Z) + B_k·e^(−K_k z)·(1 − e^(−c_k Z)))."""
    optics = load_environment_profile("dsto_tank").optics
    r = renderer(replace(AT_CO, binning=1, sensor_size_px=(641, 481)), plain=True, markers=False)
    depth = 2.4
    image = r.radiance(facing_wall(distance_m, depth), "left")
    got = float(image[240, 320])  # on the optical axis: range = Z, the point at depth z
    want = 0.0
    for k in range(3):
        t = math.exp(-optics.attenuation_per_m[k] * distance_m)
        lit = math.exp(-optics.diffuse_attenuation_per_m[k] * depth)
        want += LUMA[k] * (
            ALBEDO["wall"][k] * 0.5 * lit * t + optics.veiling_light[k] * lit * (1 - t)
        )
    assert got == pytest.approx(want, rel=2e-4)


def test_far_is_dimmer_and_flatter_than_near() -> None:
    r = renderer(AT_CO)
    near = r.radiance(facing_wall(1.0), "left").copy()
    far = r.radiance(facing_wall(6.0), "left").copy()
    assert far.std() < 0.7 * near.std()  # contrast falls as e^(−cZ)
    assert far.mean() < near.mean()


def _hash(images: tuple[np.ndarray, ...]) -> str:
    h = hashlib.sha256()
    for im in images:
        h.update(im.tobytes())
    return h.hexdigest()


def test_the_same_seed_gives_the_same_pixels_and_another_seed_other_noise() -> None:
    eta = (1.0, 0.3, 2.0, 0.05, -0.1, 0.4)
    a = renderer(AT_CO, seed=5).render_pair(eta, 17)
    b = renderer(AT_CO, seed=5).render_pair(eta, 17)
    assert _hash(a) == _hash(b)
    # the noise of a frame depends on its sequence number, not on the frames before it
    r = renderer(AT_CO, seed=5)
    r.render_pair(eta, 3)
    assert _hash(r.render_pair(eta, 17)) == _hash(a)
    assert _hash(r.render_pair(eta, 18)) != _hash(a)
    other = renderer(AT_CO, seed=6).render_pair(eta, 17)
    assert _hash(other) != _hash(a)
    # only the noise differs: σ = 2 DN
    diff = other[0].astype(float) - a[0].astype(float)
    assert abs(diff.mean()) < 0.1 and diff.std() == pytest.approx(2 * math.sqrt(2), rel=0.1)


@pytest.mark.parametrize("color", ["mono", "rgb"])
def test_the_masked_copy_without_cv2_copyto_gives_the_same_pixels(
    color: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """OpenCV 3.4, the floor, has no cv2.copyTo: the renderer's numpy stand-in must give the
    very pixels it gives, RGB and mono, a pose with several planes in view (tank corner)."""
    from hilbridge.vision import render

    eta = (1.0, 0.3, 2.0, 0.05, -0.1, 0.4)
    spec = replace(AT_CO, color=color)
    made = renderer(spec, seed=5).render_pair(eta, 17)
    monkeypatch.setattr(render, "_copy_to", render._copy_to_np)
    assert _hash(renderer(spec, seed=5).render_pair(eta, 17)) == _hash(made)


def test_both_eyes_differ_only_by_the_baseline() -> None:
    """Noise off, the right eye of a pose is the left eye moved B to the right."""
    quiet = replace(AT_CO, noise_sigma_dn=0.0)
    r = renderer(quiet)
    eta = (1.0, 0.0, 2.0, 0.0, 0.0, 0.2)
    _, right = r.render_pair(eta, 0)
    moved = (1.0 - 0.12 * math.sin(0.2), 0.12 * math.cos(0.2), 2.0, 0.0, 0.0, 0.2)
    left_moved, _ = r.render_pair(moved, 0)
    assert np.abs(left_moved.astype(int) - right.astype(int)).max() <= 1


def test_rgb_frames_are_bgr_and_the_water_is_blue_green() -> None:
    r = renderer(replace(AT_CO, color="rgb"))
    left, right = r.render_pair(facing_wall(4.0), 0)
    assert left.shape == (240, 320, 3) and right.shape == left.shape
    b, g, red = (float(left[..., i].mean()) for i in range(3))
    assert red < g and red < b  # red is absorbed first (c_red = 0.40 /m)
    mono = renderer(AT_CO, seed=0)
    gray = mono.radiance(facing_wall(4.0), "left").copy()
    rgb = r.radiance(facing_wall(4.0), "left")
    luma = sum(LUMA[k] * rgb[..., k] for k in range(3))
    np.testing.assert_allclose(luma, gray, rtol=1e-4, atol=1e-6)


def test_open_water_shows_the_surface_above_and_the_seabed_below() -> None:
    r = renderer(AT_CO, "dsto_tank_water")
    up = r.radiance((0.0, 0.0, 3.0, 0.0, math.radians(60), 0.0), "left").copy()
    down = r.radiance((0.0, 0.0, 3.0, 0.0, math.radians(-60), 0.0), "left").copy()
    assert up.mean() > 2 * down.mean()  # daylight through the surface
    level = r.radiance((0.0, 0.0, 3.0, 0.0, 0.0, 0.0), "left")
    # looking level: the top half is brighter (the surface), the bottom the seabed, and the
    # middle fades into the veiling light
    assert level[:60].mean() > level[180:].mean()
    assert np.isfinite(level).all()


def test_an_eye_out_of_the_water_still_renders() -> None:
    r = renderer(AT_CO, "dsto_tank_water")
    image = r.render_pair((0.0, 0.0, -0.3, 0.0, 0.0, 0.0), 0)[0]
    assert image.shape == (240, 320)
    top, bottom = image[:100].mean(), image[140:].mean()
    assert top > bottom  # the surface fills the half it faces


def test_the_spec_round_trips_and_names_a_bad_value() -> None:
    vehicle = load_vehicle_profile("adelaide_auv")
    env = load_environment_profile("dsto_tank")
    spec = CameraSpec.of(vehicle, env, seed=4)
    assert spec is not None
    again = CameraSpec.from_json(spec.to_json())
    assert again.profile == spec.profile and again.optics == spec.optics and again.seed == 4
    assert [p for p in again.boundaries.planes] == list(spec.boundaries.planes)
    bad = spec.to_json().replace('"binning": 2', '"binning": 3')
    with pytest.raises(ProfileError, match=r"<camera spec>.*profile\.sensor_size_px\[0\]"):
        CameraSpec.from_json(bad)
    off = replace(
        vehicle,
        sensors=replace(vehicle.sensors, stereo_camera=replace(spec.profile, enabled=False)),
    )
    assert CameraSpec.of(off, env, 0) is None


BAD = [
    ("baseline_m = 0.12", "baseline_m = 0.0", "sensors.stereo_camera.baseline_m", "must be > 0"),
    ("binning = 2", "binning = 7", "sensors.stereo_camera.sensor_size_px[0]", "whole number"),
    ("jpeg_quality = 80", "jpeg_quality = 101", "sensors.stereo_camera.jpeg_quality", "1…100"),
    ("log_rate_hz = 2.0", "log_rate_hz = 20.0", "sensors.stereo_camera.log_rate_hz", "<= rate_hz"),
    ('color = "mono"', 'color = "bayer"', "sensors.stereo_camera.color", "must be one of"),
    ("vignetting = 0.5", "vignetting = 1.5", "sensors.stereo_camera.vignetting", "0…1"),
]


@pytest.mark.parametrize(("old", "new", "key", "words"), BAD, ids=[b[2] + " " + b[1] for b in BAD])
def test_a_bad_camera_section_names_the_file_and_the_key(
    write_variant: object, old: str, new: str, key: str, words: str
) -> None:
    path: Path = write_variant(VEHICLE_TOML, [(old, new)])  # type: ignore[operator]
    with pytest.raises(ProfileError) as info:
        load_vehicle_profile(path)
    assert key in str(info.value) and words in str(info.value) and str(path) in str(info.value)


def test_a_bad_optics_value_names_the_key(write_variant: object) -> None:
    source = PROFILES / "environments" / "dsto_tank.toml"
    path: Path = write_variant(  # type: ignore[operator]
        source, [("attenuation_per_m = [0.40, 0.12, 0.15]", "attenuation_per_m = [0.4, -1, 0.1]")]
    )
    with pytest.raises(ProfileError, match=r"optics\.attenuation_per_m\[1\]: must be >= 0"):
        load_environment_profile(path)
