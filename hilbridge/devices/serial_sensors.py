"""Sensors on serial lines: each a pty of its own, in the real device's format.

A :class:`SerialSensorDevice` turns each reading of its sensor into the device's sentence and
queues it on its pty, where it leaves at the device's baud rate; what the onboard side sends is
logged and, for devices that take commands (the compass), answered. Input a device does not
expect is counted and logged (a sensor with no command set answers nothing, as the real one).
Answers go through :meth:`PtyPort.reply`: into the gaps between sentences, never ahead of them,
and answers to bad input rate-limited (hilbridge.transports.pty).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from dataclasses import replace
from datetime import UTC, datetime, timedelta
from typing import Any, ClassVar

from hilbridge.devices.base import (
    Device,
    DeviceContext,
    FaultLine,
    Parser,
    Suspendable,
    UnexpectedInput,
)
from hilbridge.devices.endpoints import SerialEndpoint
from hilbridge.log.bus_schemas import SERIAL_BYTES_SCHEMA_NAME
from hilbridge.log.deferred import writer
from hilbridge.log.topics import serial_topic
from hilbridge.model.vehicle import Vehicle
from hilbridge.profiles.bridge import SerialDevice
from hilbridge.protocols import (
    adxl_counter,
    altimeter_sentences,
    compass_commands,
    compass_sentences,
    dvl_sentences,
    nmea_gps,
    pressure_sentences,
    sonar_sentences,
)
from hilbridge.protocols.errors import ErrorKind, Rejected
from hilbridge.scenarios.profile import FaultKind
from hilbridge.scenarios.timeline import FaultTimeline
from hilbridge.transports.pty import PtyPort
from hilbridge.units import NS_PER_S

Encoder = Callable[[Any, int], bytes]

_encode_capture = adxl_counter.encode_capture


class SerialSensorDevice(Device):
    """One sensor's readings as sentences on a pty."""

    def __init__(
        self,
        name: str,
        ctx: DeviceContext,
        port: PtyPort,
        encode: Encoder,
        *,
        sensor: str,
        fmt: str,
        decimation: int = 1,
    ) -> None:
        super().__init__(name, ctx)
        self.sensors = (sensor,)
        self.port = self.own(port)
        self.encode = encode
        self.format = fmt
        self.decimation = decimation
        self._n = 0
        rec = ctx.recorder
        self._rx = rec.channel(serial_topic(name, "rx"), SERIAL_BYTES_SCHEMA_NAME)
        self._tx = rec.channel(serial_topic(name, "tx"), SERIAL_BYTES_SCHEMA_NAME)
        self._write_bytes = writer(rec, "write_serial_bytes")  # what log_bytes calls
        self.latest: Any = None
        #: what decodes the client's input (a sensor without commands: nothing is expected)
        self.parser: Parser = UnexpectedInput()
        port.on_fault = lambda d, data: self.injected_fault(
            d.t_ns, f"{d.message()} ({len(data)} bytes)"
        )
        port.on_reply = self._replied

    # --- output ------------------------------------------------------------------------

    def on_reading(self, sensor: str, reading: Any, t_ns: int) -> None:
        self.latest = reading
        self._n += 1
        if (self._n - 1) % self.decimation == 0 and self.sending():
            try:
                data = self.encode(reading, t_ns)
            except ValueError as exc:  # a fault's value the wire format cannot carry
                self.bad_input(t_ns, "reading", f"not sent, cannot be encoded: {exc}")
                return
            self.send(data, t_ns)

    def sending(self) -> bool:
        """Whether readings go out unasked (a compass can be halted)."""
        return True

    def send(self, data: bytes, t_ns: int) -> None:
        # log_bytes and count written out: this runs for every sentence (the ADXL202's 1 kHz)
        ctx = self.ctx
        faults = ctx.faults
        if faults is not None and faults.active:
            data = _corrupt(faults, self.name, data)
        ctx.jobs.mask |= self.job_bit  # Device.worked, written in (every sentence)
        wire = self.port.write(data, t_ns)
        counts = self.counts
        if wire is None:  # why: the port's dropped_* counters
            counts["sentences_dropped"] = counts.get("sentences_dropped", 0) + 1
        self._write_bytes(self._tx, t_ns, data, wire, ctx.wall_ns())  # type: ignore[misc]
        counts["sentences_out"] = counts.get("sentences_out", 0) + 1

    def answer(self, data: bytes, t_ns: int, *, error: bool = False) -> None:
        """Answer the client's input; logged when it goes on the line (:meth:`_replied`)."""
        self.port.reply(data, t_ns, error=error)

    def _replied(self, data: bytes, t_ns: int, wire: tuple[int, int]) -> None:
        self.log_bytes(self._tx, t_ns, data, wire)
        self.count("replies_out")

    def service(self, t_ns: int) -> None:
        # its output is what on_reading queued on its one port (no emit of its own): most
        # ticks, nothing; else the port's service, without Device.service's loop around it
        port = self.port
        if (port.tx_queue or port.reply_queue) and not self.closed:  # most ticks: nothing queued
            port.service(t_ns)

    def service_gate(self) -> PtyPort:
        # service above moves only this port's queues: with both empty (six of the seven
        # serial sensors most ticks) the emulator need not call it
        return self.port

    # --- input -------------------------------------------------------------------------

    def poll(self, t_ns: int) -> None:
        if self.port.idle_input():  # most ticks: nothing came (one dict look-up, no read)
            if not self.closed:
                self.after_input(t_ns)
            return
        super().poll(t_ns)

    def receive(self, t_ns: int) -> Iterable[Any]:
        return self.read_line(self.port, self.parser, self._rx, t_ns)

    def input_fds(self) -> tuple[int, ...] | None:
        """The pty (its input, its client's coming and going), when the poller serves it."""
        port = self.port
        return (port.fileno(),) if port.poller is not None else None

    def rejected(self, item: Rejected, t_ns: int) -> None:
        if item.kind is ErrorKind.UNEXPECTED_INPUT:  # its detail says it all
            self.bad_input(t_ns, str(item.kind), item.detail)
        else:
            super().rejected(item, t_ns)

    def endpoint(self) -> SerialEndpoint:
        return SerialEndpoint(self.port.path, self.port.baud, self.format)

    def fault_line(self) -> FaultLine | None:
        return self.port

    def port_line(self) -> Suspendable | None:
        return self.port

    def counters(self) -> dict[str, int]:
        port = self.port.counters()
        del port["bytes_in"]  # counted by the device as it logs them
        return {**self.counts, **port}


