"""The seeded texture of every boundary of the water, so that stereo matching has something to
match and a person sees where the camera looks. Pure: no I/O.

**Coordinates on a plane.** Each plane of :class:`~hilbridge.model.boundaries.Boundaries` gets
a 2-D frame: its origin is the foot of the NED origin on the plane (−d·n), and its axes
(e_u, e_v) are, for a horizontal plane (the surface, a floor), north and east; for a wall,
e_v is down and e_u = n × e_v (east on a north or south wall, north or south on an east or
west wall). A point P of the plane has texture coordinates (s, t) = ((P − origin)·e_u,
(P − origin)·e_v) in metres.

**What is drawn** (each plane from its own random stream, ``SeedSequence(texture_seed,
spawn_key=(crc32(plane name),))``, so the world is the same in every run and on every
machine):

* *noise* on every plane: Gaussian noise filtered to an amplitude spectrum ∝ 1/k (equal
  contrast in every octave, so the image has texture at every range) between wavelengths of
  2 m and 1.5 cm;
* in a tank, on the walls and the floor: *tiles* of 0.5 m, each a seeded shade lighter or
  darker, with 1 cm dark grout lines between them, and *markers*: a dark round spot
  (Gaussian, σ = 3 cm, 60 % deep) at every whole metre of (s, t) — with the tank's axes along
  north and east, at every point of a wall or the floor whose two NED coordinates in that
  plane are whole metres (the tests find them at the pixels the pinhole model predicts);
* on an open-water seabed: sand, the noise at twice the contrast over slow patches;
* on the surface, seen from below: bright sky light with faint ripples.

**Sampling.** Each plane's texture is periodic, 4 m × 4 m at 5 mm per texel (a wall longer
than 4 m repeats it; the period is far wider than any disparity). Texel (i, j) holds the
texture's value at (s, t) = ((i + ½)·τ, (j + ½)·τ). The renderer reads it through a pyramid
of 2×2 means (mipmaps, Williams 1983), one level per octave, blended by each pixel's
footprint on the plane, so a far or grazing surface does not alias (and both eyes, which
see it from nearly the same place, see the same thing).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import Final, cast

import cv2
import numpy as np
from numpy.typing import NDArray

from hilbridge.model.boundaries import Boundaries, Plane

F32 = NDArray[np.float32]

#: texel size (m) and period (texels) of level 0
TEXEL_M: Final = 0.005
PERIOD_TEXELS: Final = 800
#: pyramid levels: 5 mm … 16 cm per texel
LEVELS: Final = 6
TILE_M: Final = 0.5
GROUT_M: Final = 0.01
MARKER_SIGMA_M: Final = 0.03
MARKER_DEPTH: Final = 0.6
MARKER_SPACING_M: Final = 1.0


@dataclass(frozen=True)
class PlaneFrame:
    """A boundary plane with its texture frame (module docstring) and kind."""

    plane: Plane
    #: "surface", "wall", "floor" (a tank's) or "seabed" (open water's)
    kind: str
    origin: tuple[float, float, float]
    e_u: tuple[float, float, float]
    e_v: tuple[float, float, float]


def _unit(v: NDArray[np.float64]) -> tuple[float, float, float]:
    u = v / np.linalg.norm(v)
    return (float(u[0]), float(u[1]), float(u[2]))


def plane_frames(boundaries: Boundaries) -> list[PlaneFrame]:
    """The texture frame of every plane, in the boundaries' order."""
    out = []
    for pl in boundaries.planes:
        n = np.asarray(pl.normal, dtype=float)
        origin = -pl.offset * n
        if abs(n[2]) > 0.5:  # horizontal: north and east, projected onto the plane
            x = np.array([1.0, 0.0, 0.0])
            e_u = x - (x @ n) * n
            y = np.array([0.0, 1.0, 0.0])
            e_v = y - (y @ n) * n - (y @ _unit(e_u)) * np.asarray(_unit(e_u))
            kind = "surface" if n[2] > 0 else ("floor" if boundaries.tank else "seabed")
        else:  # a wall: v down the wall, u = n × v along it
            d = np.array([0.0, 0.0, 1.0])
            e_v = d - (d @ n) * n
            e_u = np.cross(n, _unit(e_v))
            kind = "wall"
        out.append(
            PlaneFrame(pl, kind, (float(origin[0]), float(origin[1]), float(origin[2])),
                       _unit(e_u), _unit(e_v))
        )  # fmt: skip
    return out


