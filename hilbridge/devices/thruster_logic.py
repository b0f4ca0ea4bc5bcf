"""What the thruster controller does with its commands, apart from any wire (pure).

* Disarmed (the state at power-up unless the bridge profile says otherwise), every thruster is
  at zero and non-zero setpoints are ignored and flagged ``NOT_ARMED``.
* A setpoint outside the thruster's rating (``max_thrust_n`` of the vehicle profile, or a speed
  level outside Table VI) is clamped and flagged ``SETPOINT_CLAMPED`` until the next valid one.
* The command watchdog: when no setpoint has arrived for longer than the timeout, all
  thrusters go to zero and carry ``WATCHDOG_TIMEOUT`` until setpoints arrive again. One
  watchdog for the whole command stream, as on a controller fed by one onboard computer;
  after a trip, a thruster stays at zero until it gets a setpoint of its own.
"""

from __future__ import annotations

from dataclasses import dataclass

from hilbridge.model.thrusters import ThrusterBank
from hilbridge.protocols.thruster_messages import (
    ArmCommand,
    ControllerStatus,
    SetpointCommand,
    SetpointMode,
    ThrusterFault,
)

#: a watchdog that cannot trip (disarmed, tripped already, or no setpoint yet)
NEVER_NS = 2**63 - 1


@dataclass(frozen=True)
class Happening:
    """Something the device should log to /events."""

    level: str  # "info" | "warning"
    message: str


