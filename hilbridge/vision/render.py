"""Render what each eye of the stereo rig sees of the water's boundaries. Pure: no I/O.

**Geometry** (numpy, vectorised over the pixels). A pixel (u, v) of an eye looks along
d = R_wo·m with m = K⁻¹[u, v, 1]ᵀ = (x, y, 1) its normalised coordinates, from the optical
centre o. A boundary plane n·p + d₀ = 0 (n into the water, s = n·o + d₀ > 0 the eye's distance
to it) is met at the depth (optical z) Z = −s / (n·d); so its inverse depth 1/Z = −(R_woᵀn)·m / s
is an affine function of (x, y). The water is convex (:mod:`hilbridge.model.boundaries`), so
the plane a pixel sees is the one of largest positive inverse depth: one (N, 3) × (3, planes)
product and an argmax per eye. The hit point p = o + Z·R_wo·m then gives the plane's texture
coordinates, the range r = Z·|m| and the depth of the point lit. An eye out of the water
(through the surface, or a wall's thickness) is taken as 1 mm inside it: the boundary fills
the half of the image that faces it.

**Texture** from :mod:`hilbridge.vision.texture`, read with ``cv2.remap`` (bilinear) from
the two pyramid levels nearest the pixel's footprint on the plane,
r / (f·cos i) = |m|² / (f·(1/Z)²·s) with i the angle of incidence (trilinear mipmapping,
Williams 1983).

**Light** (per channel k = red, green, blue; :class:`~hilbridge.profiles.environment.Optics`):
L_k = ρ_k·tex·e^(−K_k·z)·e^(−c_k·r) + B_k·e^(−K_k·z_cam)·(1 − e^(−c_k·r)), with ρ the
surface's colour (:data:`ALBEDO`); the surface seen from below is bright sky light,
ρ = (1.0, 1.0, 1.0) at z = 0. Grayscale is the BT.601 luma 0.299 R + 0.587 G + 0.114 B.
Then vignetting, V = (1 − a) + a·cos⁴θ (θ the pixel's angle off the axis, cos θ = 1/|m|: the
cos⁴ law of natural vignetting, e.g. Ray, *Applied Photographic Optics*, 2002; a share
a = ``vignetting`` of it), exposure (DN = 255·exposure·V·L), read noise N(0, σ²) per pixel,
rounding and clipping to 0…255.

**Noise** for frame ``seq`` of eye e comes from ``SeedSequence(seed, spawn_key=(crc32(
"sensor.stereo_camera"), seq, e))``: a frame's pixels depend only on the seed, the pose and
its sequence number, never on which frames before it were rendered or dropped.
"""

from __future__ import annotations

import math
import zlib
from typing import Final, cast

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hilbridge.model.boundaries import Boundaries
from hilbridge.profiles.environment import Optics
from hilbridge.profiles.sensors import StereoCameraProfile
from hilbridge.vision.camera import EYES, StereoRig
from hilbridge.vision.texture import LEVELS, TEXEL_M, TextureAtlas

F32 = NDArray[np.float32]
U8 = NDArray[np.uint8]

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
NOISE_STREAM: Final = "sensor.stereo_camera"

# rows of the per-plane tables (cv2.LUT: plane index → value): u coefficients (a, b, c, base),
# v likewise, ln s, the plane's first atlas row (j·P + ½ before scaling, 2j + ½ after), the
# row step to the next level (j + ¼), its colour ρ (R, G, B)
_U, _V, _LOG_DIST, _ROW_SCALED, _ROW, _ROW_UP, _ALBEDO = 0, 4, 8, 9, 10, 11, 12
_Q = 15
_PER_FRAME = (*range(_U, _U + 4), *range(_V, _V + 4), _LOG_DIST)
_PER_PLANE = (_ROW_SCALED, _ROW, _ROW_UP, _ALBEDO, _ALBEDO + 1, _ALBEDO + 2)
# rows of the level tables (level index L → value): 2^−L, level L's first column + ½, and
# level L + 1's first column + ½ minus half of level L's
_SCALE, _COLUMN, _COLUMN_UP = 0, 1, 2
_INV_LN2: Final = 1.0 / math.log(2.0)
_BUFFERS = (
    "w", "tmp", "depth", "cu", "cv", "z", "range", "att", "lit", "direct", "veil",
    "lod", "frac", "scale", "lvl", "mx", "my",
)  # fmt: skip


def noise_rng(seed: int, seq: int, eye: int) -> np.random.Generator:
    """The read-noise stream of frame ``seq`` of eye ``eye`` (0 left, 1 right)."""
    key = zlib.crc32(NOISE_STREAM.encode())
    return np.random.Generator(
        np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(key, seq, eye)))
    )


