"""Reading and writing a JSBSim executive in the project's frames (ENU map, FLU body).

Shared by every JSBSim vehicle (fixed wing, multirotor): JSBSim works in NED /
FRD and feet; these functions are the one place that converts.
"""

from __future__ import annotations

from collections.abc import Sequence

import jsbsim
import numpy as np

from uav_sim_bridge import frames
from uav_sim_bridge.models.types import AircraftState


def read_state(f: jsbsim.FGFDMExec, origin: frames.Origin) -> AircraftState:
    """The vehicle's state in REP 103/105 frames (see AircraftState)."""
    lat = f["position/lat-geod-deg"]
    lon = f["position/long-gc-deg"]
    alt = f["position/h-sl-meters"]
    v_ned = (
        np.array([f["velocities/v-north-fps"], f["velocities/v-east-fps"], f["velocities/v-down-fps"]]) * frames.FT_TO_M
    )
    rpy = frames.euler_ned_frd_to_enu_flu(f["attitude/phi-rad"], f["attitude/theta-rad"], f["attitude/psi-rad"])
    pqr = np.array([f["velocities/p-rad_sec"], f["velocities/q-rad_sec"], f["velocities/r-rad_sec"]])
    return AircraftState(
        t=float(f.get_sim_time()),
        position=frames.geodetic_to_enu(lat, lon, alt, origin),
        velocity=frames.ned_to_enu(v_ned),
        rpy=rpy,
        body_rates=frames.frd_to_flu(pqr),
        airspeed=f["velocities/vt-fps"] * frames.FT_TO_M,
        lat=lat,
        lon=lon,
        alt_msl=alt,
    )


def write_wind(f: jsbsim.FGFDMExec, wind_enu: Sequence[float]) -> None:
    """Steady wind: velocity of the air mass, ENU, m/s."""
    w = frames.enu_to_ned(np.asarray(wind_enu, dtype=float))
    f["atmosphere/wind-north-fps"] = float(w[0]) * frames.M_TO_FT
    f["atmosphere/wind-east-fps"] = float(w[1]) * frames.M_TO_FT
    f["atmosphere/wind-down-fps"] = float(w[2]) * frames.M_TO_FT


def read_wind(f: jsbsim.FGFDMExec) -> np.ndarray:
    """Current steady wind (air-mass velocity), ENU, m/s."""
    ned = np.array([f["atmosphere/wind-north-fps"], f["atmosphere/wind-east-fps"], f["atmosphere/wind-down-fps"]])
    return frames.ned_to_enu(ned * frames.FT_TO_M)


def read_specific_force(f: jsbsim.FGFDMExec) -> np.ndarray:
    """Specific force at the CG, FLU body, m/s^2: every force but gravity over the mass (aerodynamics,
    propulsion, ground reactions, external forces), i.e. what an accelerometer there measures
    ([0, 0, +9.81] FLU at rest). JSBSim's totals of the last integration step (lbf / slug = ft/s^2)."""
    k = frames.FT_TO_M / float(f["inertia/mass-slugs"])
    frd = np.array([f["forces/fbx-total-lbs"], f["forces/fby-total-lbs"], f["forces/fbz-total-lbs"]]) * k
    return frames.frd_to_flu(frd)