class CompassDevice(SerialSensorDevice):
    """A PNI TCM2 (standard or NMEA output) or a Honeywell HMR3000, with its commands.

    TCM2: ``h`` halts the continuous output, ``go`` resumes it, ``s?`` answers one output word
    (then the ``:`` prompt), ``sdo=t|n`` switches standard / NMEA output, ``ec=e|d`` … enable
    fields. HMR3000: ``$TNHCQ,HDG|HDT|XDR`` and ``$PTNT,HPR`` answer that sentence once.
    """

    def __init__(
        self, name: str, ctx: DeviceContext, port: PtyPort, *, fmt: str, decimation: int = 1
    ) -> None:
        if fmt not in ("tcm2", "tcm2-nmea", "hmr3000"):
            raise ValueError(f"compass format must be tcm2, tcm2-nmea or hmr3000, got {fmt!r}")
        super().__init__(
            name, ctx, port, self._sentence, sensor="compass", fmt=fmt, decimation=decimation
        )
        self.continuous = True
        self.nmea = fmt == "tcm2-nmea"
        self.fields = compass_sentences.ALL_FIELDS
        self.parser = (
            compass_commands.Hmr3000CommandParser()
            if fmt == "hmr3000"
            else compass_commands.Tcm2CommandParser()
        )

    def sending(self) -> bool:
        return self.continuous

    def _sentence(self, r: Any, t_ns: int) -> bytes:
        if self.format == "hmr3000":
            return compass_sentences.encode_heading(r.heading_deg, true_north=True) + self._hpr(r)
        if self.nmea:
            true = getattr(r, "heading_reference", "true") == "true"
            return compass_sentences.encode_heading(r.heading_deg, true_north=true)
        error = compass_sentences.Tcm2Error.NONE
        if r.inclinometer_out_of_range:
            error |= compass_sentences.Tcm2Error.INCLINOMETER_OUT_OF_RANGE
        if r.magnetometer_out_of_range:
            error |= compass_sentences.Tcm2Error.MAGNETOMETER_OUT_OF_RANGE
        word = compass_sentences.Tcm2Reading(
            r.heading_deg, r.pitch_deg, r.roll_deg, r.magnetometer_ut, r.temperature_c, error
        )
        return compass_sentences.encode_tcm2(word, self.fields)

    @staticmethod
    def _hpr(r: Any) -> bytes:
        ok = compass_sentences.HprStatus.NORMAL
        return compass_sentences.encode_hpr(
            compass_sentences.HprReading(r.heading_deg, ok, r.pitch_deg, ok, r.roll_deg, ok)
        )

    def rejected(self, item: Rejected, t_ns: int) -> None:
        self.bad_input(t_ns, str(item.kind), f"{item.detail}: {item.raw!r}")
        if self.format != "hmr3000":
            self.answer(compass_commands.tcm2_error_reply(item), t_ns, error=True)

    def handle(self, cmd: Any, t_ns: int) -> None:
        cc = compass_commands
        self.count("commands")
        if isinstance(cmd, cc.Hmr3000Query):
            self._answer_hmr3000(cmd, t_ns)
        elif isinstance(cmd, cc.Tcm2ActionCommand):
            if cmd.action is cc.Tcm2Action.HALT:
                self.continuous = False
            elif cmd.action is cc.Tcm2Action.GO:
                self.continuous = True
            self.answer(cc.tcm2_ok(), t_ns)
        elif isinstance(cmd, cc.Tcm2DataQuery):
            if self.latest is None:
                self.answer(cc.PROMPT, t_ns)  # nothing measured yet
            else:
                self.answer(cc.tcm2_query_reply(self._sentence(self.latest, t_ns)), t_ns)
        elif isinstance(cmd, cc.Tcm2SetParameter):
            self._set(cmd)
            self.answer(cc.tcm2_ok(), t_ns)
        elif isinstance(cmd, cc.Tcm2GetParameter):
            self.answer(cc.tcm2_parameter_reply(cmd.parameter, self._get(cmd.parameter)), t_ns)

    def _answer_hmr3000(self, q: Any, t_ns: int) -> None:
        r = self.latest
        if r is None:
            return
        cs, kind = compass_sentences, q.sentence.value
        if kind == "HDT":
            self.answer(cs.encode_heading(r.heading_deg, true_north=True), t_ns)
        elif kind == "HDG":
            self.answer(cs.encode_hdg(r.heading_deg, None, None), t_ns)
        elif kind == "XDR":
            self.answer(
                cs.encode_xdr(cs.XdrReading.of(r.pitch_deg, r.roll_deg, r.magnetometer_ut)), t_ns
            )
        else:
            self.answer(self._hpr(r), t_ns)

    _FIELD_OF: ClassVar[dict[str, str]] = {
        "ec": "compass",
        "ep": "pitch",
        "er": "roll",
        "em": "magnetometer",
        "et": "temperature",
    }

    def _set(self, cmd: Any) -> None:
        p = cmd.parameter.value
        if p == "sdo":
            self.nmea = cmd.value == "n"
        elif p in self._FIELD_OF:
            self.fields = replace(self.fields, **{self._FIELD_OF[p]: cmd.value == "e"})

    def _get(self, parameter: Any) -> str:
        p = parameter.value
        if p == "sdo":
            return "n" if self.nmea else "t"
        if p in self._FIELD_OF:
            return "e" if getattr(self.fields, self._FIELD_OF[p]) else "d"
        return "e"


