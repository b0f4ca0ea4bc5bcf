"""A CAN bus with time: frames take their bit time on the wire, and the bus can be faulty.

Wraps any :class:`~hilbridge.transports.can.CanTransport`. Frames the emulator sends occupy the
bus one after the other for their exact bit count at the bus's bit rate, stuffing included
(:func:`hilbridge.transports.bus_model.can_frame_time_ns`, ISO 11898-1), and leave when their
last bit has; the bridge profile's ``[can.faults]`` adds latency and jitter and drops frames
(seeded: :class:`~hilbridge.transports.bus_model.FaultModel`), in both directions. Order is
kept: a frame never overtakes the one before it. Every injected fault is handed to
``on_fault`` (the device logs it to /events). A frame read from the client has already crossed
the bus by the time a tick sees it, so only faults delay it.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any

import can

from hilbridge.protocols.errors import Rejected
from hilbridge.transports.bus_model import FaultDecision, FaultModel, can_frame_time_ns
from hilbridge.transports.can import CanTransport

FaultHook = Callable[[str, FaultDecision, can.Message], None]

#: frame times remembered (a steady status repeats its bytes), forgotten all at once when full
_FRAME_NS_MAX = 1024


class TimedCanTransport:
    def __init__(
        self,
        inner: CanTransport,
        tx_faults: FaultModel | None = None,
        rx_faults: FaultModel | None = None,
    ) -> None:
        self.inner = inner
        self.spec = inner.spec
        self.bitrate = inner.bitrate
        self.tx_faults, self.rx_faults = tx_faults, rx_faults
        self._tx: deque[tuple[int, can.Message]] = deque()  # (deliver at, frame)
        self._rx: deque[tuple[int, can.Message]] = deque()
        self._bus_free_ns = 0
        self._last_tx_ns = 0
        self._last_rx_ns = 0
        self.on_fault: FaultHook | None = None
        self.dropped = 0
        #: (id, data, extended, remote, dlc) → the frame's time on the bus (ns), remembered
        self._frame_ns: dict[tuple[int, bytes, bool, bool, int], int] = {}
        #: the bus's own idle_input, looked up once (idle_input runs every tick)
        self._inner_idle = getattr(inner, "idle_input", None)

    @property
    def on_raw(self) -> Any:
        """The slcan adapter's raw-byte hook (set on the adapter, not on this wrapper)."""
        return self.inner.on_raw

    @on_raw.setter
    def on_raw(self, hook: Any) -> None:
        self.inner.on_raw = hook

    @property
    def errors(self) -> list[Rejected]:
        return self.inner.errors

    @property
    def notes(self) -> list[str]:
        return self.inner.notes

    @property
    def is_open(self) -> bool:
        return self.inner.is_open

    def has_client(self) -> bool:
        return self.inner.has_client()

    def swap_faults(self, model: FaultModel | None) -> FaultModel | None:
        """Put ``model`` on the frames the emulator sends (a scenario's bus fault); returns
        the model it replaces, to put back when the fault ends."""
        old, self.tx_faults = self.tx_faults, model
        return old

    def _fault(
        self, direction: str, model: FaultModel | None, t_ns: int, msg: can.Message
    ) -> int | None:
        if model is None:
            return 0
        d = model.decide(t_ns)
        if d.is_fault and self.on_fault is not None:
            self.on_fault(direction, d, msg)
        if d.dropped:
            self.dropped += 1
            return None
        return d.delay_ns

    def send(self, msg: can.Message, t_ns: int) -> bool:
        """Queue a frame: it starts when the bus is free and leaves after its bit time. False,
        as from the bus itself, when the other end cannot take frames (an slcan client whose
        channel is closed)."""
        if not self.inner.is_open:
            self.inner.send(msg, t_ns)  # the adapter counts what it could not deliver
            return False
        start = max(t_ns, self._bus_free_ns)
        data = bytes(msg.data)
        key = (msg.arbitration_id, data, msg.is_extended_id, msg.is_remote_frame, msg.dlc)
        bit_time = self._frame_ns.get(key)
        if bit_time is None:  # a frame not seen before (a status that changed): counted
            bit_time = can_frame_time_ns(
                self.bitrate, key[0], key[1], extended=key[2], remote=key[3], dlc=key[4]
            )
            if len(self._frame_ns) >= _FRAME_NS_MAX:
                self._frame_ns.clear()
            self._frame_ns[key] = bit_time
        done = start + bit_time
        self._bus_free_ns = done
        delay = self._fault("tx", self.tx_faults, t_ns, msg)
        if delay is None:
            return True  # sent onto a lossy bus: lost there, not refused here
        deliver = max(done + delay, self._last_tx_ns)
        self._last_tx_ns = deliver
        self._tx.append((deliver, msg))
        return True

    def idle_input(self) -> bool:
        """Whether :meth:`poll` would return nothing and change nothing now (False if the
        bus below cannot tell)."""
        if self._rx:
            return False
        idle = self._inner_idle
        return idle is not None and bool(idle())

    def poll(self, t_ns: int, max_frames: int = 256) -> list[can.Message]:
        for msg in self.inner.poll(t_ns, max_frames):
            delay = self._fault("rx", self.rx_faults, t_ns, msg)
            if delay is None:
                continue
            deliver = max(t_ns + delay, self._last_rx_ns)
            self._last_rx_ns = deliver
            self._rx.append((deliver, msg))
        out = []
        while self._rx and self._rx[0][0] <= t_ns:
            out.append(self._rx.popleft()[1])
        return out

    def service(self, t_ns: int) -> None:
        while self._tx and self._tx[0][0] <= t_ns:
            self.inner.send(self._tx.popleft()[1], t_ns)
        self.inner.service(t_ns)

    def endpoint(self) -> dict[str, Any]:
        return dict(self.inner.endpoint())

    def counters(self) -> dict[str, int]:
        return {
            **self.inner.counters(),
            "dropped_by_fault_model": self.dropped,
            "queued_tx": len(self._tx),
        }

    def close(self) -> None:
        self.inner.close()