class ThrusterControllerLogic:
    def __init__(self, bank: ThrusterBank, watchdog_timeout_ns: int, armed: bool = False) -> None:
        self.bank = bank
        self.n = bank.count
        self.watchdog_timeout_ns = watchdog_timeout_ns
        self.armed = armed
        #: setpoints_n as a tuple, made when they change: the thrust command of every tick is
        #: this very tuple while they hold (the plant sees at once that nothing is new)
        self.thrust_n: tuple[float, ...] = ()
        self._setpoints([0.0] * self.n)
        self.faults = [ThrusterFault.NONE] * self.n
        self.last_setpoint_ns: int | None = None
        self.watchdog_tripped = False
        #: the model time after which :meth:`check_watchdog` trips (armed, not tripped, a
        #: setpoint seen); else never: the controller's tick tests this one int, no call
        self.watchdog_due_ns = NEVER_NS
        self.clamped_count = 0
        self.watchdog_trip_count = 0
        self.unknown_id_count = 0
        self.malformed_count = 0
        levels = bank.model.speed_levels
        #: the speed levels the thruster model has (None: it has none, e.g. an ESC-driven T200)
        self.level_range = (min(levels), max(levels)) if levels else None

    def command(self) -> tuple[float, ...]:
        """The thrust each thruster is driven to now (N): :attr:`thrust_n`."""
        return self.thrust_n

    def _setpoints(self, setpoints: list[float]) -> None:
        """New setpoints (N per thruster), and :attr:`thrust_n` of them."""
        self.setpoints_n = setpoints
        self.thrust_n = tuple(setpoints)

    def _watch(self) -> None:
        """:attr:`watchdog_due_ns` from what it depends on (armed, tripped, last setpoint)."""
        last = self.last_setpoint_ns
        self.watchdog_due_ns = (
            last + self.watchdog_timeout_ns
            if self.armed and not self.watchdog_tripped and last is not None
            else NEVER_NS
        )

    def handle(self, cmd: SetpointCommand | ArmCommand, t_ns: int) -> list[Happening]:
        if isinstance(cmd, ArmCommand):
            return self._arm(cmd.arm)
        return self._setpoint(cmd, t_ns)

    def _arm(self, arm: bool) -> list[Happening]:
        if arm == self.armed:
            return []
        self.armed = arm
        self._watch()
        if not arm:
            self._setpoints([0.0] * self.n)
            return [Happening("info", "disarmed: all thrusters to zero")]
        self.faults = [f & ~ThrusterFault.NOT_ARMED for f in self.faults]
        return [Happening("info", "armed")]

    def _setpoint(self, cmd: SetpointCommand, t_ns: int) -> list[Happening]:
        out: list[Happening] = []
        i = cmd.thruster - 1
        if not 0 <= i < self.n:
            self.unknown_id_count += 1
            return [
                Happening(
                    "warning",
                    f"setpoint for thruster {cmd.thruster}, which the "
                    f"vehicle does not have ({self.n} thrusters)",
                )
            ]
        self.last_setpoint_ns = t_ns
        if self.watchdog_tripped:
            self.watchdog_tripped = False
            self.faults = [f & ~ThrusterFault.WATCHDOG_TIMEOUT for f in self.faults]
            out.append(Happening("info", "watchdog: setpoints resumed"))
        self._watch()
        clamped = bool(cmd.out_of_range)
        if cmd.mode == SetpointMode.SPEED_LEVEL and self.level_range is None:
            self.malformed_count += 1
            return [
                *out,
                Happening(
                    "warning",
                    f"{self.bank.names[i]}: setpoint {_describe(cmd)} ignored: this vehicle's "
                    "thrusters have no speed levels (send thrust in newtons)",
                ),
            ]
        if cmd.mode == SetpointMode.SPEED_LEVEL:
            assert self.level_range is not None
            lo, hi = self.level_range
            level = min(hi, max(lo, cmd.speed_level))
            clamped |= level != cmd.speed_level
            wanted = self.bank.model.thrust_at_level(level)
        else:
            wanted = cmd.thrust_n
        thrust = self.bank.saturate([wanted])[0]
        clamped |= thrust != wanted
        name = self.bank.names[i]
        if clamped:
            self.clamped_count += 1
            self.faults[i] |= ThrusterFault.SETPOINT_CLAMPED
            out.append(
                Happening(
                    "warning", f"{name}: setpoint {_describe(cmd)} clamped to {thrust:+.2f} N"
                )
            )
        else:
            self.faults[i] &= ~ThrusterFault.SETPOINT_CLAMPED
        if not self.armed:
            if thrust != 0.0:
                self.faults[i] |= ThrusterFault.NOT_ARMED
                out.append(
                    Happening(
                        "warning",
                        f"{name}: setpoint {_describe(cmd)} ignored: controller not armed",
                    )
                )
            return out
        self.setpoints_n[i] = thrust
        self.thrust_n = tuple(self.setpoints_n)
        return out

    def check_watchdog(self, t_ns: int) -> list[Happening]:
        """Trip the watchdog if setpoints have stopped (called every tick)."""
        if self.watchdog_tripped or not self.armed or self.last_setpoint_ns is None:
            return []
        if t_ns - self.last_setpoint_ns <= self.watchdog_timeout_ns:
            return []
        self.watchdog_tripped = True
        self.watchdog_due_ns = NEVER_NS
        self.watchdog_trip_count += 1
        self._setpoints([0.0] * self.n)
        self.faults = [f | ThrusterFault.WATCHDOG_TIMEOUT for f in self.faults]
        quiet = (t_ns - self.last_setpoint_ns) / 1e6
        return [
            Happening(
                "warning",
                f"watchdog: no setpoint for {quiet:.0f} ms (timeout "
                f"{self.watchdog_timeout_ns / 1e6:.0f} ms): all thrusters to zero",
            )
        ]

    def controller_status(self, counter: int) -> ControllerStatus:
        return ControllerStatus(
            armed=self.armed,
            watchdog_tripped=self.watchdog_tripped,
            unknown_id_count=self.unknown_id_count,
            malformed_count=self.malformed_count,
            clamped_count=self.clamped_count,
            watchdog_trip_count=self.watchdog_trip_count,
            counter=counter,
        )


def _describe(cmd: SetpointCommand) -> str:
    if cmd.mode == SetpointMode.SPEED_LEVEL:
        return f"speed level {cmd.speed_level:+d}"
    return f"{cmd.thrust_n:+.2f} N"