# --- encoders of the sensors without commands --------------------------------------------


class AdxlCounterDevice(SerialSensorDevice):
    """The PC104 counter board's T1/T2 captures of the ADXL202, one record per T2."""

    def __init__(self, name: str, ctx: DeviceContext, port: PtyPort, *, decimation: int) -> None:
        self.seq = 0
        super().__init__(
            name,
            ctx,
            port,
            self._record,
            sensor="adxl202",
            fmt="adxl-counter",
            decimation=decimation,
        )

    def _record(self, r: Any, t_ns: int) -> bytes:
        out = adxl_counter.encode_capture(self.seq, r.t1_counts_x, r.t1_counts_y, r.t2_counts)
        self.seq += 1
        return out

    def on_reading(self, sensor: str, reading: Any, t_ns: int) -> None:
        # SerialSensorDevice.on_reading with _record written in (a record every tick; the
        # board has no command to halt it): the same decimation, bytes and bad-value path
        self.latest = reading
        n = self._n
        self._n = n + 1
        if n % self.decimation:
            return
        try:
            data = _encode_capture(
                self.seq, reading.t1_counts_x, reading.t1_counts_y, reading.t2_counts
            )
        except ValueError as exc:  # a fault's value the wire format cannot carry
            self.bad_input(t_ns, "reading", f"not sent, cannot be encoded: {exc}")
            return
        self.seq += 1
        self.send(data, t_ns)


