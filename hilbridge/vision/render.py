"""Render what each eye of the stereo rig sees of the water's boundaries. Pure: no I/O.

**Geometry** (numpy and OpenCV, vectorised over the pixels). A pixel (u, v) of an eye looks
along d = R_wo·m with m = K⁻¹[u, v, 1]ᵀ = (x, y, 1) its normalised coordinates, from the
optical centre o. A boundary plane n·p + d₀ = 0 (n into the water, s = n·o + d₀ > 0 the eye's
distance to it) is met at the depth (optical z) Z = −s / (n·d); so its inverse depth
w = 1/Z = −(R_woᵀn)·m / s is an affine function of (x, y). The water is convex
(:mod:`hilbridge.model.boundaries`), so the plane a pixel sees is the one of largest positive
inverse depth: one affine image per plane that a corner of the image sees, and a running
maximum. The hit point p = o + Z·R_wo·m gives the plane's texture coordinates (texels)
c = b + Z·(e·R_wo·m)/τ for its axis e and the eye's offset b along it; c·w is affine too, so
the running maximum carries each coordinate's numerator along (a masked copy), and one product
with Z gives the coordinates. Likewise the depth of the point lit, z = o_z + Z·(R_wo·m)_z, and
the range r = Z·|m|. An eye out of the water (through the surface, or a wall's thickness) is
taken as 1 mm inside it: the boundary fills the half of the image that faces it.

**Texture** from :mod:`hilbridge.vision.texture`, read with ``cv2.remap`` (bilinear) from
the two pyramid levels nearest the pixel's footprint on the plane,
r / (f·cos i) = |m|² / (f·w²·s) with i the angle of incidence (trilinear mipmapping,
Williams 1983); the atlas's layout makes the second level's coordinates the first's halved
plus a constant (:class:`~hilbridge.vision.texture.TextureAtlas`).

**Light** (per channel k = red, green, blue; :class:`~hilbridge.profiles.environment.Optics`):
L_k = ρ_k·tex·e^(−K_k·z)·e^(−c_k·r) + B_k·e^(−K_k·z_cam)·(1 − e^(−c_k·r)), with ρ the
surface's colour (:data:`ALBEDO`); the surface seen from below is bright sky light,
ρ = (1.0, 1.0, 1.0) at z = 0. Grayscale is the BT.601 luma 0.299 R + 0.587 G + 0.114 B.
Then vignetting, V = (1 − a) + a·cos⁴θ (θ the pixel's angle off the axis, cos θ = 1/|m|: the
cos⁴ law of natural vignetting, e.g. Ray, *Applied Photographic Optics*, 2002; a share
a = ``vignetting`` of it), exposure (DN = 255·exposure·V·L), read noise N(0, σ²) per pixel,
rounding to the nearest and clipping to 0…255 (``cv2.add`` into 8 bits).

**Noise** for frame ``seq`` of eye e is a view of a seeded bank of noise images at an offset
drawn from ``SeedSequence(seed, spawn_key=(crc32("sensor.stereo_camera"), seq, e))``
(:mod:`hilbridge.vision.noise`, which says what repeats): a frame's pixels depend only on the
seed, the pose and its sequence number, never on which frames before it were rendered or
dropped.

**Cost.** Everything that does not depend on the pose is made once (the rays, the vignetting
and exposure gain, the footprint's pixel term, the noise, the per-level tables); every work
array is preallocated and float32 (uint8 for plane and level indices), and each pass over the
image is one OpenCV or numpy call into an existing array (``benchmarks/bench_camera.py``).
"""

from __future__ import annotations

import math
from typing import Final, cast

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hilbridge.model.boundaries import Boundaries
from hilbridge.profiles.environment import Optics
from hilbridge.profiles.sensors import StereoCameraProfile
from hilbridge.vision.camera import EYES, StereoRig
from hilbridge.vision.noise import NOISE_STREAM, NoiseBank
from hilbridge.vision.texture import COLUMN_STRIDE, LEVELS, ROW_STRIDE, TEXEL_M, TextureAtlas

F32 = NDArray[np.float32]
U8 = NDArray[np.uint8]

__all__ = ["ALBEDO", "LUMA", "NOISE_STREAM", "Renderer"]

