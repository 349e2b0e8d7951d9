"""JSBSim vehicles flown by an autopilot's actuator outputs (PX4 HIL / SITL), for :mod:`uav_sim_bridge.hil`.

No baseline autopilot here: every physics step applies what the autopilot's last
HIL_ACTUATOR_CONTROLS says, through the raw inputs the flight models already have
(:meth:`JSBSimMultirotor.set_motors`, :meth:`JSBSimAircraft.apply`).

* :class:`HilMultirotor` - the JSBSim F450: ``controls[0..3]`` are the four ESC throttles in PX4's
  quad-x order, which is the F450's engine order (see :data:`hil.QUAD_X_MOTOR_CHANNELS`).
* :class:`HilFlyingWing` - the Zagi MAV: two elevons and a throttle (:class:`hil.FlyingWingChannels`).
  It starts trimmed in flight (the model has no landing gear to start from).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from uav_sim_bridge.hil import (
    PX4_GENERIC_WING,
    QUAD_X_MOTOR_CHANNELS,
    ActuatorControls,
    FlyingWingChannels,
    HilTruth,
    flying_wing_surfaces,
    quad_motors,
    truth_from_state,
)
from uav_sim_bridge.models import jsbsim_io
from uav_sim_bridge.models.jsbsim_aircraft import DEFAULT_ORIGIN, JSBSimAircraft
from uav_sim_bridge.models.multirotor import JSBSimMultirotor
from uav_sim_bridge.models.types import AircraftState

HIL_MODELS = ("f450", "zagi_mav")
"""Vehicle models that can be flown by an autopilot in the loop."""

GROUND_START_HEIGHT = 0.5
"""m: an F450 asked to start at or below this ENU z starts resting on its gear, motors off."""


def _substeps(dt: float) -> int:
    """JSBSim steps per physics step so that the F450 integrates at >= 240 Hz (its gear chatters below)."""
    return max(1, math.ceil(dt * 240.0 - 1e-9))


class HilMultirotor:
    """The JSBSim F450 driven by four motor outputs; see the module doc.

    Args:
        dt: Physics step, s.
        origin: Geodetic origin of the ENU map frame (lat deg, lon deg, h m); flat ground at h.
        x, y, z: Initial ENU position, m; ``z <= 0.5`` starts on the ground (the usual PX4 start),
            above that hovering with the rotors spun up (and falling unless the autopilot flies it).
        yaw: Initial ENU yaw, rad.
        wind_enu: Steady wind (air-mass velocity), ENU, m/s.
        channels: The outputs that drive the F450's engines FR, AL, FL, AR.
    """

    airspeed_sensor = False

    def __init__(
        self,
        dt: float,
        origin: Sequence[float] = DEFAULT_ORIGIN,
        x: float = 0.0,
        y: float = 0.0,
        z: float = 0.0,
        yaw: float = 0.0,
        wind_enu: Sequence[float] | None = None,
        channels: Sequence[int] = QUAD_X_MOTOR_CHANNELS,
    ) -> None:
        if len(channels) != 4 or not all(0 <= c < 16 for c in channels):
            raise ValueError(f"expected 4 motor channels in 0..15, got {tuple(channels)}")
        on_ground = z <= GROUND_START_HEIGHT
        self.aircraft = JSBSimMultirotor(
            dt=dt, origin=origin, x=x, y=y, z=z, yaw=yaw, on_ground=on_ground, wind_enu=wind_enu, substeps=_substeps(dt)
        )
        self.channels = tuple(int(c) for c in channels)

    def apply(self, controls: ActuatorControls) -> None:
        self.aircraft.set_motors(quad_motors(controls, self.channels))

    def step(self) -> None:
        self.aircraft.step()

    def state(self) -> AircraftState:
        return self.aircraft.state()

    def truth(self) -> HilTruth:
        return truth_from_state(self.aircraft.state(), jsbsim_io.read_specific_force(self.aircraft.fdm))


class HilFlyingWing:
    """The Zagi MAV (JSBSim) driven by elevon and throttle outputs, started trimmed in level flight.

    Args:
        dt: Physics step, s.
        origin, x, y, z, yaw, wind_enu: As :class:`HilMultirotor` (``z`` is the start altitude).
        airspeed: Initial true airspeed, m/s.
        channels: Which outputs are the elevons and the throttle.
        model: JSBSim model name (a flying wing whose aileron / elevator are virtual elevon channels).
    """

    airspeed_sensor = True

    def __init__(
        self,
        dt: float,
        origin: Sequence[float] = DEFAULT_ORIGIN,
        x: float = 0.0,
        y: float = 0.0,
        z: float = 100.0,
        yaw: float = 0.0,
        wind_enu: Sequence[float] | None = None,
        airspeed: float = 15.0,
        channels: FlyingWingChannels = PX4_GENERIC_WING,
        model: str = "zagi_mav",
    ) -> None:
        self.aircraft = JSBSimAircraft(
            model=model, dt=dt, origin=origin, x=x, y=y, z=z, yaw=yaw, airspeed=airspeed, wind_enu=wind_enu
        )
        self.channels = channels

    def apply(self, controls: ActuatorControls) -> None:
        self.aircraft.apply(flying_wing_surfaces(controls, self.channels))

    def step(self) -> None:
        self.aircraft.step()

    def state(self) -> AircraftState:
        return self.aircraft.state()

    def truth(self) -> HilTruth:
        return truth_from_state(self.aircraft.state(), jsbsim_io.read_specific_force(self.aircraft.fdm))


def make_hil_vehicle(model: str, dt: float, **kwargs: object) -> HilMultirotor | HilFlyingWing:
    """``HilMultirotor`` for ``f450``, ``HilFlyingWing`` for ``zagi_mav`` (ValueError otherwise)."""
    if model == "f450":
        return HilMultirotor(dt, **kwargs)  # type: ignore[arg-type]
    if model == "zagi_mav":
        return HilFlyingWing(dt, **kwargs)  # type: ignore[arg-type]
    raise ValueError(f"model {model!r} cannot be flown by an autopilot in the loop (choose from {HIL_MODELS})")