def _gps_encoder(utc_start: datetime) -> Encoder:
    def encode(r: Any, t_ns: int) -> bytes:
        fix = nmea_gps.GpsFix(
            time_utc=utc_start + timedelta(microseconds=t_ns // 1000),
            latitude_deg=r.latitude_deg,
            longitude_deg=r.longitude_deg,
            altitude_m=r.altitude_m,
            fix_quality=r.fix_quality,
            satellites=r.satellites,
            hdop=r.hdop,
        )
        return nmea_gps.encode_gga(fix) + nmea_gps.encode_rmc(fix)

    return encode


def _pressure(r: Any, t_ns: int) -> bytes:
    return pressure_sentences.encode_pressure(
        r.pressure_pa, r.depth_m, getattr(r, "temperature_c", None)
    )


def _dvl(r: Any, t_ns: int) -> bytes:
    return dvl_sentences.encode_bs(r.velocity_m_s if r.bottom_lock else None)


def _altimeter(r: Any, t_ns: int) -> bytes:
    return altimeter_sentences.encode_tritech(r.range_m if r.valid else None)


def _altimeter_dbt(r: Any, t_ns: int) -> bytes:
    return altimeter_sentences.encode_dbt(r.range_m if r.valid else None)


#: the altimeter's wire formats: Tritech's ASCII range (default), or NMEA DBT (an NMEA echo
#: sounder, what ArduPilot's NMEA range finder driver reads)
_ALTIMETER_FORMATS: dict[str, Encoder] = {"tritech-3p3": _altimeter, "nmea-dbt": _altimeter_dbt}


def _altimeter_device(
    name: str, ctx: DeviceContext, port: PtyPort, sec: SerialDevice, vehicle: Vehicle
) -> Device:
    fmt = sec.format or "tritech-3p3"
    encode = _ALTIMETER_FORMATS.get(fmt)
    if encode is None:
        known = ", ".join(_ALTIMETER_FORMATS)
        raise ValueError(f"altimeter format must be one of {known}, got {fmt!r}")
    return SerialSensorDevice(
        name, ctx, port, encode, sensor="altimeter", fmt=fmt, decimation=sec.decimation
    )


def _sonar(r: Any, t_ns: int) -> bytes:
    return sonar_sentences.encode_sonar(r.ping, r.head_angle_deg, r.range_m if r.valid else None)


Factory = Callable[[str, DeviceContext, PtyPort, SerialDevice, Vehicle], Device]


def _simple(sensor: str, encode: Encoder, fmt: str) -> Factory:
    def make(
        name: str, ctx: DeviceContext, port: PtyPort, sec: SerialDevice, vehicle: Vehicle
    ) -> Device:
        return SerialSensorDevice(
            name, ctx, port, encode, sensor=sensor, fmt=sec.format or fmt, decimation=sec.decimation
        )

    return make


def _gps(
    name: str, ctx: DeviceContext, port: PtyPort, sec: SerialDevice, vehicle: Vehicle
) -> Device:
    start = datetime.fromtimestamp(ctx.wall_ns() / NS_PER_S, UTC)  # the fix's clock: now
    return SerialSensorDevice(
        name,
        ctx,
        port,
        _gps_encoder(start),
        sensor="gps",
        fmt=sec.format or "nmea-gga-rmc",
        decimation=sec.decimation,
    )


#: bridge profile ``[serial.<name>]`` → how to build the device
SERIAL_DEVICES: dict[str, Factory] = {
    "adxl202": lambda n, c, p, s, v: AdxlCounterDevice(n, c, p, decimation=s.decimation),
    "compass": lambda n, c, p, s, v: CompassDevice(
        n, c, p, fmt=s.format or "tcm2", decimation=s.decimation
    ),
    "pressure": _simple("pressure", _pressure, "pres"),
    "dvl": _simple("dvl", _dvl, "pd6-bs"),
    "altimeter": _altimeter_device,
    "sonar": _simple("sonar", _sonar, "pson"),
    "gps": _gps,
}


def _corrupt(faults: FaultTimeline, device: str, data: bytes) -> bytes:
    """A scenario's sensor.garbage (random bytes of the same length, seeded) or
    sensor.bad_checksum (the ``*hh`` digits wrong) on this device's output."""
    hit = faults.find(FaultKind.SENSOR_GARBAGE, device)
    if hit is not None:
        return bytes(faults.rng(hit[0]).integers(0, 256, len(data), dtype="uint8"))
    if faults.find(FaultKind.SENSOR_BAD_CHECKSUM, device) is not None:
        # every sentence's *hh, changed so that it never matches (xor with 0x5A)
        return _CHECKSUM.sub(lambda m: b"*%02X" % (int(m.group(1), 16) ^ 0x5A), data)
    return data


_CHECKSUM = re.compile(rb"\*([0-9A-Fa-f]{2})")