#: BT.601 luma weights of R, G, B
LUMA: Final = (0.299, 0.587, 0.114)
#: surface colours ρ (R, G, B) by plane kind [assumption: a painted tank, concrete, sand]
ALBEDO: Final = {
    "wall": (0.70, 0.78, 0.85),
    "floor": (0.62, 0.64, 0.64),
    "seabed": (0.78, 0.70, 0.50),
    "surface": (1.0, 1.0, 1.0),
}
#: an eye out of the water is taken this far inside it (m)
MIN_CLEARANCE_M: Final = 1e-3
#: inverse depth floor (1/m): a ray along a plane of open water ends 10 km away
MIN_INVERSE_DEPTH: Final = 1e-4
#: a pixel's plane j and pyramid level L share one uint8 index, j·8 + L (cv2.LUT's tables)
_LEVEL_BITS: Final = 3
MAX_PLANES: Final = 256 >> _LEVEL_BITS
#: cells (across, down) of the grid that culls the planes hidden behind others
_CULL_GRID: Final = (8, 6)
# rows of the tables read per pixel with cv2.LUT (index j·8 + L → value): per frame, −log2 of
# plane j's distance and its light ρ_k·e^(−K_k·o_z) (times luma_k for a mono camera); fixed,
# the level's scale 2^−L and the read's x and y offsets (TextureAtlas)
_LOG_DIST, _LIGHT, _SCALE, _X0, _Y0 = 0, 1, 4, 5, 6
_ROWS: Final = 7
_INV_LN2: Final = 1.0 / math.log(2.0)
_BUFFERS = (
    "w", "tmp", "depth", "cu", "cv", "z", "range", "att", "lit", "direct", "veil",
    "lod", "frac", "scale", "mx", "my", "lower", "upper",
)  # fmt: skip


