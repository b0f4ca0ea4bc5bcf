"""A modem pair (paper Table I): the vehicle's modem on a pty, the topside's on a pty or UDP,
and between them the link model of :mod:`hilbridge.links`.

The modems are transparent: whatever bytes the onboard software writes to
``<run dir>/<name>`` come out of the topside endpoint, and the other way round, cut into
packets, delayed and lost under the link's rules (docs/protocols.md, Modems). A team can run
MAVLink or any protocol of its own over it.

Per tick: ``poll`` reads both endpoints (the vehicle's pty only while the bytes already read
have arrived on the modeled line, so a host writing faster than the baud is held back by the
pty, as by a UART) → ``service`` closes packets, starts transmissions, delivers, and lets each
pty's output leave at its baud. Idle, a tick costs a few attribute tests and one empty
``service`` per pty; the path (antenna height, transducer depth and range) is evaluated for
each transmission and every 100 ms for the ``/modem/<name>/link`` log.
"""

from __future__ import annotations

import ipaddress
from collections.abc import Iterable
from typing import Any

from hilbridge.devices.base import Device, DeviceContext, FaultLine, Suspendable
from hilbridge.devices.endpoints import ModemEndpoint, PtyTopside, UdpTopside
from hilbridge.links.channel import TO_TOPSIDE, TO_VEHICLE, Link, LinkParams, Transfer
from hilbridge.links.medium import Medium, acoustic_medium, rf_medium
from hilbridge.links.packetiser import StreamPacketiser, split_datagram
from hilbridge.log.bus_schemas import SERIAL_BYTES_SCHEMA_NAME
from hilbridge.log.modem_schemas import MODEM_LINK_SCHEMA_NAME, MODEM_PACKET_SCHEMA_NAME
from hilbridge.log.schemas import LogLevel
from hilbridge.log.topics import link_topic, packets_topic, serial_topic, topside_topic
from hilbridge.profiles.bridge import Modem
from hilbridge.seeding import stream
from hilbridge.sensors.mounting import point_depth, point_ned
from hilbridge.transports.pty import BITS_PER_BYTE, PtyPort
from hilbridge.transports.udp import UdpPort
from hilbridge.units import NS_PER_S

#: how often the path is checked for the link log when no packet is on its way
LINK_CHECK_NS = 100_000_000


def link_params(profile: Modem) -> LinkParams:
    """The link model's parameters from a ``[modems.<name>]`` section (seconds → ns)."""
    return LinkParams(
        bit_rate_bps=profile.bit_rate_bps,
        overhead_bytes=profile.overhead_bytes,
        preamble_ns=round(profile.preamble_s * NS_PER_S),
        latency_ns=round(profile.latency_s * NS_PER_S),
        loss_probability=profile.loss_probability,
        loss_probability_per_m=profile.loss_probability_per_m,
        propagation_speed_m_s=profile.sound_speed_m_s if profile.kind == "acoustic" else 0.0,
        half_duplex=profile.half_duplex,
        max_queue_packets=profile.max_queue_packets,
    )


def gap_ns(profile: Modem, baud: int) -> int:
    """The idle gap that ends a packet, at a line's baud (character = 10 bits at 8N1)."""
    return round(profile.idle_gap_chars * BITS_PER_BYTE * NS_PER_S / baud)


