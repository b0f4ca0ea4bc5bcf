"""The faults of a scenario on the run's timeline: which are active now, and what each does to a
reading, a thrust command or the current. Pure: the emulator calls it each tick.

Each fault has its own random stream (``scenario.<index>``), so a scenario's noise and garbage
are the same on every run with the same seed.
"""

from __future__ import annotations

import math
from dataclasses import fields, is_dataclass, replace
from typing import Any

import numpy as np

from hilbridge.scenarios.profile import Fault, FaultFamily, FaultKind
from hilbridge.seeding import stream

NEVER = 2**63 - 1


K = FaultKind


class FaultTimeline:
    def __init__(self, faults: tuple[Fault, ...], seed: int) -> None:
        self.faults = faults
        edges = [(f.start_ns, 1, i) for i, f in enumerate(faults)]
        edges += [(f.end_ns, 0, i) for i, f in enumerate(faults)]
        self._edges = sorted(edges)  # ends before starts at the same time
        self._k = 0
        self.next_edge_ns = self._edges[0][0] if self._edges else NEVER
        self.active: dict[int, Fault] = {}
        self._rng = [stream(seed, f"scenario.{i}") for i in range(len(faults))]
        self._held: dict[int, Any] = {}  # a stuck sensor's reading, a stuck thruster's command
        self._count: dict[int, int] = {}

    def advance(self, t_ns: int) -> list[tuple[str, int, Fault]]:
        """Start and end the faults whose edge has come: [("start" | "end", index, fault)]."""
        out = []
        while self._k < len(self._edges) and self._edges[self._k][0] <= t_ns:
            _, starting, i = self._edges[self._k]
            self._k += 1
            if starting:
                self.active[i] = self.faults[i]
            else:
                self.active.pop(i, None)
                self._held.pop(i, None)
            out.append(("start" if starting else "end", i, self.faults[i]))
        self.next_edge_ns = self._edges[self._k][0] if self._k < len(self._edges) else NEVER
        return out

    def find(self, kind: FaultKind, target: str = "") -> tuple[int, Fault] | None:
        for i, f in self.active.items():
            if f.kind == kind and (not target or f.target == target):
                return i, f
        return None

    def rng(self, index: int) -> np.random.Generator:
        return self._rng[index]

    # --- sensors -----------------------------------------------------------------------------

    def reading(self, sensor: str, reading: Any) -> Any | None:
        """The reading as the faulty sensor gives it; None when it gives nothing."""
        if not self.active:
            return reading
        out = reading
        for i, f in list(self.active.items()):
            if f.target != sensor or f.kind.family is not FaultFamily.SENSOR:
                continue
            if f.kind is K.SENSOR_DROPOUT:
                return None
            if f.kind is K.SENSOR_STUCK:
                out = self._held.setdefault(i, out)
            elif f.kind is K.SENSOR_WRONG_RATE:
                # value < 1: every 1/value-th reading goes; value > 1: each goes that often
                n = self._count[i] = self._count.get(i, 0) + 1
                keep = max(1, round(1 / f.value)) if f.value and f.value < 1 else 1
                if (n - 1) % keep:
                    return None
            elif f.kind in (K.SENSOR_BIAS_STEP, K.SENSOR_NOISE_INCREASE):
                noise = f.kind is K.SENSOR_NOISE_INCREASE
                out = _shift(out, f.field, f.value or 0.0, self._rng[i] if noise else None)
        return out

    def repeats(self, sensor: str) -> int:
        """How many times a reading is sent (sensor.wrong_rate above 1: too fast)."""
        hit = self.find(K.SENSOR_WRONG_RATE, sensor)
        if hit is None or not hit[1].value or hit[1].value <= 1:
            return 1
        return round(hit[1].value)

    # --- thrusters and water ---------------------------------------------------------------

    def command(self, names: tuple[str, ...], command: tuple[float, ...]) -> tuple[float, ...]:
        """The thrust each thruster really gets (dead, weak, stuck thrusters)."""
        if not self.active:
            return command
        cmd = list(command)
        for i, f in self.active.items():
            if f.target not in names:
                continue
            j = names.index(f.target)
            if f.kind is K.THRUSTER_DEAD:
                cmd[j] = 0.0
            elif f.kind is K.THRUSTER_EFFICIENCY:
                cmd[j] *= f.value if f.value is not None else 1.0
            elif f.kind is K.THRUSTER_STUCK:
                cmd[j] = self._held.setdefault(i, cmd[j])
        return tuple(cmd)

    def current_offset(self, t_ns: int) -> tuple[float, float, float]:
        """Current added to the environment's (NED, m/s): a step, or a half-sine gust."""
        total = [0.0, 0.0, 0.0]
        for f in self.active.values():
            if f.kind.family is not FaultFamily.ENVIRONMENT or f.current_ned_m_s is None:
                continue
            k = 1.0
            if f.kind is K.ENVIRONMENT_GUST:
                k = math.sin(math.pi * (t_ns - f.start_ns) / max(1, f.end_ns - f.start_ns))
            for a in range(3):
                total[a] += k * f.current_ned_m_s[a]
        return (total[0], total[1], total[2])


def _shift(reading: Any, name: str, amount: float, rng: np.random.Generator | None) -> Any:
    """``reading`` with ``name`` (a number or a tuple of numbers) biased or noised. A reading
    is a dataclass or a named tuple (the ADXL202's, made at every physics step)."""
    if isinstance(reading, type):
        return reading
    if is_dataclass(reading):
        names = {f.name for f in fields(reading)}
    else:
        names = set(getattr(type(reading), "_fields", ()))
    if name not in names:
        return reading
    value = getattr(reading, name)
    if value is None:
        return reading

    def one(x: float) -> float:
        return x + (amount * float(rng.standard_normal()) if rng is not None else amount)

    if isinstance(value, tuple):
        new: Any = tuple(one(x) if isinstance(x, float) else x for x in value)
    elif isinstance(value, float):
        new = one(value)
    else:
        return reading
    if isinstance(reading, tuple):  # a named tuple
        return reading._replace(**{name: new})  # type: ignore[attr-defined]
    return replace(reading, **{name: new})