def plane_rng(texture_seed: int, name: str) -> np.random.Generator:
    """The random stream of one plane's texture."""
    key = zlib.crc32(name.encode("utf-8"))
    return np.random.Generator(
        np.random.PCG64(np.random.SeedSequence(texture_seed, spawn_key=(key,)))
    )


def _texel_centres(n: int) -> NDArray[np.float64]:
    return np.asarray((np.arange(n) + 0.5) * TEXEL_M, dtype=np.float64)


def spectral_noise(
    rng: np.random.Generator, n: int, longest_m: float, shortest_m: float
) -> NDArray[np.float64]:
    """Periodic Gaussian noise on an n × n texel grid, amplitude ∝ 1/k between the two
    wavelengths (smooth edges), zero mean and unit standard deviation."""
    white = rng.standard_normal((n, n))
    ky = np.fft.fftfreq(n, d=TEXEL_M)[:, None]
    kx = np.fft.rfftfreq(n, d=TEXEL_M)[None, :]
    k = np.hypot(kx, ky)  # cycles per metre
    k_lo, k_hi = 1.0 / longest_m, 1.0 / shortest_m
    with np.errstate(divide="ignore"):
        amp = np.where(k > 0, 1.0 / k, 0.0)
    amp *= (1.0 - np.exp(-((k / k_lo) ** 2))) * np.exp(-((k / k_hi) ** 2))
    field = np.fft.irfft2(np.fft.rfft2(white) * amp, s=(n, n))
    return np.asarray((field - field.mean()) / field.std(), dtype=np.float64)


def _tiles(rng: np.random.Generator, n: int) -> NDArray[np.float64]:
    """Tile shades (±0.08) with dark grout lines, as a multiplicative field around 1."""
    per = round(TILE_M / TEXEL_M)
    tiles_across = n // per
    shades = 1.0 + rng.uniform(-0.08, 0.08, size=(tiles_across, tiles_across))
    field = np.asarray(np.kron(shades, np.ones((per, per))), dtype=np.float64)
    half_grout = round(GROUT_M / TEXEL_M / 2)
    phase = np.arange(n) % per
    line = (phase < half_grout) | (phase >= per - half_grout)  # centred on the tile edge
    field[line, :] *= 0.65
    field[:, line] *= 0.65
    return field


def _markers(n: int) -> NDArray[np.float64]:
    """1 − depth·exp(−r²/2σ²) around every whole metre of (s, t): a multiplicative field."""
    c = _texel_centres(n)
    d = c - np.round(c / MARKER_SPACING_M) * MARKER_SPACING_M  # to the nearest whole metre
    g = np.exp(-(d**2) / (2.0 * MARKER_SIGMA_M**2))
    return np.asarray(1.0 - MARKER_DEPTH * np.outer(g, g), dtype=np.float64)


def plane_texture(
    frame: PlaneFrame, texture_seed: int, *, markers: bool = True, plain: bool = False
) -> F32:
    """Level 0 of one plane's texture: rows along t (e_v), columns along s (e_u). ``plain``:
    a uniform 0.5 (with the markers, if any) instead of noise and tiles, for measuring."""
    rng = plane_rng(texture_seed, frame.plane.name)
    n = PERIOD_TEXELS
    if plain:
        tex = np.full((n, n), 0.5)
        if markers and frame.kind in ("wall", "floor"):
            tex *= _markers(n)
    elif frame.kind == "surface":
        tex = 1.0 + 0.06 * spectral_noise(rng, n, 1.0, 0.1)
    elif frame.kind == "seabed":
        patches = spectral_noise(rng, n, 2.0, 0.5)
        tex = 0.5 + 0.08 * patches + 0.16 * spectral_noise(rng, n, 2.0, 0.015)
    else:
        tex = (0.5 + 0.12 * spectral_noise(rng, n, 2.0, 0.015)) * _tiles(rng, n)
        if markers:
            tex *= _markers(n)
    return np.asarray(np.clip(tex, 0.02, 1.5), dtype=np.float32)