class ModemDevice(Device):
    def __init__(
        self,
        name: str,
        ctx: DeviceContext,
        profile: Modem,
        port: PtyPort,
        topside: PtyPort | UdpPort,
    ) -> None:
        super().__init__(name, ctx)
        self.profile = profile
        #: the vehicle side (named ``port``: a scenario's bus faults act on it)
        self.port = self.own(port)
        self.topside = self.own(topside)
        #: the topside when it is a pty (its paced output to service), else None
        self._top_pty = topside if isinstance(topside, PtyPort) else None
        self.link = Link(link_params(profile), stream(ctx.seed, f"modem.{name}"))
        cap = profile.max_packet_bytes
        self._from_vehicle = StreamPacketiser(port.byte_ns, cap, gap_ns(profile, port.baud))
        self._from_topside: StreamPacketiser | None = None
        if isinstance(topside, PtyPort):
            self._from_topside = StreamPacketiser(
                topside.byte_ns, cap, gap_ns(profile, topside.baud)
            )
        rec = ctx.recorder
        self._rx = rec.channel(serial_topic(name, "rx"), SERIAL_BYTES_SCHEMA_NAME)
        self._tx = rec.channel(serial_topic(name, "tx"), SERIAL_BYTES_SCHEMA_NAME)
        self._top_rx = rec.channel(topside_topic(name, "rx"), SERIAL_BYTES_SCHEMA_NAME)
        self._top_tx = rec.channel(topside_topic(name, "tx"), SERIAL_BYTES_SCHEMA_NAME)
        self._packets = rec.channel(packets_topic(name), MODEM_PACKET_SCHEMA_NAME)
        self._link_ch = rec.channel(link_topic(name), MODEM_LINK_SCHEMA_NAME)
        self._tick_ns = 0
        self._medium_t = -1
        self._medium: Medium = Medium(True)
        self._up: bool | None = None
        self._next_check_ns = 0
        #: a packet on its way either way (a packetiser or the link not idle): emit's work;
        #: False, and the usual tick's service tests one attribute, not three properties.
        #: Only receive (bytes fed, datagrams offered) and emit change what it sums up, and
        #: each sets it again at its end
        self._busy = False
        port.on_fault = lambda d, data: self.injected_fault(
            d.t_ns, f"{d.message()} ({len(data)} bytes)"
        )

    # --- the Device hooks ------------------------------------------------------------------

    def receive(self, t_ns: int) -> Iterable[Any]:
        """Bytes in, each side into its packetiser (a modem decodes nothing: it carries)."""
        if self._from_vehicle.backlog < self.port.max_bytes_per_read:
            data = self.port.read(t_ns)
            if data:
                self.log_bytes(self._rx, t_ns, data)
                self._from_vehicle.feed(data, t_ns)
        top = self.topside
        if isinstance(top, PtyPort):
            assert self._from_topside is not None
            if self._from_topside.backlog < top.max_bytes_per_read:
                data = top.read(t_ns)
                if data:
                    self.log_bytes(self._top_rx, t_ns, data)
                    self._from_topside.feed(data, t_ns)
            self._busy = self._underway()
            return ()
        for datagram, _sender in top.read():
            self.log_bytes(self._top_rx, t_ns, datagram)
            for chunk in split_datagram(datagram, self.profile.max_packet_bytes, t_ns):
                self._offer(TO_VEHICLE, chunk.payload, chunk.ready_ns)
        self._busy = self._underway()
        return ()

    def _underway(self) -> bool:
        """Whether a packet is on its way: bytes in a packetiser, or the link not idle."""
        from_topside = self._from_topside
        return (
            not self._from_vehicle.idle
            or not self.link.idle
            or (from_topside is not None and not from_topside.idle)
        )

    def service(self, t_ns: int) -> None:
        # Device.service: emit, then both ends' paced output, each end's service called only
        # when it has bytes or answers queued (a pty), and a UDP topside's not at all
        # (datagrams leave at once: its service moves nothing); two calls fewer every tick
        if self.closed:
            return
        # emit's work only when it has some (most ticks, no packet on its way either way and
        # no path check due: _busy, what emit and receive last found, not its three tests)
        if self._busy or t_ns >= self._next_check_ns:
            self.emit(t_ns)
        port = self.port
        if port.tx_queue or port.reply_queue:
            port.service(t_ns)
        top = self._top_pty
        if top is not None and (top.tx_queue or top.reply_queue):
            top.service(t_ns)

    def emit(self, t_ns: int) -> None:
        from_vehicle, from_topside = self._from_vehicle, self._from_topside
        if not from_vehicle.idle:
            for chunk in from_vehicle.packets(t_ns):
                self._offer(TO_TOPSIDE, chunk.payload, chunk.ready_ns)
        if from_topside is not None and not from_topside.idle:
            for chunk in from_topside.packets(t_ns):
                self._offer(TO_VEHICLE, chunk.payload, chunk.ready_ns)
        self._tick_ns = t_ns
        if not self.link.idle:
            for transfer in self.link.advance(t_ns, self._path):
                self._settled(transfer)
        if t_ns >= self._next_check_ns:
            self._next_check_ns = t_ns + LINK_CHECK_NS
            self._path("", t_ns)
        self._busy = self._underway()

    def input_fds(self) -> tuple[int, ...] | None:
        """Both ends (a pty and a pty or UDP socket), when the poller serves them."""
        port, top = self.port, self.topside
        if port.poller is None or top.poller is None:
            return None
        return port.fileno(), top.fileno()

    def fault_line(self) -> FaultLine | None:
        return self.port

    def port_line(self) -> Suspendable | None:
        return self.port

    def endpoint(self) -> ModemEndpoint:
        p = self.profile
        top = self.topside
        topside: UdpTopside | PtyTopside
        if isinstance(top, PtyPort):
            topside = PtyTopside(top.path, top.baud)
        else:
            exposed = ""
            if not ipaddress.ip_address(top.host).is_loopback:  # the profile named that address
                where = "every network interface" if top.host == "0.0.0.0" else top.host
                exposed = (
                    f"bound to {top.host}:{top.port}: reachable from other machines on {where}"
                )
            peer = top.peer if top.fixed_peer else None
            topside = UdpTopside(
                top.host,
                top.port,
                # what a pymavlink client of the topside passes to mavlink_connection
                f"udpout:{'127.0.0.1' if top.host == '0.0.0.0' else top.host}:{top.port}",
                "" if peer is None else f"{peer[0]}:{peer[1]}",
                exposed,
            )
        return ModemEndpoint(
            p.kind,
            self.port.path,
            self.port.baud,
            topside,
            p.bit_rate_bps,
            p.max_packet_bytes,
            p.half_duplex,
        )

    def counters(self) -> dict[str, int]:
        out = {
            **self.counts,
            "bytes_out": self.port.bytes_out,
            "dropped_no_client": self.port.dropped_no_client,
            "dropped_overflow": self.port.dropped_overflow,
            "dropped_late": self.port.dropped_late,
            "client_connects": self.port.connects,
        }
        top = self.topside
        if isinstance(top, PtyPort):
            out["topside_bytes_out"] = top.bytes_out
            out["topside_dropped_no_client"] = top.dropped_no_client
            out["topside_dropped_late"] = top.dropped_late
        else:
            out["topside_bytes_out"] = top.bytes_out
            out["topside_dropped_no_peer"] = top.dropped_no_peer
            out["topside_read_errors"] = top.read_errors
        return out

    # --- the link ----------------------------------------------------------------------------

    def _offer(self, direction: str, payload: bytes, ready_ns: int) -> None:
        self.count(f"packets_{direction}")
        refused = self.link.offer(direction, payload, ready_ns)
        if refused is not None:
            self._settled(refused)

    def _path(self, direction: str, start_ns: int) -> Medium:
        """The path for a transmission starting at ``start_ns`` (at most a tick ago): the
        same both ways, evaluated once per tick from the tick's truth; logs it going up or
        down."""
        del direction, start_ns
        t_ns = self._tick_ns
        if t_ns != self._medium_t:
            p, truth = self.profile, self.ctx.truth()
            if p.kind == "rf":
                m = rf_medium(point_depth(truth.eta, p.position_m), p.surface_clearance_m)
            else:
                m = acoustic_medium(
                    point_ned(truth, p.position_m),
                    p.topside_position_ned_m,
                    p.surface_clearance_m,
                    p.max_range_m,
                )
            self._medium_t, self._medium = t_ns, m
            if m.up != self._up:
                self._up = m.up
                self._log_path(t_ns, m)
        return self._medium

    def _log_path(self, t_ns: int, m: Medium) -> None:
        wall = self.ctx.wall_ns()
        msg = {
            "t": t_ns / NS_PER_S,
            "up": m.up,
            "reason": m.reason,
            "detail": m.detail,
            "range_m": m.range_m,
        }
        self.ctx.recorder.write(self._link_ch, t_ns, msg, wall)
        state = "up" if m.up else f"down: {m.reason} ({m.detail})"
        self.ctx.recorder.event(
            t_ns, LogLevel.INFO, f"{self.name}: link {state}", name=self.name, publish_time_ns=wall
        )

    def _settled(self, tr: Transfer) -> None:
        pk = tr.packet
        t = tr.decided_ns
        self.ctx.recorder.write(
            self._packets,
            t,
            {
                "t": t / NS_PER_S,
                "kind": self.profile.kind,
                "direction": pk.direction,
                "seq": pk.seq,
                "n": len(pk.payload),
                "data": pk.payload.hex(),
                "outcome": "delivered" if tr.delivered else "lost",
                "reason": tr.reason,
                "detail": tr.detail,
                "ready_ns": pk.ready_ns,
                "start_ns": tr.start_ns,
                "air_ns": tr.air_ns,
                "propagation_ns": tr.propagation_ns,
                "delivery_ns": tr.delivery_ns,
                "latency_ns": tr.latency_ns,
                "range_m": tr.range_m,
            },
            self.ctx.wall_ns(),
        )
        if not tr.delivered:
            self.count(f"lost_{tr.reason}")
            return
        self.count("packets_delivered")
        self.worked()
        if pk.direction == TO_VEHICLE:
            wire = self.port.write(pk.payload, tr.delivery_ns)
            self.log_bytes(self._tx, tr.delivery_ns, pk.payload, wire)
            return
        top = self.topside
        if isinstance(top, PtyPort):
            wire = top.write(pk.payload, tr.delivery_ns)
        else:
            wire = (tr.delivery_ns, tr.delivery_ns) if top.send(pk.payload) else None
        self.log_bytes(self._top_tx, tr.delivery_ns, pk.payload, wire)
