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
# rows of the tables read per pixel with cv2.LUT (index j·8 + L → value): per frame, plane j's
# light ρ_k·e^(−K_k·o_z) (an RGB camera's; a mono camera's is chosen by masks); fixed,
# the level's scale 2^−L and the read's y offset (TextureAtlas; its x offset is a function
# of the scale alone, two scalar passes instead of a table)
_LIGHT, _SCALE, _Y0 = 0, 3, 4
_ROWS: Final = 5
_INV_LN2: Final = 1.0 / math.log(2.0)


def _copy_to_np(
    src: NDArray[np.float32], mask: NDArray[np.uint8], dst: NDArray[np.float32]
) -> None:
    """dst = src where mask is set, as cv2.copyTo does (the same bits: a copy, no arithmetic)."""
    np.copyto(dst, src, where=mask != 0)


#: dst = src where mask: cv2.copyTo, whose Python binding OpenCV 3.4 (the floor) lacks
_copy_to = getattr(cv2, "copyTo", None) or _copy_to_np
# the work arrays, each name an array of its own or another's that is dead by then: a frame
# streams fewer distinct megabytes through the caches (after the texture read, its
# coordinates' arrays carry the light)
_BUFFERS = ("w", "tmp", "depth", "cu", "cv", "lod", "frac", "my", "lower", "upper")
_ALIASES = {
    "mx": "w",  # w is dead once its log is taken
    "scale": "lod",  # lod is dead once it is split into level and weight
    "z": "cu",
    "range": "cv",
    "att": "w",
    "lit": "my",
    "direct": "lod",
    "veil": "upper",
    "lit1": "frac",  # frac is dead once the texture is read
    "lit2": "depth",  # depth is dead once the range is made
}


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
        self._grid_t = np.column_stack((nodes, np.ones(len(nodes)))).T  # (3, nodes)
        node = np.arange(len(nodes)).reshape(len(gx), len(gy))
        #: (4, cells): each cell's corner nodes
        self._cells = np.stack(
            (node[:-1, :-1], node[1:, :-1], node[:-1, 1:], node[1:, 1:])
        ).reshape(4, -1)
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
        albedo = np.array([ALBEDO[f.kind] for f in atlas.frames])
        #: (3, planes): each plane's ρ_k, times luma_k for a mono camera
        self._albedo_t = (albedo if self.color else albedo * np.asarray(LUMA)).T.copy()
        self._rows = np.arange(len(planes)) << _LEVEL_BITS
        self._c = [float(c) for c in optics.attenuation_per_m]
        self._kd = [float(c) for c in optics.diffuse_attenuation_per_m]
        self._kd_arr = np.asarray(self._kd)
        # the veiling light B_k, times luma_k for a mono camera
        self._veil = [
            float(c) * (1.0 if self.color else LUMA[k]) for k, c in enumerate(optics.veiling_light)
        ]
        self._period = float(atlas.period_texels)
        # the texture axes (u of every plane, then v) in texels, and their origins' offsets
        axes = np.vstack((self._eu, self._ev))
        self._axes = axes / TEXEL_M
        self._axes_origin = (np.vstack((self._origins, self._origins)) * axes).sum(
            axis=1
        ) / TEXEL_M + 0.5
        # the tables (index j·8 + L); the per-frame rows are written at j·8 (plane lookups)
        n = len(planes)
        self._tables = np.zeros((_ROWS, 256), dtype=np.float32)
        kappa, d = float(COLUMN_STRIDE), float(ROW_STRIDE)
        for j in range(n):
            for level in range(LEVELS - 1):
                i = (j << _LEVEL_BITS) + level
                s = 2.0**-level
                self._tables[_SCALE, i] = s
                self._tables[_Y0, i] = s * (0.5 + j * d) + 0.5
        self._x_up = np.float32(kappa + 0.25)
        self._u_shift = 0.5 - 2.0 * kappa
        self._x_level = 2.0 * kappa + 0.5
        # lod = log2(|m|²/(f·τ)) − 2·log2 w − log2 s: the first term per pixel, once
        self._lod_base = (np.log2(norm2) - math.log2(self._f * TEXEL_M)).astype(np.float32)
        shape = self.shape
        self._b = {name: np.empty(shape, dtype=np.float32) for name in _BUFFERS}
        self._b.update({name: self._b[other] for name, other in _ALIASES.items()})
        self._pick = np.empty(shape, dtype=np.uint8)
        self._level = np.empty(shape, dtype=np.uint8)
        self._index = np.empty(shape, dtype=np.uint8)
        #: the plane loop's masks, one per plane after the first that a frame sees (where it is
        #: nearer than those before it): a mono camera's light is chosen with them again
        self._masks: list[U8] = []
        self._step = np.empty(shape, dtype=np.uint8)
        self._rgb = np.empty((*shape, 3), dtype=np.float32) if self.color else self._b["tmp"]
        sigma = self.profile.noise_sigma_dn
        channels = 3 if self.color else 1
        self._noise = NoiseBank(seed, sigma, *shape, channels) if sigma > 0 else None
        #: to_pixels' work arrays, by the radiance's shape
        self._dn: dict[tuple[int, ...], F32] = {}

    # --- one eye ---------------------------------------------------------------------------

    def _affine(self, coef: list[float], out: F32) -> F32:
        """a·x + b·y + c over the image for coef = [a, b, c], into ``out`` (one SIMD pass)."""
        return cast(F32, cv2.addWeighted(self._x, coef[0], self._y, coef[1], coef[2], dst=out))

    def _visible(self, g: NDArray[np.float64]) -> list[int]:
        """The planes that may be seen (ascending): every plane that is the nearest anywhere
        in the image, and a few more. Inverse depths are affine, so over a cell of a coarse
        grid each plane's is largest and smallest at a corner; the nearest plane's, W, is at
        least every plane's smallest there. A plane whose largest is below that bound (or
        not positive) in every cell is nearer nowhere in it: it is behind the others."""
        corners = (g @ self._grid_t)[:, self._cells]  # (planes, 4, cells)
        high, low = corners.max(axis=1), corners.min(axis=1)
        bound = low.max(axis=0)
        seen = ((high >= bound) & (high > 0.0)).any(axis=1)
        return [int(j) for j in np.flatnonzero(seen)]

    def radiance(self, eta: ArrayLike, eye: str) -> F32:
        """What ``eye`` sees at pose ``eta``: radiance (H, W), or (H, W, 3) in R, G, B order
        for an RGB camera, before vignetting, exposure and noise. The result is a work
        array of this renderer: valid until the next call."""
        r_wo, o = self.rig.eye_pose(eta, eye)
        return self._radiance(r_wo, o)

    def _radiance(self, r_wo: NDArray[np.float64], o: NDArray[np.float64]) -> F32:
        """:meth:`radiance` of the eye at ``o`` turned by ``r_wo`` (optical → NED)."""
        b, pick, step, t = self._b, self._pick, self._step, self._tables
        s = self._normals @ o + self._offsets
        inside = float(s.min()) >= MIN_CLEARANCE_M
        np.maximum(s, MIN_CLEARANCE_M, out=s)
        g = (self._normals @ r_wo) / -s[:, None]  # (planes, 3): inverse depth coefficients
        seen = self._visible(g)
        # texture coordinate numerators c·w = (e·R_wo/τ + b·g)·m, the offsets b taken into
        # one period first (the texture repeats) so that float32 keeps sub-texel precision
        base = (self._axes @ o - self._axes_origin) % self._period
        coefs = self._axes @ r_wo + base[:, None] * np.vstack((g, g))
        n = len(s)
        gl, nul, nvl = g.tolist(), coefs[:n].tolist(), coefs[n:].tolist()
        w, tmp, cu, cv = b["w"], b["tmp"], b["cu"], b["cv"]
        if not seen:  # cannot happen in water bounded by a surface and a floor
            w.fill(MIN_INVERSE_DEPTH)
            pick.fill(0)
            cu.fill(0.0)
            cv.fill(0.0)
        else:
            j = seen[0]
            self._affine(gl[j], w)
            self._affine(nul[j], cu)
            self._affine(nvl[j], cv)
            pick.fill(j << _LEVEL_BITS)
            # seen is ascending, so j·8 exceeds every index in pick so far: max(pick, mask & j·8)
            # is j·8 where the plane is nearer and pick elsewhere
            for i, j in enumerate(seen[1:]):
                if i == len(self._masks):
                    self._masks.append(np.empty(self.shape, dtype=np.uint8))
                mask = self._masks[i]
                self._affine(gl[j], tmp)
                cv2.compare(tmp, w, cv2.CMP_GT, dst=mask)
                cv2.max(w, tmp, dst=w)
                np.bitwise_and(mask, np.uint8(j << _LEVEL_BITS), out=step)
                cv2.max(pick, step, dst=pick)
                _copy_to(self._affine(nul[j], tmp), mask, cu)
                _copy_to(self._affine(nvl[j], tmp), mask, cv)
        np.maximum(w, MIN_INVERSE_DEPTH, out=w)
        depth = np.divide(1.0, w, out=b["depth"])
        cv2.multiply(cu, depth, dst=cu)
        cv2.multiply(cv, depth, dst=cv)
        self._wrap(cu, self._u_shift)  # c_u + ½ − 2κ: the level's x is then s·c_u' + 2κ + ½
        self._wrap(cv)
        # the per-frame table rows: each plane's light (ρ_k·e^(−K_k·o_z))
        oz = float(o[2])
        t[_LIGHT : _LIGHT + 3, self._rows] = self._albedo_t * np.exp(-oz * self._kd_arr)[:, None]
        tex = self._texture(cu, cv, w, seen, (-np.log2(s)).tolist())
        # z − o_z = Z·(R_wo·m)_z, at least −o_z (no point lit above the surface: an eye in
        # the water sees none)
        zz = self._affine(r_wo[2].tolist(), b["z"])
        cv2.multiply(zz, depth, dst=zz)
        if not inside:
            np.maximum(zz, -oz, out=zz)
        rng = cv2.multiply(depth, self._norm, dst=b["range"])
        zc = max(oz, 0.0)
        att, lit, coef = b["att"], b["lit"], b["tmp"]
        bks = [self._veil[k] * math.exp(-self._kd[k] * zc) for k in range(3)]
        if not self.color:
            direct, veil, lits = b["direct"], b["veil"], (lit, b["lit1"], b["lit2"])
            veil.fill(sum(bks))
            for ch in range(3):
                # lit_k = e^(−K_k·(z − o_z))·e^(−c_k·r); veil −= luma·B·e^(−K·z_cam)·e^(−c·r)
                cv2.exp(cv2.addWeighted(rng, -self._c[ch], zz, -self._kd[ch], 0.0,
                                        dst=lits[ch]), dst=lits[ch])  # fmt: skip
                cv2.exp(np.multiply(rng, np.float32(-self._c[ch]), out=att), dst=att)
                cv2.scaleAdd(att, -bks[ch], veil, dst=veil)
            # direct = Σ_k luma·ρ_k·e^(−K_k·o_z)·lit_k of the pixel's plane: each seen plane's
            # sum by scalars, chosen with the plane loop's masks in its order (where pick
            # has that plane), instead of three per-pixel table reads
            light = t[_LIGHT : _LIGHT + 3, self._rows]
            self._plane_light(lits, light[:, seen[0] if seen else 0], direct)
            for j, mask in zip(seen[1:], self._masks, strict=False):
                _copy_to(self._plane_light(lits, light[:, j], coef), mask, direct)
            cv2.accumulateProduct(direct, tex, veil)
            return veil
        out = self._rgb
        for ch in range(3):
            cv2.exp(cv2.addWeighted(rng, -self._c[ch], zz, -self._kd[ch], 0.0, dst=lit), dst=lit)
            lit *= cv2.LUT(pick, t[_LIGHT + ch : _LIGHT + ch + 1], dst=coef)
            lit *= tex
            cv2.exp(np.multiply(rng, np.float32(-self._c[ch]), out=att), dst=att)
            bk = bks[ch]
            cv2.addWeighted(att, -bk, lit, 1.0, bk, dst=lit)  # + bk·(1 − att)
            out[..., ch] = lit
        return out

    @staticmethod
    def _plane_light(lits: tuple[F32, F32, F32], coef: NDArray[np.float32], out: F32) -> F32:
        """Σ_k coef_k·lit_k into ``out``."""
        np.multiply(lits[0], coef[0], out=out)
        cv2.scaleAdd(lits[1], float(coef[1]), out, dst=out)
        cv2.scaleAdd(lits[2], float(coef[2]), out, dst=out)
        return out

    def _wrap(self, c: F32, shift: float = 0.0) -> None:
        """c − ⌊c/P⌋·P + shift in place: texel coordinates into one period (and shifted)."""
        tmp = np.multiply(c, np.float32(1.0 / self._period), out=self._b["tmp"])
        np.floor(tmp, out=tmp)
        if shift:
            cv2.addWeighted(tmp, -self._period, c, 1.0, shift, dst=c)
        else:
            cv2.scaleAdd(tmp, -self._period, c, dst=c)

    def _texture(self, cu: F32, cv: F32, w: F32, seen: list[int], neg_log2_s: list[float]) -> F32:
        """Trilinear read of the atlas at level-0 texel coordinates (cu, cv) of each pixel's
        plane: the levels L and L + 1 around lod = log2(|m|²/(f·w²·s)/τ) (the footprint, module
        docstring), each with one ``cv2.remap``. ``seen``: the planes the plane loop took, in
        its order; ``neg_log2_s``: −log2 of each plane's distance."""
        b, t = self._b, self._tables
        first = seen[0] if seen else 0
        lod, frac, scale, tmp = b["lod"], b["frac"], b["scale"], b["tmp"]
        level, index = self._level, self._index
        # lod = log2(|m|²/(f·τ)) − 2·log2 w − log2 s, the last per plane: each seen plane's
        # image by a scalar, chosen with the plane loop's masks (as pick is)
        log_w = cv2.log(w, dst=tmp)
        cv2.addWeighted(log_w, -2.0 * _INV_LN2, self._lod_base, 1.0, neg_log2_s[first], dst=lod)
        for j, mask in zip(seen[1:], self._masks, strict=False):
            cv2.addWeighted(log_w, -2.0 * _INV_LN2, self._lod_base, 1.0, neg_log2_s[j], dst=frac)
            _copy_to(frac, mask, lod)
        np.clip(lod, 0.0, LEVELS - 1.0, out=lod)
        np.copyto(level, lod, casting="unsafe")  # ⌊lod⌋ (lod ≥ 0)
        cv2.min(level, LEVELS - 2, dst=level)  # (numpy's, with a scalar: 10x slower)
        np.subtract(lod, level, out=frac)  # the upper level's weight
        cv2.add(self._pick, level, dst=index)  # j·8 + L
        cv2.LUT(index, t[_SCALE : _SCALE + 1], dst=scale)
        mx, my = b["mx"], b["my"]
        # level L at x = s·(c_u + ½ − 2κ) + 2κ + ½ (the shift of c_u made by _wrap),
        # y = s·c_v + y0(j, L) (TextureAtlas)
        cv2.multiply(cu, scale, dst=mx)
        cv2.add(mx, self._x_level, dst=mx)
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
        r_wo, centres = self.rig.eyes_pose(eta)
        left, right = (
            self.to_pixels(self._radiance(r_wo, centres[i]), seq, i) for i in range(len(EYES))
        )
        return left, right