#: the atlas's column stride κ and row stride D (module docstring of :class:`TextureAtlas`):
#: the smallest multiples of 2^(LEVELS−2) and 2^(LEVELS−1) that leave room for every level
COLUMN_STRIDE: Final = -(-(PERIOD_TEXELS + (1 << (LEVELS - 1))) // (1 << (LEVELS - 2))) * (
    1 << (LEVELS - 2)
)
ROW_STRIDE: Final = -(-(PERIOD_TEXELS + (1 << LEVELS)) // (1 << (LEVELS - 1))) * (1 << (LEVELS - 1))


@dataclass(frozen=True)
class TextureAtlas:
    """Every plane's texture and its pyramid in one image, so that one ``cv2.remap`` reads
    any plane at any level. Level L (period P_L = P/2^L texels, scale s_L = 2^−L) of plane j
    occupies the columns from ``column_offsets[L]`` = 2κ·(1 − s_L) and the rows from
    ``row_offsets[j][L]`` = j·D·s_L (κ = :data:`COLUMN_STRIDE`, D = :data:`ROW_STRIDE`), each
    texture with a one-texel border copied from the opposite edge so that bilinear reads wrap.
    So plane j's level-L texel (row r, column c) is at ``image[j·D·s_L + 1 + r, 2κ·(1 − s_L) +
    1 + c]``, and a level-0 texel coordinate (c_u, c_v) (texel centres at whole numbers) is
    read at level L at image x = s_L·(c_u + ½ − 2κ) + 2κ + ½, y = s_L·(c_v + ½ + j·D) + ½:
    level L + 1 at (x/2 + κ + ¼, y/2 + ¼), the same for every plane and level (what
    :class:`~hilbridge.vision.render.Renderer` relies on for its second read)."""

    frames: tuple[PlaneFrame, ...]
    image: F32
    column_offsets: tuple[int, ...]
    row_offsets: tuple[tuple[int, ...], ...]

    @property
    def texel_m(self) -> float:
        return TEXEL_M

    @property
    def period_texels(self) -> int:
        return PERIOD_TEXELS


def build_atlas(
    boundaries: Boundaries, texture_seed: int, *, markers: bool = True, plain: bool = False
) -> TextureAtlas:
    """The texture atlas of ``boundaries`` (about 0.1 s and 5 MB per plane); ``markers``
    and ``plain`` as for :func:`plane_texture`."""
    frames = tuple(plane_frames(boundaries))
    kappa, d = COLUMN_STRIDE, ROW_STRIDE
    columns = tuple(2 * kappa - (2 * kappa >> level) for level in range(LEVELS))
    rows = tuple(tuple(j * d >> level for level in range(LEVELS)) for j in range(len(frames)))
    width = columns[-1] + level_period(LEVELS - 1) + 2
    height = rows[-1][0] + PERIOD_TEXELS + 2
    image = np.zeros((height, width), dtype=np.float32)
    for j, frame in enumerate(frames):
        tex = plane_texture(frame, texture_seed, markers=markers, plain=plain)
        for level in range(LEVELS):
            if level:
                half = tex.shape[0] // 2
                tex = cast(F32, cv2.resize(tex, (half, half), interpolation=cv2.INTER_AREA))
            size = level_period(level) + 2
            r0, c0 = rows[j][level], columns[level]
            image[r0 : r0 + size, c0 : c0 + size] = np.pad(tex, 1, mode="wrap")
    return TextureAtlas(frames, image, columns, rows)


def level_period(level: int) -> int:
    """P_L, the period of level ``level`` in its texels."""
    return PERIOD_TEXELS >> level
