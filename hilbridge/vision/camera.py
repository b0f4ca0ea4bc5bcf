"""The stereo rig: pinhole intrinsics, baseline, mounting on the vehicle, projection, and the
calibration in OpenCV's conventions. Pure: no I/O.

**Frames.** Each eye has an *optical* frame in OpenCV's convention (x to the image's right,
y to its bottom, z along the optical axis; Hartley & Zisserman 2004, §6.1). The rig's *mount*
frame follows the body's convention (x along the optical axis, y to the image's right, z to its
bottom), so a mount of [0, 0, 0] looks straight ahead with the image upright; the profile's
``orientation_deg`` turns the mount in the body (zyx Euler angles, Fossen 2011 eq. 2.18) and
``position_m`` is the midpoint of the two optical centres in body axes. The left eye sits at
−B/2 and the right at +B/2 along the optical x axis: a rectified pair (parallel optical axes,
identical intrinsics, rows aligned), so a point at depth Z appears in the right image
d = f·B/Z pixels left of where the left image shows it.

**Pinhole.** A point X_o in an eye's optical frame projects to u = f_x·X/Z + c_x,
v = f_y·Y/Z + c_y (pixel centres at integer coordinates, OpenCV's convention), with
f_x = f_y = (w/2)/tan(HFOV/2) and the principal point at the image centre, ((w−1)/2, (h−1)/2).
The intrinsics are those of the sensor binned: f and the image size divide by the binning.
No distortion: the images are rectified as a calibrated pair's would be after
``cv2.stereoRectify`` (D = 0, R = I).
"""

from __future__ import annotations

import math
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hilbridge.model.frames import rotation_zyx
from hilbridge.profiles.sensors import StereoCameraProfile

Array = NDArray[np.float64]

#: the eyes, in the order every pair is given
EYES: Final = ("left", "right")
#: the optical frames' ids (foxglove.CompressedImage / CameraCalibration frame_id)
FRAME_IDS: Final = {"left": "stereo_left", "right": "stereo_right"}
#: columns: the optical frame's x, y, z axes in mount axes (x forward, y right, z down)
OPTICAL_IN_MOUNT: Final = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


class Intrinsics:
    """Pinhole intrinsics of one eye (both eyes share them: the pair is rectified)."""

    __slots__ = ("cx", "cy", "fx", "fy", "height", "width")

    def __init__(self, width: int, height: int, fx: float, fy: float, cx: float, cy: float) -> None:
        self.width, self.height = width, height
        self.fx, self.fy, self.cx, self.cy = fx, fy, cx, cy

    @classmethod
    def of(cls, profile: StereoCameraProfile) -> Intrinsics:
        w, h = profile.image_size_px
        f = (w / 2.0) / math.tan(math.radians(profile.horizontal_fov_deg) / 2.0)
        return cls(w, h, f, f, (w - 1) / 2.0, (h - 1) / 2.0)

    @property
    def vertical_fov_deg(self) -> float:
        return math.degrees(2.0 * math.atan((self.height / 2.0) / self.fy))

    def matrix(self) -> list[list[float]]:
        """K, OpenCV's camera matrix."""
        return [[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]]