class Renderer:
    """Renders the rig's two eyes (module docstring). Build once (it lays out the pixel rays
    and its work arrays), then :meth:`render_pair` per frame. Not thread-safe: one renderer
    per thread."""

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
        self._x = ((u - k.cx) / k.fx).astype(np.float32)
        self._y = ((v - k.cy) / k.fy).astype(np.float32)
        self._norm2 = (self._x * self._x + self._y * self._y + 1.0).astype(np.float32)
        self._norm = np.sqrt(self._norm2)
        # image corners: the inverse depth is affine, so a plane is seen iff a corner sees it
        xs = np.array([-k.cx / k.fx, (k.width - 1 - k.cx) / k.fx])
        ys = np.array([-k.cy / k.fy, (k.height - 1 - k.cy) / k.fy])
        self._corners = np.array([[a, b, 1.0] for a in xs for b in ys])
        a = self.profile.vignetting
        vignette = (1.0 - a) + a / (self._norm2 * self._norm2)
        self._gain = (255.0 * self.profile.exposure * vignette).astype(np.float32)
        planes = [f.plane for f in atlas.frames]
        if [p.name for p in planes] != [p.name for p in boundaries.planes]:
            raise ValueError("the texture atlas was built for other boundaries")
        if len(planes) > 255:
            raise ValueError(f"at most 255 boundary planes, got {len(planes)}")
        self._normals = np.array([p.normal for p in planes])
        self._offsets = np.array([p.offset for p in planes])
        self._origins = np.array([f.origin for f in atlas.frames])
        self._eu = np.array([f.e_u for f in atlas.frames])
        self._ev = np.array([f.e_v for f in atlas.frames])
        albedo = np.array([ALBEDO[f.kind] for f in atlas.frames])
        self._c = [float(c) for c in optics.attenuation_per_m]
        self._kd = [float(c) for c in optics.diffuse_attenuation_per_m]
        self._veil = [float(c) for c in optics.veiling_light]
        # per-plane tables read per pixel with cv2.LUT (plane index → value)
        self._tables = np.zeros((_Q, 256), dtype=np.float32)
        n = len(planes)
        period = atlas.period_texels
        index = np.arange(n, dtype=float)
        self._tables[_ROW_SCALED, :n] = index * period + 0.5
        self._tables[_ROW, :n] = 2.0 * index + 0.5
        self._tables[_ROW_UP, :n] = index + 0.25
        self._tables[_ALBEDO : _ALBEDO + 3, :n] = albedo.T
        self._level_tables = np.zeros((3, 256), dtype=np.float32)
        for level in range(LEVELS - 1):
            column, column_up = atlas.column_offsets[level], atlas.column_offsets[level + 1]
            self._level_tables[_SCALE, level] = 2.0**-level
            self._level_tables[_COLUMN, level] = column + 0.5
            self._level_tables[_COLUMN_UP, level] = column_up + 0.5 - (column + 0.5) / 2.0
        self._lod_base = (np.log2(self._norm2) - math.log2(self._f * TEXEL_M)).astype(np.float32)
        self._period = np.float32(period)
        self._inv_period = np.float32(1.0 / period)
        shape = self.shape
        self._b = {name: np.empty(shape, dtype=np.float32) for name in _BUFFERS}
        self._lut = np.empty((_Q, *shape), dtype=np.float32)
        self._pick = np.empty(shape, dtype=np.uint8)
        self._level = np.empty(shape, dtype=np.uint8)
        self._mask = np.empty(shape, dtype=bool)
        self._step = np.empty(shape, dtype=np.uint8)
        self._rgb = np.empty((*shape, 3), dtype=np.float32) if self.color else self._mask
        #: to_pixels' work arrays (DN, noise), by the radiance's shape
        self._dn: dict[tuple[int, ...], tuple[F32, F32]] = {}

    # --- one eye ---------------------------------------------------------------------------

    def _affine(self, a: float, b: float, c: float, out: F32) -> F32:
        """a·x + b·y + c over the image, into ``out`` (one SIMD pass)."""
        return cast(F32, cv2.addWeighted(self._x, a, self._y, b, c, dst=out))

    @staticmethod
    def _coefficients(g: NDArray[np.float64], j: int) -> tuple[float, float, float]:
        """Plane ``j``'s inverse-depth coefficients (a, b, c) of a·x + b·y + c."""
        return float(g[j, 0]), float(g[j, 1]), float(g[j, 2])

    def radiance(self, eta: ArrayLike, eye: str) -> F32:
        """What ``eye`` sees at pose ``eta``: radiance (H, W), or (H, W, 3) in R, G, B order
        for an RGB camera, before vignetting, exposure and noise. The result is a work
        array of this renderer: valid until the next call."""
        r_wo, o = self.rig.eye_pose(eta, eye)
        b, lut, pick = self._b, self._lut, self._pick
        s = np.maximum(self._normals @ o + self._offsets, MIN_CLEARANCE_M)
        g = -(self._normals @ r_wo) / s[:, None]  # (planes, 3): inverse depth coefficients
        seen = np.flatnonzero((self._corners @ g.T).max(axis=0) > 0.0)
        w, tmp = b["w"], b["tmp"]
        if len(seen) == 0:  # cannot happen in water bounded by a surface and a floor
            w.fill(MIN_INVERSE_DEPTH)
            pick.fill(0)
        else:
            self._affine(*self._coefficients(g, seen[0]), out=w)
            pick.fill(seen[0])
            # seen is ascending, so j exceeds every index in pick so far: max(pick, j·mask)
            # is j where the plane is nearer and pick elsewhere (a masked copyto costs 20×)
            mask, step = self._mask, self._step
            for j in seen[1:]:
                self._affine(*self._coefficients(g, j), out=tmp)
                np.greater(tmp, w, out=mask)
                np.multiply(mask.view(np.uint8), np.uint8(j), out=step)
                np.maximum(pick, step, out=pick)
                np.maximum(w, tmp, out=w)
        np.maximum(w, MIN_INVERSE_DEPTH, out=w)
        depth = np.divide(1.0, w, out=b["depth"])
        # the seen planes' coefficients (s, t in texels, z in m = base + Z·(a·x + b·y + c))
        t = self._tables
        rel = o - self._origins
        u_coef, v_coef = self._eu @ r_wo / TEXEL_M, self._ev @ r_wo / TEXEL_M
        t[_U : _U + 3, seen] = u_coef[seen].T
        t[_U + 3, seen] = (rel[seen] * self._eu[seen]).sum(axis=1) / TEXEL_M - 0.5
        t[_V : _V + 3, seen] = v_coef[seen].T
        t[_V + 3, seen] = (rel[seen] * self._ev[seen]).sum(axis=1) / TEXEL_M - 0.5
        t[_LOG_DIST, seen] = np.log(s[seen])
        for q in _PER_FRAME + _PER_PLANE:
            cv2.LUT(pick, t[q : q + 1], dst=lut[q])
        cu = self._coordinate(_U, depth, b["cu"])
        cv = self._coordinate(_V, depth, b["cv"])
        self._wrap(cu)
        self._wrap(cv)
        zhit = self._affine(float(r_wo[2, 0]), float(r_wo[2, 1]), float(r_wo[2, 2]), b["z"])
        zhit *= depth
        zhit += np.float32(o[2])
        np.maximum(zhit, 0.0, out=zhit)
        tex = self._texture(cu, cv, w)
        rng = np.multiply(depth, self._norm, out=b["range"])
        zc = max(float(o[2]), 0.0)
        att, lit = b["att"], b["lit"]
        if not self.color:
            direct, veil = b["direct"], b["veil"]
            direct.fill(0.0)
            veil.fill(0.0)
            for ch in range(3):
                cv2.exp(np.multiply(rng, np.float32(-self._c[ch]), out=att), dst=att)
                cv2.exp(np.multiply(zhit, np.float32(-self._kd[ch]), out=lit), dst=lit)
                lit *= att
                lit *= lut[_ALBEDO + ch]
                cv2.scaleAdd(lit, LUMA[ch], direct, dst=direct)
                bk = LUMA[ch] * self._veil[ch] * math.exp(-self._kd[ch] * zc)
                cv2.addWeighted(att, -bk, veil, 1.0, bk, dst=veil)  # += bk·(1 − att)
            direct *= tex
            direct += veil
            return direct
        out = self._rgb
        for ch in range(3):
            cv2.exp(np.multiply(rng, np.float32(-self._c[ch]), out=att), dst=att)
            cv2.exp(np.multiply(zhit, np.float32(-self._kd[ch]), out=lit), dst=lit)
            lit *= att
            lit *= lut[_ALBEDO + ch]
            lit *= tex
            bk = self._veil[ch] * math.exp(-self._kd[ch] * zc)
            cv2.addWeighted(att, -bk, lit, 1.0, bk, dst=lit)
            out[..., ch] = lit
        return out

    def _wrap(self, c: F32) -> None:
        """c − ⌊c/P⌋·P in place: texel coordinates into one period."""
        tmp = np.multiply(c, self._inv_period, out=self._b["tmp"])
        np.floor(tmp, out=tmp)
        tmp *= self._period
        c -= tmp

    def _coordinate(self, q: int, depth: F32, out: F32) -> F32:
        """base + Z·(a·x + b·y + c) with the per-pixel a, b, c, base of table rows q…q+3."""
        lut, tmp = self._lut, self._b["tmp"]
        np.multiply(lut[q], self._x, out=out)
        np.multiply(lut[q + 1], self._y, out=tmp)
        out += tmp
        out += lut[q + 2]
        out *= depth
        out += lut[q + 3]
        return out

    def _texture(self, cu: F32, cv: F32, w: F32) -> F32:
        """Trilinear read of the atlas at level-0 texel coordinates (cu, cv) of each pixel's
        plane: the levels L and L + 1 around lod = log2(|m|²/(f·w²·s)/τ) (the footprint, module
        docstring), each with one ``cv2.remap``."""
        b, lut, lt = self._b, self._lut, self._level_tables
        lod, frac, scale, tmp = b["lod"], b["frac"], b["scale"], b["lvl"]
        cv2.log(w, dst=lod)
        cv2.addWeighted(lod, -2.0 * _INV_LN2, lut[_LOG_DIST], -_INV_LN2, 0.0, dst=lod)
        lod += self._lod_base  # log2(|m|²/(f·τ))
        np.clip(lod, 0.0, LEVELS - 1.0, out=lod)
        np.floor(lod, out=frac)
        np.minimum(frac, LEVELS - 2.0, out=frac)
        np.copyto(self._level, frac, casting="unsafe")
        np.subtract(lod, frac, out=frac)  # the upper level's weight
        cv2.LUT(self._level, lt[_SCALE : _SCALE + 1], dst=scale)
        mx, my = b["mx"], b["my"]
        # level-L texel centres: c_L = (c_0 + ½)/2^L − ½, + 1 for the wrapped border; the
        # rows of plane j at level L start at j·(P_L + 2) = j·(P·2^−L + 2)
        np.add(cu, 0.5, out=mx)
        mx *= scale
        mx += cv2.LUT(self._level, lt[_COLUMN : _COLUMN + 1], dst=tmp)
        np.add(cv, lut[_ROW_SCALED], out=my)  # + j·P + ½
        my *= scale
        my += lut[_ROW]  # + 2j + ½
        lower = cv2.remap(self.atlas.image, mx, my, cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
        # level L + 1 from level L's coordinates: x' = x/2 + Δcolumn, y' = y/2 + ¼ + j
        mx *= 0.5
        mx += cv2.LUT(self._level, lt[_COLUMN_UP : _COLUMN_UP + 1], dst=tmp)
        my *= 0.5
        my += lut[_ROW_UP]
        upper = cast(F32, cv2.remap(self.atlas.image, mx, my, cv2.INTER_LINEAR,
                                    borderMode=cv2.BORDER_REPLICATE))  # fmt: skip
        upper -= lower
        upper *= frac
        upper += lower
        return upper

    # --- the pair --------------------------------------------------------------------------

    def to_pixels(self, radiance: F32, seq: int, eye: int) -> U8:
        """Radiance → 8-bit pixels: vignetting, exposure, read noise, rounding, clipping. An
        RGB image comes out in OpenCV's B, G, R order."""
        color = radiance.ndim == 3
        work = self._dn.get(radiance.shape)
        if work is None:
            work = self._dn[radiance.shape] = (np.empty_like(radiance), np.empty_like(radiance))
        dn, noise = work
        np.multiply(radiance, self._gain[..., None] if color else self._gain, out=dn)
        sigma = self.profile.noise_sigma_dn
        if sigma > 0:
            noise_rng(self.seed, seq, eye).standard_normal(dn.shape, dtype=np.float32, out=noise)
            noise *= np.float32(sigma)
            dn += noise
        np.maximum(dn, 0.0, out=dn)  # np.clip's own wrappers cost more than its pass
        np.minimum(dn, 255.0, out=dn)
        dn += 0.5
        out = np.empty(dn.shape, dtype=np.uint8)  # a new array: a Frame keeps it
        np.copyto(out, dn[..., ::-1] if color else dn, casting="unsafe")
        return out

    def render_pair(self, eta: ArrayLike, seq: int) -> tuple[U8, U8]:
        """Both eyes at pose ``eta`` (the same instant), frame ``seq``'s noise."""
        left, right = (
            self.to_pixels(self.radiance(eta, eye), seq, i) for i, eye in enumerate(EYES)
        )
        return left, right
