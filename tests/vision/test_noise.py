"""The read-noise bank: each frame's noise is N(0, σ²) per pixel, the two eyes never share it,
it depends only on the seed and the frame, and frames' noise is uncorrelated."""

from __future__ import annotations

import numpy as np
import pytest

from hilbridge.vision.noise import IMAGES, PAD, NoiseBank

H, W, SIGMA = 60, 80, 2.0


def _signed(bank: NoiseBank, seq: int, eye: int) -> np.ndarray:
    view, sign = bank.noise(seq, eye)
    assert view.shape == (H, W)
    return sign * view.astype(np.float64)


def test_a_frame_has_the_sensor_noise_and_the_eyes_do_not_share_it() -> None:
    bank = NoiseBank(3, SIGMA, H, W)
    for seq in range(20):
        left, right = _signed(bank, seq, 0), _signed(bank, seq, 1)
        for eye in (left, right):
            assert abs(eye.mean()) < 0.1
            assert eye.std() == pytest.approx(SIGMA, rel=0.05)
        assert abs(np.corrcoef(left.ravel(), right.ravel())[0, 1]) < 0.06
        k_left, k_right = bank.choice(seq, 0)[0], bank.choice(seq, 1)[0]
        assert k_left < IMAGES // 2 <= k_right  # disjoint halves of the bank


def test_the_noise_depends_only_on_the_seed_and_the_frame() -> None:
    a, b = NoiseBank(5, SIGMA, H, W), NoiseBank(5, SIGMA, H, W)
    b.noise(99, 0)  # b has drawn another frame first
    for seq in (17, 3, 17):
        for eye in (0, 1):
            np.testing.assert_array_equal(_signed(a, seq, eye), _signed(b, seq, eye))
    other = NoiseBank(6, SIGMA, H, W)
    assert not np.array_equal(_signed(other, 17, 0), _signed(a, 17, 0))


def test_frames_take_every_image_offset_and_sign_and_average_out() -> None:
    """Over 2000 frames each eye uses all of its images, offsets across 0…PAD and both signs;
    the mean of N frames' noise falls as σ/√N (the frames' noise is uncorrelated)."""
    bank = NoiseBank(0, SIGMA, H, W)
    n = 2000
    choices = np.array([bank.choice(seq, 0) for seq in range(n)])
    assert set(choices[:, 0]) == set(range(IMAGES // 2))
    assert choices[:, 1].min() == 0 and choices[:, 1].max() == PAD
    assert choices[:, 2].min() == 0 and choices[:, 2].max() == PAD
    assert 0.45 < np.mean(choices[:, 3] > 0) < 0.55
    total = np.zeros((H, W))
    for seq in range(n):
        total += _signed(bank, seq, 0)
    assert (total / n).std() == pytest.approx(SIGMA / np.sqrt(n), rel=0.15)


def test_an_rgb_bank_has_noise_per_channel() -> None:
    bank = NoiseBank(1, SIGMA, H, W, channels=3)
    view, _ = bank.noise(0, 0)
    assert view.shape == (H, W, 3)
    c = np.corrcoef(view.reshape(-1, 3).T)
    assert np.abs(c[np.triu_indices(3, 1)]).max() < 0.06
