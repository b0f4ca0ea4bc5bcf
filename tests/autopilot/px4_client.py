"""PX4's side of the simulator_mavlink link, from the documented protocol only (PX4's
"Simulation" docs, "Simulator MAVLink API" and "Lockstep Simulation"; the MAVLink common
messages; ../shared/reference/autopilots.md): a TCP client on the simulator's port 4560 + N
that sends a HEARTBEAT, asks for HIL_STATE_QUATERNION every 5 ms, and answers each HIL_SENSOR
with HIL_ACTUATOR_CONTROLS stamped with that HIL_SENSOR's time (PX4's clock is the
simulator's). pymavlink's common dialect packs and parses, as it would for any MAVLink peer.

Also a command line (``python -m tests.autopilot.px4_client --port N --frames K``) that flies
K frames and prints a JSON summary, for the tests that run ``hilbridge run`` as a process.
"""

from __future__ import annotations

import argparse
import itertools
import json
import socket
import sys
import time
from collections import deque
from collections.abc import Sequence
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

#: HIL_ACTUATOR_CONTROLS.flags bit 0: PX4 runs in lockstep
LOCKSTEP = 1
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
#: PX4's simulator_mavlink as a MAVLink peer: its system and component ids
SYSTEM_ID, COMPONENT_ID = 1, 1


def controls16(values: Sequence[float] = ()) -> list[float]:
    """16 controls: ``values`` first, the rest 0."""
    return [float(v) for v in values] + [0.0] * (16 - len(values))