class StereoRig:
    """The pair's geometry on the vehicle (see the module docstring)."""

    def __init__(self, profile: StereoCameraProfile) -> None:
        self.profile = profile
        self.intrinsics = Intrinsics.of(profile)
        self.baseline_m = profile.baseline_m
        phi, theta, psi = (math.radians(a) for a in profile.orientation_deg)
        #: optical → body rotation (the same for both eyes)
        self.r_body_optical: Array = rotation_zyx(phi, theta, psi) @ OPTICAL_IN_MOUNT
        self.position_m: Array = np.asarray(profile.position_m, dtype=float)
        half = self.baseline_m / 2.0
        #: each eye's optical centre in body axes
        self.eye_body_m: dict[str, Array] = {
            eye: self.position_m + self.r_body_optical @ np.array([sign * half, 0.0, 0.0])
            for eye, sign in (("left", -1.0), ("right", 1.0))
        }

    def eye_pose(self, eta: ArrayLike, eye: str) -> tuple[Array, Array]:
        """(R_wo, o): the eye's optical → NED rotation and its optical centre in NED (m)."""
        e = np.asarray(eta, dtype=float)
        r_wb = rotation_zyx(e[3], e[4], e[5])
        return r_wb @ self.r_body_optical, e[:3] + r_wb @ self.eye_body_m[eye]

    def eyes_pose(self, eta: ArrayLike) -> tuple[Array, tuple[Array, Array]]:
        """R_wo (the same for both eyes: the pair is rectified) and the left and the right
        eye's optical centres in NED (m), as :meth:`eye_pose` gives them."""
        e = np.asarray(eta, dtype=float)
        r_wb = rotation_zyx(e[3], e[4], e[5])
        p = e[:3]
        return r_wb @ self.r_body_optical, (
            p + r_wb @ self.eye_body_m["left"],
            p + r_wb @ self.eye_body_m["right"],
        )

    def project(self, eta: ArrayLike, eye: str, points_ned: ArrayLike) -> tuple[Array, Array]:
        """Pixel coordinates (N, 2) of NED points seen by ``eye`` at pose ``eta``, and their
        depths Z along the optical axis (N,); a point behind the eye has Z ≤ 0."""
        r_wo, o = self.eye_pose(eta, eye)
        p = (np.atleast_2d(np.asarray(points_ned, dtype=float)) - o) @ r_wo  # rows: R_woᵀ(p−o)
        k = self.intrinsics
        z = p[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.column_stack((k.fx * p[:, 0] / z + k.cx, k.fy * p[:, 1] / z + k.cy))
        return uv, z

    def disparity_px(self, depth_m: float) -> float:
        """d = f·B/Z: the disparity of a point at depth ``depth_m``."""
        return self.intrinsics.fx * self.baseline_m / depth_m

    def calibration(self) -> dict[str, Any]:
        """The pair's calibration as OpenCV (``cv2.stereoRectify``) and ROS ``CameraInfo``
        state it: per eye K, D (plumb_bob, zero), R (the rectifying rotation: identity) and P
        (the projection in the rectified left frame: P_right has −f·B in its last column);
        for the pair the right eye's pose in the left's (R = I, T = [−B, 0, 0]: OpenCV's
        ``stereoCalibrate`` X_right = R·X_left + T) and Q (``cv2.reprojectImageTo3D``)."""
        k = self.intrinsics
        f, b = k.fx, self.baseline_m
        identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]

        def eye(tx: float, frame_id: str) -> dict[str, Any]:
            return {
                "frame_id": frame_id,
                "width": k.width,
                "height": k.height,
                "distortion_model": "plumb_bob",
                "K": k.matrix(),
                "D": [0.0, 0.0, 0.0, 0.0, 0.0],
                "R": identity,
                "P": [[f, 0.0, k.cx, tx], [0.0, k.fy, k.cy, 0.0], [0.0, 0.0, 1.0, 0.0]],
            }

        p = self.profile
        return {
            "image_size": [k.width, k.height],
            "baseline_m": b,
            "horizontal_fov_deg": p.horizontal_fov_deg,
            "vertical_fov_deg": k.vertical_fov_deg,
            "left": eye(0.0, FRAME_IDS["left"]),
            "right": eye(-f * b, FRAME_IDS["right"]),
            "R": identity,
            "T": [-b, 0.0, 0.0],
            "Q": [
                [1.0, 0.0, 0.0, -k.cx],
                [0.0, 1.0, 0.0, -k.cy],
                [0.0, 0.0, 0.0, f],
                [0.0, 0.0, 1.0 / b, 0.0],
            ],
            "pair": {"layout": "left|right", "width": 2 * k.width, "height": k.height},
            "mount": {
                "frame": "body: x forward, y starboard, z down (m, deg)",
                "position_m": list(p.position_m),
                "orientation_deg": list(p.orientation_deg),
                "left_eye_m": self.eye_body_m["left"].tolist(),
                "right_eye_m": self.eye_body_m["right"].tolist(),
            },
            "rate_hz": p.rate_hz,
            "color": p.color,
        }
