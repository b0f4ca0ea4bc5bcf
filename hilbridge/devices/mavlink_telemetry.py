"""The vehicle's MAVLink telemetry source: the latest sensor readings, the navigation from
them, and every telemetry message's fields (through the codec,
:mod:`hilbridge.protocols.mavlink_telemetry`).

The values are what the vehicle would know from its own sensors:

* attitude, rates, position and velocity from the dead reckoning of
  :mod:`hilbridge.estimation.dead_reckoning` (compass, DVL, pressure, GPS);
* acceleration from the ADXL202's x and y axes (its own axes; z is not measured and sent as 0);
  magnetometer from the compass; no gyro (0). The ADXL202 has no thermometer (temperature 0:
  "not provided" in SCALED_IMU);
* pressure from the pressure sensor; its temperature is the TCM2's, the vehicle's one
  thermometer (0 until the compass has spoken);
* the global position is the local one about the environment's geodetic origin, valid from
  the first GPS fix on (lat = lon = 0 before);
* SERVO_OUTPUT_RAW from the thrust commands (the codec's PWM convention).

Ground truth (the bridge profile's ``use_ground_truth``, a debugging aid) replaces the navigation
states only — attitude, rates, position, velocity, depth; SCALED_IMU and SCALED_PRESSURE are raw
measurements and always come from the sensors.
"""

from __future__ import annotations

from collections.abc import Sequence

from pymavlink.dialects.v20 import ardupilotmega as mav

from hilbridge.estimation.dead_reckoning import DeadReckoner, NavConfig, NavState, nav_from_truth
from hilbridge.model.truth import Truth
from hilbridge.protocols import mavlink_telemetry as codec
from hilbridge.protocols.mavlink_telemetry import Fields
from hilbridge.sensors.adxl202 import Adxl202Reading
from hilbridge.sensors.compass import CompassReading
from hilbridge.sensors.dvl import DvlReading
from hilbridge.sensors.geodesy import LocalTangentPlane
from hilbridge.sensors.gps import GpsReading
from hilbridge.sensors.pressure import PressureReading
from hilbridge.sensors.thrusters import ThrusterReading
from hilbridge.units import NS_PER_S

#: a sensor whose last reading is older than this is reported unhealthy in SYS_STATUS
STALE_NS = 3 * NS_PER_S

#: SYS_STATUS sensor bits per sensor (a DVL is a "vision position" source, as ArduSub has it)
SENSOR_BITS: dict[str, int] = {
    "compass": mav.MAV_SYS_STATUS_SENSOR_3D_MAG | mav.MAV_SYS_STATUS_AHRS,
    "adxl202": mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
    "pressure": mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE,
    "gps": mav.MAV_SYS_STATUS_SENSOR_GPS,
    "dvl": mav.MAV_SYS_STATUS_SENSOR_VISION_POSITION,
    "thrusters": mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS,
}


class Telemetry:
    """The latest readings, the navigation, and every message's fields from them."""

    def __init__(self, config: NavConfig, *, use_ground_truth: bool = False) -> None:
        self.config = config
        self.use_ground_truth = use_ground_truth
        self.plane = LocalTangentPlane.at(config.origin)
        self.nav = DeadReckoner(config)
        self.compass: CompassReading | None = None
        self.adxl: Adxl202Reading | None = None
        self.pressure: PressureReading | None = None
        self.thrusters: ThrusterReading | None = None
        #: sensor name → (model time of its last reading, whether that reading was valid)
        self.seen: dict[str, tuple[int, bool]] = {}

    def update(self, sensor: str, reading: object, t_ns: int) -> bool:
        """Take a reading; False if it is not one this telemetry uses."""
        nav = self.nav
        # first: one at every physics step (MavlinkEndpoint.on_reading does it itself)
        if isinstance(reading, Adxl202Reading):
            valid, self.adxl = True, reading
        elif isinstance(reading, CompassReading):
            valid = not (reading.inclinometer_out_of_range or reading.magnetometer_out_of_range)
            self.compass = reading
            nav.on_compass(reading)
        elif isinstance(reading, PressureReading):
            valid, self.pressure = True, reading
            nav.on_pressure(reading)
        elif isinstance(reading, DvlReading):
            valid = reading.bottom_lock
            nav.on_dvl(reading)
        elif isinstance(reading, GpsReading):
            valid = reading.fix
            nav.on_gps(reading)
        elif isinstance(reading, ThrusterReading):
            valid, self.thrusters = True, reading
        else:
            return False
        self.seen[sensor] = (t_ns, valid)
        return True

    def sensor_bits(self, t_ns: int) -> tuple[int, int]:
        """SYS_STATUS (present, healthy): present once heard from; healthy if its last
        reading is recent and valid."""
        present = healthy = 0
        for sensor, (seen_ns, valid) in self.seen.items():
            bits = SENSOR_BITS.get(sensor, 0)
            present |= bits
            if valid and t_ns - seen_ns <= STALE_NS:
                healthy |= bits
        return present, healthy

    def state(self, truth: Truth | None) -> NavState:
        if self.use_ground_truth and truth is not None:
            return nav_from_truth(truth)
        return self.nav.state()

    def fields(
        self,
        name: str,
        t_ns: int,
        *,
        truth: Truth | None = None,
        thrust_n: Sequence[float] = (),
        unix_ns: int = 0,
        errors_comm: int = 0,
    ) -> Fields:
        """The fields of message ``name`` at model time ``t_ns``."""
        cfg = self.config
        if name == "HEARTBEAT":
            return codec.heartbeat_fields()
        if name == "SYS_STATUS":
            present, healthy = self.sensor_bits(t_ns)
            current = sum(self.thrusters.current_a) if self.thrusters is not None else None
            return codec.sys_status_fields(present, healthy, current, errors_comm)
        if name == "SYSTEM_TIME":
            return codec.system_time_fields(t_ns, unix_ns)
        if name == "SCALED_IMU":
            compass = self.compass
            return codec.scaled_imu_fields(
                t_ns,
                self.adxl.accel if self.adxl is not None else None,
                compass.magnetometer_ut if compass is not None else None,
            )
        if name == "SCALED_PRESSURE":
            temperature = self.compass.temperature_c if self.compass is not None else None
            pressure = self.pressure.pressure_pa if self.pressure is not None else None
            return codec.scaled_pressure_fields(t_ns, pressure, temperature)
        if name == "SERVO_OUTPUT_RAW":
            return codec.servo_output_raw_fields(t_ns, thrust_n, cfg.max_thrust_n)
        nav = self.state(truth)
        yaw = nav.attitude_rad[2] if nav.attitude_rad else None
        if name == "ATTITUDE":
            return codec.attitude_fields(t_ns, nav.attitude_rad, nav.rates_rad_s)
        if name == "LOCAL_POSITION_NED":
            return codec.local_position_ned_fields(t_ns, nav.position_ned_m, nav.velocity_ned_m_s)
        depth = nav.depth_m or 0.0
        altitude = self.plane.altitude_m - depth
        if name == "GLOBAL_POSITION_INT":
            lat = lon = 0.0
            if nav.global_fix:
                lat, lon, _ = self.plane.to_geodetic(*nav.position_ned_m[:2], depth)
            return codec.global_position_int_fields(
                t_ns, lat, lon, altitude, depth, nav.velocity_ned_m_s, yaw
            )
        if name == "VFR_HUD":
            return codec.vfr_hud_fields(
                nav.velocity_ned_m_s, yaw, thrust_n, cfg.max_thrust_n, altitude
            )
        raise KeyError(f"not a telemetry message: {name!r}")