class _Socket:
    """The codec's file: each message written to the connection whole."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock

    def write(self, data: bytes) -> None:
        self.sock.sendall(data)


class Px4Client:
    """One connection to the simulator, as PX4 makes it."""

    def __init__(self, port: int, host: str = "127.0.0.1", timeout_s: float = 10.0) -> None:
        self.sock = socket.create_connection((host, port), timeout=timeout_s)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.timeout_s = timeout_s
        # MAVLink.send numbers each message (seq + 1 mod 256), as PX4 does: it writes here
        self.mav = mavlink.MAVLink(
            _Socket(self.sock), srcSystem=SYSTEM_ID, srcComponent=COMPONENT_ID
        )
        self.mav.robust_parsing = True
        self.inbox: deque[Any] = deque()
        #: every message received, in order
        self.received: list[Any] = []
        self.closed_by_peer = False

    # --- out ---------------------------------------------------------------------------------

    def send(self, msg: Any) -> None:
        self.mav.send(msg)

    def send_raw(self, data: bytes) -> None:
        self.sock.sendall(data)

    def heartbeat(self) -> None:
        self.send(
            mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 0, 3
            )
        )

    def set_state_interval(self, interval_us: float) -> None:
        """COMMAND_LONG SET_MESSAGE_INTERVAL for HIL_STATE_QUATERNION (PX4 asks for 5000 µs)."""
        self.send(
            mavlink.MAVLink_command_long_message(
                0,
                0,
                mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                0,
                mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION,
                interval_us,
                0,
                0,
                0,
                0,
                0,
            )
        )

    def controls(
        self,
        time_usec: int,
        values: Sequence[float] = (),
        *,
        armed: bool = True,
        lockstep: bool = True,
    ) -> None:
        self.send(
            mavlink.MAVLink_hil_actuator_controls_message(
                time_usec,
                controls16(values),
                ARMED if armed else 0,
                LOCKSTEP if lockstep else 0,
            )
        )

    # --- in ----------------------------------------------------------------------------------

    def _fill(self, timeout_s: float) -> bool:
        """Read what has come (at most ``timeout_s``); False if nothing did."""
        self.sock.settimeout(max(timeout_s, 1e-4))
        try:
            data = self.sock.recv(65536)
        except TimeoutError:
            return False
        if not data:
            self.closed_by_peer = True
            raise ConnectionError("the simulator closed the connection")
        for m in self.mav.parse_buffer(data) or []:
            assert m.get_type() != "BAD_DATA", f"the simulator sent bad MAVLink: {m}"
            self.inbox.append(m)
            self.received.append(m)
        return True

    def next(self, kind: str | None = None, timeout_s: float | None = None) -> Any | None:
        """The next message (of ``kind``: the others before it leave the inbox, but never a
        HIL_SENSOR, which PX4 must answer), or None if none came within ``timeout_s``."""
        end = time.monotonic() + (self.timeout_s if timeout_s is None else timeout_s)
        while True:
            for i, m in enumerate(self.inbox):
                if kind is None or m.get_type() == kind:
                    kept = [k for k in list(self.inbox)[:i] if k.get_type() == "HIL_SENSOR"]
                    for _ in range(i + 1):
                        self.inbox.popleft()
                    self.inbox.extendleft(reversed(kept))
                    return m
            remaining = end - time.monotonic()
            if remaining <= 0:
                return None
            self._fill(remaining)

    def sensor(self, timeout_s: float | None = None) -> Any:
        """The next HIL_SENSOR (an AssertionError if none comes)."""
        m = self.next("HIL_SENSOR", timeout_s)
        assert m is not None, "no HIL_SENSOR from the simulator"
        return m

    def silent(self, kind: str, wait_s: float) -> bool:
        """True if no message of ``kind`` comes within ``wait_s``."""
        return self.next(kind, wait_s) is None

    def frame(
        self, values: Sequence[float] = (), *, armed: bool = True, lockstep: bool = True
    ) -> Any:
        """PX4's lockstep cycle: the next HIL_SENSOR, answered with these controls at its time;
        returns that HIL_SENSOR."""
        s = self.sensor()
        self.controls(int(s.time_usec), values, armed=armed, lockstep=lockstep)
        return s

    def frames(self, n: int, values: Sequence[float] = (), **kw: bool) -> Any:
        s = None
        for _ in range(n):
            s = self.frame(values, **kw)
        return s

    def latest(self, kind: str) -> Any | None:
        """The last message of ``kind`` received so far."""
        return next((m for m in reversed(self.received) if m.get_type() == kind), None)

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> Px4Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def fly(port: int, frames: int, values: Sequence[float], skip: int = 0) -> dict[str, Any]:
    """Connect as PX4 does, fly ``frames`` lockstep frames, and say what came: the times, the
    message counts, and, over the frames after the first ``skip``, the wall time and the round
    trip (an answer sent → the next HIL_SENSOR received)."""
    with Px4Client(port, timeout_s=30.0) as px4:
        px4.heartbeat()
        px4.set_state_interval(5000)
        times, round_trips_ns = [], []
        start = sent = time.perf_counter_ns()
        for k in range(frames):
            s = px4.sensor()
            if k == skip:
                start = time.perf_counter_ns()
            elif k > skip:
                round_trips_ns.append(time.perf_counter_ns() - sent)
            times.append(int(s.time_usec))
            px4.controls(int(s.time_usec), values)
            sent = time.perf_counter_ns()
        wall_ns = sent - start
        state = px4.latest("HIL_STATE_QUATERNION")
        kinds: dict[str, int] = {}
        for m in px4.received:
            kinds[m.get_type()] = kinds.get(m.get_type(), 0) + 1
    round_trips_ns.sort()
    n = len(round_trips_ns)
    return {
        "first_usec": times[0],
        "last_usec": times[-1],
        "steps_usec": sorted({b - a for a, b in itertools.pairwise(times)}),
        "received": kinds,
        "state_alt_mm": None if state is None else int(state.alt),
        "wall_s": wall_ns / 1e9,
        "round_trip_p50_us": round_trips_ns[n // 2] / 1e3 if n else None,
        "round_trip_p99_us": round_trips_ns[min(n - 1, int(0.99 * n))] / 1e3 if n else None,
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--frames", type=int, default=250)
    parser.add_argument("--controls", type=float, nargs="*", default=[])
    parser.add_argument("--skip", type=int, default=0, help="frames of warm-up, not timed")
    args = parser.parse_args(argv)
    print(json.dumps(fly(args.port, args.frames, args.controls, args.skip)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