class Renderer:
    """Renders the rig's two eyes (module docstring). Build once (it lays out the pixel rays,
    its tables, its noise and its work arrays), then :meth:`render_pair` per frame. Not
    thread-safe: one renderer per thread."""

    def __init__(
        self,
        rig: StereoRig,
        boundaries: Boundaries,
        optics: Optics,
        atlas: TextureAtlas,
        seed: int,
    ) -> None:
        self.rig = rig
        self.profile: StereoCameraProfile = rig.profile
        self.seed = seed
        self.atlas = atlas
        k = rig.intrinsics
        self.shape = (k.height, k.width)
        self.color = self.profile.color == "rgb"
        self._f = float(k.fx)
        u, v = np.meshgrid(np.arange(k.width), np.arange(k.height))
        x, y = (u - k.cx) / k.fx, (v - k.cy) / k.fy
        self._x, self._y = x.astype(np.float32), y.astype(np.float32)
        norm2 = x * x + y * y + 1.0
        self._norm = np.sqrt(norm2).astype(np.float32)
        # a coarse grid over the image from corner pixel to corner pixel, for culling
        gx = np.linspace(-k.cx / k.fx, (k.width - 1 - k.cx) / k.fx, _CULL_GRID[0] + 1)
        gy = np.linspace(-k.cy / k.fy, (k.height - 1 - k.cy) / k.fy, _CULL_GRID[1] + 1)
        nodes = np.stack(np.meshgrid(gx, gy, indexing="ij"), axis=-1).reshape(-1, 2)
        self._grid = np.column_stack((nodes, np.ones(len(nodes))))  # (nodes, 3): (x, y, 1)
        a = self.profile.vignetting
        vignette = (1.0 - a) + a / (norm2 * norm2)
        self._gain = (255.0 * self.profile.exposure * vignette).astype(np.float32)
        if self.color:
            self._gain3 = np.repeat(self._gain[..., None], 3, axis=2)
        planes = [f.plane for f in atlas.frames]
        if [p.name for p in planes] != [p.name for p in boundaries.planes]:
            raise ValueError("the texture atlas was built for other boundaries")
        if len(planes) > MAX_PLANES:
            raise ValueError(f"at most {MAX_PLANES} boundary planes, got {len(planes)}")
        self._normals = np.array([p.normal for p in planes])
        self._offsets = np.array([p.offset for p in planes])
        self._origins = np.array([f.origin for f in atlas.frames])
        self._eu = np.array([f.e_u for f in atlas.frames])
        self._ev = np.array([f.e_v for f in atlas.frames])
        self._albedo = np.array([ALBEDO[f.kind] for f in atlas.frames])
        self._c = [float(c) for c in optics.attenuation_per_m]
        self._kd = [float(c) for c in optics.diffuse_attenuation_per_m]
        self._veil = [float(c) for c in optics.veiling_light]
        self._period = float(atlas.period_texels)
        # the tables (index j·8 + L); the per-frame rows are written at j·8 (plane lookups)
        n = len(planes)
        self._tables = np.zeros((_ROWS, 256), dtype=np.float32)
        kappa, d = float(COLUMN_STRIDE), float(ROW_STRIDE)
        for j in range(n):
            for level in range(LEVELS - 1):
                i = (j << _LEVEL_BITS) + level
                s = 2.0**-level
                self._tables[_SCALE, i] = s
                self._tables[_X0, i] = s * (0.5 - 2.0 * kappa) + 2.0 * kappa + 0.5
                self._tables[_Y0, i] = s * (0.5 + j * d) + 0.5
        self._x_up = np.float32(kappa + 0.25)
        # lod = log2(|m|²/(f·τ)) − 2·log2 w − log2 s: the first term per pixel, once
        self._lod_base = (np.log2(norm2) - math.log2(self._f * TEXEL_M)).astype(np.float32)
        shape = self.shape
        self._b = {name: np.empty(shape, dtype=np.float32) for name in _BUFFERS}
        self._pick = np.empty(shape, dtype=np.uint8)
        self._level = np.empty(shape, dtype=np.uint8)
        self._index = np.empty(shape, dtype=np.uint8)
        self._mask = np.empty(shape, dtype=np.uint8)
        self._step = np.empty(shape, dtype=np.uint8)
        self._rgb = np.empty((*shape, 3), dtype=np.float32) if self.color else self._b["tmp"]
        sigma = self.profile.noise_sigma_dn
        channels = 3 if self.color else 1
        self._noise = NoiseBank(seed, sigma, *shape, channels) if sigma > 0 else None
        #: to_pixels' work arrays, by the radiance's shape
        self._dn: dict[tuple[int, ...], F32] = {}

    # --- one eye ---------------------------------------------------------------------------

    def _affine(self, coef: NDArray[np.float64], out: F32) -> F32:
        """a·x + b·y + c over the image for coef = (a, b, c), into ``out`` (one SIMD pass)."""
        a, b, c = (float(v) for v in coef)
        return cast(F32, cv2.addWeighted(self._x, a, self._y, b, c, dst=out))

    def _visible(self, g: NDArray[np.float64]) -> NDArray[np.intp]:
        """The planes that may be seen (ascending): every plane that is the nearest anywhere
        in the image, and a few more. Inverse depths are affine, so over a cell of a coarse
        grid each plane's is largest and smallest at a corner; the nearest plane's, W, is at
        least every plane's smallest there. A plane whose largest is below that bound (or
        not positive) in every cell is nearer nowhere in it: it is behind the others."""
        nx, ny = _CULL_GRID
        w = (self._grid @ g.T).T.reshape(len(g), nx + 1, ny + 1)
        corners = np.stack((w[:, :-1, :-1], w[:, 1:, :-1], w[:, :-1, 1:], w[:, 1:, 1:]))
        high, low = corners.max(axis=0), corners.min(axis=0)  # (planes, nx, ny)
        bound = np.maximum(low.max(axis=0), 0.0)
        return np.flatnonzero(((high > bound) | ((high == bound) & (high > 0))).any(axis=(1, 2)))

    def radiance(self, eta: ArrayLike, eye: str) -> F32:
        """What ``eye`` sees at pose ``eta``: radiance (H, W), or (H, W, 3) in R, G, B order
        for an RGB camera, before vignetting, exposure and noise. The result is a work
        array of this renderer: valid until the next call."""
        r_wo, o = self.rig.eye_pose(eta, eye)
        b, pick, mask, step, t = self._b, self._pick, self._mask, self._step, self._tables
        s = np.maximum(self._normals @ o + self._offsets, MIN_CLEARANCE_M)
        g = -(self._normals @ r_wo) / s[:, None]  # (planes, 3): inverse depth coefficients
        seen = self._visible(g)
        # texture coordinate numerators c·w = (e·R_wo/τ + b·g)·m, the offsets b taken into
        # one period first (the texture repeats) so that float32 keeps sub-texel precision
        rel = o - self._origins
        period = self._period
        base_u = ((rel * self._eu).sum(axis=1) / TEXEL_M - 0.5) % period
        base_v = ((rel * self._ev).sum(axis=1) / TEXEL_M - 0.5) % period
        nu = self._eu @ r_wo / TEXEL_M + base_u[:, None] * g
        nv = self._ev @ r_wo / TEXEL_M + base_v[:, None] * g
        w, tmp, cu, cv = b["w"], b["tmp"], b["cu"], b["cv"]
        if len(seen) == 0:  # cannot happen in water bounded by a surface and a floor
            w.fill(MIN_INVERSE_DEPTH)
            pick.fill(0)
            cu.fill(0.0)
            cv.fill(0.0)
        else:
            j = int(seen[0])
            self._affine(g[j], w)
            self._affine(nu[j], cu)
            self._affine(nv[j], cv)
            pick.fill(j << _LEVEL_BITS)
            # seen is ascending, so j·8 exceeds every index in pick so far: max(pick, mask & j·8)
            # is j·8 where the plane is nearer and pick elsewhere
            for j in seen[1:]:
                j = int(j)
                self._affine(g[j], tmp)
                cv2.compare(tmp, w, cv2.CMP_GT, dst=mask)
                cv2.max(w, tmp, dst=w)
                np.bitwise_and(mask, np.uint8(j << _LEVEL_BITS), out=step)
                cv2.max(pick, step, dst=pick)
                cv2.copyTo(self._affine(nu[j], tmp), mask, cu)
                cv2.copyTo(self._affine(nv[j], tmp), mask, cv)
        np.maximum(w, MIN_INVERSE_DEPTH, out=w)
        depth = np.divide(1.0, w, out=b["depth"])
        np.multiply(cu, depth, out=cu)
        np.multiply(cv, depth, out=cv)
        self._wrap(cu)
        self._wrap(cv)
        # the per-frame table rows: −log2 s per plane and its light (ρ_k·e^(−K_k·o_z))
        rows = np.arange(len(s)) << _LEVEL_BITS
        t[_LOG_DIST, rows] = -np.log2(s)
        oz = float(o[2])
        light = self._albedo * np.exp(-np.asarray(self._kd) * oz)
        if not self.color:
            light = light * np.asarray(LUMA)
        t[_LIGHT : _LIGHT + 3, rows] = light.T
        tex = self._texture(cu, cv, w)
        # z − o_z = Z·(R_wo·m)_z, at least −o_z (no point lit above the surface)
        zz = self._affine(r_wo[2], b["z"])
        np.multiply(zz, depth, out=zz)
        np.maximum(zz, -oz, out=zz)
        rng = np.multiply(depth, self._norm, out=b["range"])
        zc = max(oz, 0.0)
        att, lit, coef = b["att"], b["lit"], b["tmp"]
        if not self.color:
            direct, veil = b["direct"], b["veil"]
            direct.fill(0.0)
            veil.fill(sum(LUMA[k] * self._veil[k] * math.exp(-self._kd[k] * zc) for k in range(3)))
            for ch in range(3):
                # direct += luma·ρ·e^(−K·z)·e^(−c·r); veil −= luma·B·e^(−K·z_cam)·e^(−c·r)
                cv2.exp(cv2.addWeighted(rng, -self._c[ch], zz, -self._kd[ch], 0.0, dst=lit),
                        dst=lit)  # fmt: skip
                cv2.accumulateProduct(lit, cv2.LUT(pick, t[_LIGHT + ch : _LIGHT + ch + 1],
                                                   dst=coef), direct)  # fmt: skip
                cv2.exp(np.multiply(rng, np.float32(-self._c[ch]), out=att), dst=att)
                bk = LUMA[ch] * self._veil[ch] * math.exp(-self._kd[ch] * zc)
                cv2.scaleAdd(att, -bk, veil, dst=veil)
            cv2.accumulateProduct(direct, tex, veil)
            return veil
        out = self._rgb
        for ch in range(3):
            cv2.exp(cv2.addWeighted(rng, -self._c[ch], zz, -self._kd[ch], 0.0, dst=lit), dst=lit)
            lit *= cv2.LUT(pick, t[_LIGHT + ch : _LIGHT + ch + 1], dst=coef)
            lit *= tex
            cv2.exp(np.multiply(rng, np.float32(-self._c[ch]), out=att), dst=att)
            bk = self._veil[ch] * math.exp(-self._kd[ch] * zc)
            cv2.addWeighted(att, -bk, lit, 1.0, bk, dst=lit)  # + bk·(1 − att)
            out[..., ch] = lit
        return out

    def _wrap(self, c: F32) -> None:
        """c − ⌊c/P⌋·P in place: texel coordinates into one period."""
        tmp = np.multiply(c, np.float32(1.0 / self._period), out=self._b["tmp"])
        np.floor(tmp, out=tmp)
        cv2.scaleAdd(tmp, -self._period, c, dst=c)

    def _texture(self, cu: F32, cv: F32, w: F32) -> F32:
        """Trilinear read of the atlas at level-0 texel coordinates (cu, cv) of each pixel's
        plane: the levels L and L + 1 around lod = log2(|m|²/(f·w²·s)/τ) (the footprint, module
        docstring), each with one ``cv2.remap``."""
        b, t = self._b, self._tables
        lod, frac, scale, tmp = b["lod"], b["frac"], b["scale"], b["tmp"]
        level, index = self._level, self._index
        cv2.log(w, dst=lod)
        cv2.LUT(self._pick, t[_LOG_DIST : _LOG_DIST + 1], dst=tmp)  # −log2 s
        cv2.addWeighted(lod, -2.0 * _INV_LN2, tmp, 1.0, 0.0, dst=lod)
        lod += self._lod_base  # + log2(|m|²/(f·τ))
        np.maximum(lod, 0.0, out=lod)
        np.minimum(lod, LEVELS - 1.0, out=lod)
        np.copyto(level, lod, casting="unsafe")  # ⌊lod⌋ (lod ≥ 0)
        np.minimum(level, LEVELS - 2, out=level)
        np.subtract(lod, level, out=frac)  # the upper level's weight
        cv2.add(self._pick, level, dst=index)  # j·8 + L
        cv2.LUT(index, t[_SCALE : _SCALE + 1], dst=scale)
        mx, my = b["mx"], b["my"]
        # level L at x = s·c_u + x0(L), y = s·c_v + y0(j, L) (TextureAtlas)
        cv2.LUT(index, t[_X0 : _X0 + 1], dst=mx)
        cv2.accumulateProduct(cu, scale, mx)
        cv2.LUT(index, t[_Y0 : _Y0 + 1], dst=my)
        cv2.accumulateProduct(cv, scale, my)
        image = self.atlas.image
        lower = cv2.remap(image, mx, my, cv2.INTER_LINEAR, dst=b["lower"],
                          borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
        # level L + 1: (x/2 + κ + ¼, y/2 + ¼)
        cv2.addWeighted(mx, 0.5, mx, 0.0, float(self._x_up), dst=mx)
        cv2.addWeighted(my, 0.5, my, 0.0, 0.25, dst=my)
        upper = cv2.remap(image, mx, my, cv2.INTER_LINEAR, dst=b["upper"],
                          borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
        cv2.subtract(upper, lower, dst=upper)
        cv2.accumulateProduct(upper, frac, lower)
        return cast(F32, lower)

    # --- the pair --------------------------------------------------------------------------

    def to_pixels(self, radiance: F32, seq: int, eye: int) -> U8:
        """Radiance → 8-bit pixels: vignetting, exposure, read noise, rounding, clipping. An
        RGB image comes out in OpenCV's B, G, R order."""
        color = radiance.ndim == 3
        dn = self._dn.get(radiance.shape)
        if dn is None:
            dn = self._dn[radiance.shape] = np.empty_like(radiance)
        np.multiply(radiance, self._gain3 if color else self._gain, out=dn)
        if self._noise is None:
            out = cv2.convertScaleAbs(dn)  # dn ≥ 0: rounded and saturated to 0…255
        else:
            noise, sign = self._noise.noise(seq, eye)
            out = (cv2.add if sign > 0 else cv2.subtract)(dn, noise, dtype=cv2.CV_8U)
        # a new array: a Frame keeps it
        return cast(U8, cv2.cvtColor(out, cv2.COLOR_RGB2BGR) if color else out)

    def render_pair(self, eta: ArrayLike, seq: int) -> tuple[U8, U8]:
        """Both eyes at pose ``eta`` (the same instant), frame ``seq``'s noise."""
        left, right = (
            self.to_pixels(self.radiance(eta, eye), seq, i) for i, eye in enumerate(EYES)
        )
        return left, right
