"""ArduPilot SITL's "JSON" physics link: the servo packet in, the state line out.

Layouts from ArduPilot ``libraries/SITL/examples/JSON/readme.md`` and ``SIM_JSON.{h,cpp}``
(facts collected in ``../shared/reference/autopilots.md``); docs/protocols.md quotes them.

**Servo packet** (SITL → physics, one UDP datagram, little-endian, packed)::

    uint16 magic        18458 (16 channels) or 29569 (32 channels, SERVO_32_ENABLE = 1)
    uint16 frame_rate   Hz: SITL's SIM_RATE_HZ, the step the physics should take
    uint32 frame_count  +1 per frame; the same again when SITL resends; restarts with SITL
    uint16 pwm[16|32]   servo pulses (µs), 0 for a channel with no output

40 bytes with 16 channels, 72 with 32. Anything else decodes to a :class:`Rejected` (never
an exception): a datagram of another length (``bad_framing``), a magic that is neither or does
not match the length, or a frame rate of 0 (``bad_value``).

**State line** (physics → SITL, the reply datagram): one JSON object that begins and ends with
``\\n``. SITL's parser is not a JSON parser: it finds each ``key":`` by string search and reads
vectors with ``sscanf("[%f, %f, %f]")``, so the object must be compact (no space after a colon,
which Python's default ``json.dumps`` puts there and SITL rejects). :func:`encode_state` writes
the line by hand, field order fixed::

    \\n{"timestamp":T,"imu":{"gyro":[p,q,r],"accel_body":[ax,ay,az]},"position":[n,e,d],
       "velocity":[vn,ve,vd],"quaternion":[w,x,y,z]}\\n           (+ ,"rng_1":R before the })

``timestamp`` is physics time (s) written exactly from integer nanoseconds; gyro (rad/s) and
accel_body (m/s², specific force: [0, 0, −g] at rest and level) are in body axes (x forward, y
right, z down); position (m) and velocity (m/s) in NED from the home point; the quaternion is
ArduPilot's ``Quaternion(q1, q2, q3, q4)`` with q1 the scalar part (w first), rotating body into
NED (SITL builds its DCM from it; the identity is [1, 0, 0, 0]). ``rng_1`` is the first range
finder (m), left out when there is no reading. Numbers: ``%.9g`` (a float32 to the last bit).

**Frame time**: the plant steps 10⁹/frame_rate ns per frame. SITL's default 1200 Hz is not a
whole number of nanoseconds (833 333.3̅ ns): :class:`FrameClock` carries the remainder, so that
model time after k frames is exactly ⌊k·10⁹/rate⌋ ns (1200 frames at 1200 Hz are 1 s).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import NamedTuple

from hilbridge.model.frames import quaternion_from_euler, rotation_zyx_floats
from hilbridge.model.truth import Truth
from hilbridge.protocols.errors import ErrorKind, Rejected
from hilbridge.units import NS_PER_S

MAGIC_16 = 18458
MAGIC_32 = 29569
_HEADER = struct.Struct("<HHI")
#: packet length → (channels, the magic that length must carry)
_FORMS = {
    _HEADER.size + 2 * 16: (16, MAGIC_16),
    _HEADER.size + 2 * 32: (32, MAGIC_32),
}
_PWM = {n: struct.Struct(f"<{n}H") for n, _ in _FORMS.values()}
#: packet length → the whole packet's layout (header and pulses in one unpack)
_PACKET = {size: struct.Struct(f"<HHI{n}H") for size, (n, _) in _FORMS.items()}
#: the longest datagram kept in a Rejected (the longest valid packet)
MAX_PACKET = max(_FORMS)

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


class ServoPacket(NamedTuple):
    """One servo packet: the frame's rate and count and every channel's pulse (µs). (A named
    tuple: made once per frame, and a frozen dataclass costs a microsecond more to make.)"""

    magic: int
    frame_rate_hz: int
    frame_count: int
    pwm_us: tuple[int, ...]

    @property
    def channels(self) -> int:
        return len(self.pwm_us)


def encode_servo(frame_rate_hz: int, frame_count: int, pwm_us: Sequence[int]) -> bytes:
    """The packet SITL sends (16 or 32 channels by ``len(pwm_us)``), for tests and stand-ins."""
    n = len(pwm_us)
    magic = {16: MAGIC_16, 32: MAGIC_32}.get(n)
    if magic is None:
        raise ValueError(f"a servo packet has 16 or 32 channels, got {n}")
    return _HEADER.pack(magic, frame_rate_hz, frame_count) + _PWM[n].pack(*pwm_us)


def decode_servo(data: bytes) -> ServoPacket | Rejected:
    """One datagram → the packet, or what was wrong with it (never raises)."""
    form = _FORMS.get(len(data))
    if form is None:
        return Rejected(
            ErrorKind.BAD_FRAMING,
            f"servo packet of {len(data)} bytes: the 16-channel form has 40, the 32-channel 72",
            bytes(data[:MAX_PACKET]),
        )
    expected = form[1]
    fields = _PACKET[len(data)].unpack(data)
    magic, rate, count = fields[0], fields[1], fields[2]
    if magic != expected:
        known = {MAGIC_16: "16-channel", MAGIC_32: "32-channel"}.get(magic)
        why = f"the {known} magic in a {len(data)}-byte packet" if known else "an unknown magic"
        return Rejected(
            ErrorKind.BAD_VALUE, f"magic {magic} ({why}; expected {expected})", bytes(data)
        )
    if rate == 0:
        return Rejected(ErrorKind.BAD_VALUE, "frame_rate 0 Hz: no step to take", bytes(data))
    return ServoPacket(magic, rate, count, fields[3:])


class FrameKind(StrEnum):
    """How a packet's frame_count follows the previous one's."""

    #: the first packet of a run
    FIRST = "first"
    #: the next frame: step the plant
    NEXT = "next"
    #: the same count again: SITL resent it (no reply arrived): answer without stepping
    DUPLICATE = "duplicate"
    #: frames were lost in between: step once (SITL is blocked on each reply, so it is rare)
    GAP = "gap"
    #: the count went back: SITL restarted: restart the plant
    RESTART = "restart"


def frame_kind(previous: int | None, count: int) -> FrameKind:
    """Classify ``count`` after ``previous`` (None before the first packet)."""
    if previous is None:
        return FrameKind.FIRST
    if count == previous:
        return FrameKind.DUPLICATE
    if count == previous + 1:
        return FrameKind.NEXT
    return FrameKind.GAP if count > previous else FrameKind.RESTART


class FrameClock:
    """Model time advanced frame by frame, exact: after k frames at one rate it is
    ⌊k·10⁹/rate⌋ ns past the time the rate was set (the remainder carried, never rounded
    away). A change of rate starts counting again from the present time."""

    def __init__(self, start_ns: int = 0) -> None:
        self.t_ns = start_ns
        self._base_ns = start_ns
        self._frames = 0
        self._rate: int | None = None

    @property
    def rate_hz(self) -> int | None:
        return self._rate

    def advance(self, frame_rate_hz: int) -> int:
        """One frame at ``frame_rate_hz``: the step it takes (ns); ``t_ns`` moves on by it."""
        if frame_rate_hz <= 0:
            raise ValueError(f"frame rate must be > 0 Hz, got {frame_rate_hz}")
        if frame_rate_hz != self._rate:
            self._rate, self._base_ns, self._frames = frame_rate_hz, self.t_ns, 0
        self._frames += 1
        t = self._base_ns + self._frames * NS_PER_S // frame_rate_hz
        step, self.t_ns = t - self.t_ns, t
        return step


@dataclass(frozen=True, slots=True)
class SitlState:
    """What the state line carries, in SI and in its frames."""

    t_ns: int
    gyro_rad_s: Vec3
    accel_body_m_s2: Vec3
    position_ned_m: Vec3
    velocity_ned_m_s: Vec3
    #: body → NED, scalar first: [w, x, y, z]
    quaternion_wxyz: Quat
    #: range finder 1 (m); None: no reading, the key is left out
    rng_1_m: float | None = None


def _vec(values: Sequence[float], key: str) -> str:
    for v in values:
        if not math.isfinite(v):
            raise ValueError(f"state {key}: not finite: {list(values)}")
    return "[" + ",".join("%.9g" % v for v in values) + "]"


def timestamp_text(t_ns: int) -> str:
    """Seconds with nine decimals, exactly from integer nanoseconds (no float rounding)."""
    if t_ns < 0:
        raise ValueError(f"timestamp must be >= 0 ns, got {t_ns}")
    s, ns = divmod(t_ns, NS_PER_S)
    return f"{s}.{ns:09d}"


#: the state line up to the range finder: one %-format for the whole line (a format per value
#: and the joins cost more than the rest of a frame's answer)
_STATE_LINE = (
    '\n{"timestamp":%d.%09d,"imu":{"gyro":[%.9g,%.9g,%.9g],"accel_body":[%.9g,%.9g,%.9g]},'
    '"position":[%.9g,%.9g,%.9g],"velocity":[%.9g,%.9g,%.9g],"quaternion":[%.9g,%.9g,%.9g,%.9g]'
)
_FIELDS = (
    ("imu.gyro", 0, 3),
    ("imu.accel_body", 3, 6),
    ("position", 6, 9),
    ("velocity", 9, 12),
    ("quaternion", 12, 16),
)


def state_line(
    t_ns: int,
    gyro_rad_s: Sequence[float],
    accel_body_m_s2: Sequence[float],
    position_ned_m: Sequence[float],
    velocity_ned_m_s: Sequence[float],
    quaternion_wxyz: Sequence[float],
    rng_1_m: float | None = None,
) -> bytes:
    """The reply line, ``\\n{...}\\n``, of these fields (:class:`SitlState`'s). Raises
    ValueError for a non-finite value (a model bug: SITL would read garbage, or nothing)."""
    if t_ns < 0:
        raise ValueError(f"timestamp must be >= 0 ns, got {t_ns}")
    # the timestamp as :func:`timestamp_text` writes it: whole seconds, nine decimals
    values = (
        *divmod(t_ns, NS_PER_S),
        *gyro_rad_s,
        *accel_body_m_s2,
        *position_ned_m,
        *velocity_ned_m_s,
        *quaternion_wxyz,
    )
    if not math.isfinite(sum(values)):  # one test for all (a sum of finite ones may overflow)
        for key, a, b in _FIELDS:
            _vec(values[2 + a : 2 + b], key)
    line = _STATE_LINE % values
    if rng_1_m is not None:
        line += ',"rng_1":' + _vec((rng_1_m,), "rng_1")[1:-1]
    return (line + "}\n").encode("ascii")


def encode_state(state: SitlState) -> bytes:
    """The reply line of ``state`` (:func:`state_line`)."""
    return state_line(
        state.t_ns,
        state.gyro_rad_s,
        state.accel_body_m_s2,
        state.position_ned_m,
        state.velocity_ned_m_s,
        state.quaternion_wxyz,
        state.rng_1_m,
    )


def quaternion_wxyz(phi: float, theta: float, psi: float) -> Quat:
    """Body → NED quaternion of zyx Euler angles, scalar first (ArduPilot's q1..q4)."""
    x, y, z, w = quaternion_from_euler(phi, theta, psi)
    return (w, x, y, z)


def pose_ned(truth: Truth) -> tuple[Vec3, Vec3, Quat]:
    """Position (NED), velocity over ground in NED, v_n = R(Θ)·v_b (Fossen 2011, eq. 2.18),
    and the body → NED quaternion of the truth."""
    _, _, _, phi, theta, psi = truth.eta
    a, b, c = rotation_zyx_floats(phi, theta, psi)
    u, v, w = truth.nu[0], truth.nu[1], truth.nu[2]
    velocity = (
        a[0] * u + a[1] * v + a[2] * w,
        b[0] * u + b[1] * v + b[2] * w,
        c[0] * u + c[1] * v + c[2] * w,
    )
    eta = truth.eta
    return (eta[0], eta[1], eta[2]), velocity, quaternion_wxyz(phi, theta, psi)


def state_from_truth(
    truth: Truth,
    gyro_rad_s: Vec3,
    accel_body_m_s2: Vec3,
    rng_1_m: float | None = None,
) -> SitlState:
    """The state line's fields from the model's truth (position, velocity, attitude:
    :func:`pose_ned`) and the IMU's measurement."""
    position, velocity, quaternion = pose_ned(truth)
    return SitlState(
        truth.t_ns, gyro_rad_s, accel_body_m_s2, position, velocity, quaternion, rng_1_m
    )
