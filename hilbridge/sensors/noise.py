"""Gaussian draws from a sensor's own stream, fetched from numpy in blocks.

One ``standard_normal`` call per block instead of one per sample: a numpy call costs about a
microsecond, a list pop a few tens of nanoseconds, and the ADXL202 samples at 1 kHz. The block
size is fixed, so the numbers drawn depend only on the stream and on how many were used.
"""

from __future__ import annotations

import numpy as np

BLOCK = 2048


class Normals:
    """Standard normal numbers from one Generator, one at a time."""

    __slots__ = ("_rng", "buffer")

    def __init__(self, rng: np.random.Generator) -> None:
        self._rng = rng
        #: the numbers of the block not yet taken, the next one last (a caller at 1 kHz may
        #: pop them itself, two at a time, while two are left)
        self.buffer: list[float] = []

    def __call__(self) -> float:
        buffer = self.buffer
        if not buffer:
            buffer = self.buffer = self._rng.standard_normal(BLOCK).tolist()
            buffer.reverse()  # pop() from the end yields the stream in its own order
        return buffer.pop()

    def take(self, n: int) -> list[float]:
        """The next ``n`` numbers, in the stream's order: what ``n`` calls give, in one."""
        buffer = self.buffer
        if len(buffer) < n or n <= 0:  # the block runs out in between (or nothing to take)
            return [self() for _ in range(n)]
        out = buffer[-n:]
        del buffer[-n:]
        out.reverse()
        return out

    def pair(self) -> tuple[float, float]:
        """The next two numbers, in the stream's order (one call for the ADXL202's two axes)."""
        buffer = self.buffer
        if len(buffer) >= 2:
            return buffer.pop(), buffer.pop()
        return self(), self()
