"""The camera's read noise: a seeded bank of noise images drawn once, and each frame's eye
taking one of them at a seeded offset and sign. Pure: no I/O.

Drawing 2 × W × H normal deviates per frame was the camera worker's largest single cost (about
a millisecond per eye at 320×240: a sixth of the frame), so the deviates are drawn once.

**The bank.** ``IMAGES`` images of (H + ``PAD``) × (W + ``PAD``) deviates σ·N(0, 1) (per
channel for an RGB camera), float32, from ``SeedSequence(seed, spawn_key=(crc32(
"sensor.stereo_camera"),))``; the left eye draws from the first half of the bank, the right
eye from the second, so that the two eyes of a frame never share noise (a stereo matcher
would find it).

**A frame.** Frame ``seq`` draws 8 words from ``SeedSequence(seed, spawn_key=(crc32(
"sensor.stereo_camera"), seq))``; with words 4e … 4e + 3 eye e takes one image k of its half,
an offset (dy, dx) in 0…``PAD`` each and a sign ±1: its noise is
±bank[k][dy : dy + H, dx : dx + W]. Each pixel's
noise is still N(0, σ²), independent of its neighbours' and of the other eye's; it depends only
on the seed, the sequence number and the eye (never on which frames were rendered or dropped).

**What repeats.** Two frames of one eye take the same image with probability 1/4 (a half has
4 images); then one's noise is the other's shifted by the difference of their offsets (and
perhaps negated) over the overlap, at least (W − PAD) × (H − PAD) pixels. They take the same
image, offset and sign, so the same noise pixel for pixel, with probability
1/(4 · 65² · 2) = 1/33 800: in a 60 s run at 10 Hz (600 frames, about 180 000 pairs of
frames) about 5 pairs of frames of an eye have identical noise. No frame's noise is a fixed
repeat of the frame before it.
"""

from __future__ import annotations

import zlib
from typing import Final

import numpy as np
from numpy.typing import NDArray

F32 = NDArray[np.float32]

#: the bank's images (half for each eye) and the margin (px) that the offsets range over
IMAGES: Final = 8
PAD: Final = 64
NOISE_STREAM: Final = "sensor.stereo_camera"
_KEY: Final = zlib.crc32(NOISE_STREAM.encode())


class NoiseBank:
    """The read-noise bank of one camera (module docstring). ``channels`` is 1 (mono) or 3."""

    def __init__(
        self, seed: int, sigma_dn: float, height: int, width: int, channels: int = 1
    ) -> None:
        self.seed, self.sigma_dn = seed, sigma_dn
        self.shape = (height, width) if channels == 1 else (height, width, channels)
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(_KEY,))))
        big = (height + PAD, width + PAD, *self.shape[2:])
        self._words: tuple[int, list[int]] = (-1, [])
        self.images: list[F32] = []
        for _ in range(IMAGES):
            image = rng.standard_normal(big, dtype=np.float32)
            image *= np.float32(sigma_dn)
            self.images.append(image)

    def choice(self, seq: int, eye: int) -> tuple[int, int, int, int]:
        """(image, dy, dx, sign) of eye ``eye`` (0 left, 1 right) of frame ``seq``."""
        if self._words[0] != seq:  # the right eye follows the left: one draw per frame
            state = np.random.SeedSequence(self.seed, spawn_key=(_KEY, seq)).generate_state(8)
            self._words = (seq, [int(v) for v in state])
        words = self._words[1][4 * eye : 4 * eye + 4]
        half = IMAGES // 2
        k = eye * half + words[0] % half
        dy, dx = words[1] % (PAD + 1), words[2] % (PAD + 1)
        return k, dy, dx, 1 if words[3] & 1 else -1

    def noise(self, seq: int, eye: int) -> tuple[F32, int]:
        """The noise of eye ``eye`` of frame ``seq``: a view into the bank (do not write to
        it) and the sign to apply it with."""
        k, dy, dx, sign = self.choice(seq, eye)
        h, w = self.shape[:2]
        return self.images[k][dy : dy + h, dx : dx + w], sign
