"""Vehicle types, flight envelopes and the geofence: what an order is checked against.

Pure Python. The envelope of a vehicle type says which speeds it flies, how
hard it may bank (a multirotor: tilt), how fast it climbs and sinks; the
geofence is a polygon (or box) in the ENU map frame plus an altitude band.

Turn geometry of a coordinated turn (fixed wing) or a level circle flown by a
multirotor tilted by phi: the horizontal acceleration is g tan(phi), so at
speed V the turn rate is at most g tan(phi_max) / V and the radius at least
R_min = V^2 / (g tan(phi_max)) (Beard & McLain, "Small Unmanned Aircraft",
2012, eq. 9.7 / 9.14).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields, replace
from enum import StrEnum

from uav_team_common.vehicle_catalog import EnvelopeLimits, VehicleModel, default_envelope, vehicle_models

G = 9.80665  # m/s^2


class VehicleType(StrEnum):
    FIXED_WING = "fixed_wing"
    MULTIROTOR = "multirotor"


#: AutopilotStatus.vehicle_model -> vehicle type for the generic names a MAVLink bridge reports (the MAV_TYPE of
#: a real or SITL autopilot's heartbeat). The models of the vehicle catalog (uav_team_common.vehicle_catalog)
#: fly as their entry says.
GENERIC_MODEL_TYPES: dict[str, VehicleType] = {
    "multirotor": VehicleType.MULTIROTOR,
    "quadrotor": VehicleType.MULTIROTOR,
    "hexarotor": VehicleType.MULTIROTOR,
    "octorotor": VehicleType.MULTIROTOR,
    "c172x": VehicleType.FIXED_WING,
    "fixed_wing": VehicleType.FIXED_WING,
}


def fmt_point(*coords: float) -> str:
    """'(x, y[, z])' in whole metres, without a negative zero."""
    return "(" + ", ".join(str(round(c)) if math.isfinite(c) else str(c) for c in coords) + ")"


def _catalog_entry(model: str) -> VehicleModel | None:
    return vehicle_models().get(model.strip().lower())


def vehicle_type_for_model(model: str) -> VehicleType | None:
    """The vehicle type of an autopilot's vehicle model, None if it is not known (or flies no orders).

    A model of the vehicle catalog flies as its entry says (None for a model without ``flies_as``,
    e.g. the guidance-only point_mass and chain4); other names are looked up in GENERIC_MODEL_TYPES.
    """
    entry = _catalog_entry(model)
    if entry is not None:
        return None if entry.flies_as is None else VehicleType(entry.flies_as)
    return GENERIC_MODEL_TYPES.get(model.strip().lower())


@dataclass(frozen=True)
class Envelope:
    """Limits of one vehicle type, and the tolerances that say an order is complete.

    Speeds are airspeed for a fixed wing and horizontal ground speed for a
    multirotor; `max_bank_deg` is the bank limit of a fixed wing and the tilt
    limit of a multirotor (both set the smallest circle it can fly).
    """

    min_speed: float = 14.0  # m/s
    max_speed: float = 20.0  # m/s
    cruise_speed: float = 15.0  # m/s, used when an order gives no speed
    max_bank_deg: float = 30.0  # deg
    max_climb_rate: float = 2.5  # m/s
    max_sink_rate: float = 2.5  # m/s (positive)
    arrival_tolerance: float = 10.0  # m: goto / orbit complete within this of the point or circle
    altitude_tolerance: float = 5.0  # m: an altitude is reached within this

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_speed < self.max_speed:
            raise ValueError(f"speed range [{self.min_speed:g}, {self.max_speed:g}] m/s is empty or negative")
        if not self.min_speed <= self.cruise_speed <= self.max_speed:
            raise ValueError(
                f"cruise speed {self.cruise_speed:g} m/s outside the speed range "
                f"[{self.min_speed:g}, {self.max_speed:g}] m/s"
            )
        if not 0.0 < self.max_bank_deg < 90.0:
            raise ValueError(f"bank/tilt limit {self.max_bank_deg:g} deg must be in (0, 90) deg")

    def max_turn_rate(self, speed: float) -> float:
        """rad/s at the bank limit."""
        return G * math.tan(math.radians(self.max_bank_deg)) / max(speed, 0.1)

    def min_turn_radius(self, speed: float) -> float:
        """m at the bank limit: V^2 / (g tan(phi_max))."""
        return speed**2 / (G * math.tan(math.radians(self.max_bank_deg)))

    def clip_speed(self, speed: float) -> float:
        return min(max(speed, self.min_speed), self.max_speed)


def envelope_from_limits(limits: EnvelopeLimits) -> Envelope:
    """The envelope of a vehicle catalog entry's limits."""
    return Envelope(**asdict(limits))


#: Defaults of the vehicle types: the envelopes of their default airframes in the vehicle catalog
#: (vehicle_catalog.DEFAULT_AIRFRAMES: the zagi_mav's baseline autopilot, airspeed set-points clipped to
#: 14-20 m/s, 30 deg bank, 2.5 m/s climb/sink; the F450's, 10 m/s, 30 deg tilt, 3 m/s up, 2 m/s down).
FIXED_WING = envelope_from_limits(default_envelope("fixed_wing"))
MULTIROTOR = envelope_from_limits(default_envelope("multirotor"))


def model_envelope(model: str, configured: Envelope, default: Envelope) -> Envelope:
    """The envelope a vehicle of `model` flies: its catalog entry's, where the configuration keeps the default.

    `configured` is the envelope configured for the model's vehicle type and `default` that type's
    default (FIXED_WING or MULTIROTOR): every limit configured other than its default overrides the
    model's; a model outside the catalog (or without an envelope) flies `configured`. ValueError if
    the overrides make the envelope inconsistent (e.g. a minimum above the model's maximum).
    """
    entry = _catalog_entry(model)
    if entry is None or entry.envelope is None:
        return configured
    changed = {
        f.name: getattr(configured, f.name)
        for f in fields(Envelope)
        if getattr(configured, f.name) != getattr(default, f.name)
    }
    return replace(envelope_from_limits(entry.envelope), **changed)


def _segments_cross(p1, p2, q1, q2) -> bool:
    """True if segments p1p2 and q1q2 intersect (touching counts)."""

    def orient(a, b, c) -> float:
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    def on_segment(a, b, c) -> bool:  # c collinear with ab: within its bounding box
        return min(a[0], b[0]) - 1e-9 <= c[0] <= max(a[0], b[0]) + 1e-9 and (
            min(a[1], b[1]) - 1e-9 <= c[1] <= max(a[1], b[1]) + 1e-9
        )

    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    if ((d1 > 0) != (d2 > 0)) and ((d3 > 0) != (d4 > 0)) and d1 * d2 != 0 and d3 * d4 != 0:
        return True
    return (
        (d1 == 0 and on_segment(q1, q2, p1))
        or (d2 == 0 and on_segment(q1, q2, p2))
        or (d3 == 0 and on_segment(p1, p2, q1))
        or (d4 == 0 and on_segment(p1, p2, q2))
    )


def _point_segment_distance(p, a, b) -> float:
    ax, ay = b[0] - a[0], b[1] - a[1]
    L2 = ax * ax + ay * ay
    u = 0.0 if L2 == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * ax + (p[1] - a[1]) * ay) / L2))
    return math.hypot(p[0] - (a[0] + u * ax), p[1] - (a[1] + u * ay))


@dataclass(frozen=True)
class Geofence:
    """A simple polygon in the ENU map frame (m) and an altitude band (ENU z, m)."""

    polygon: tuple[tuple[float, float], ...]
    min_altitude: float = 20.0
    max_altitude: float = 400.0
    is_box: bool = False

    def __post_init__(self) -> None:
        n = len(self.polygon)
        if n < 3:
            raise ValueError(f"a geofence polygon needs at least 3 vertices, got {n}")
        if not all(math.isfinite(c) for v in self.polygon for c in v):
            raise ValueError("geofence vertices must be finite")
        if abs(self.area()) < 1e-6:
            raise ValueError("geofence polygon has zero area")
        edges = self.edges()
        for i in range(n):
            for j in range(i + 1, n):
                if j == i + 1 or (i == 0 and j == n - 1):
                    continue  # neighbours share a vertex
                if _segments_cross(*edges[i], *edges[j]):
                    raise ValueError(f"geofence polygon is self-intersecting (edges {i} and {j} cross)")
        if not self.min_altitude < self.max_altitude:
            raise ValueError(f"geofence altitude band [{self.min_altitude:g}, {self.max_altitude:g}] m is empty")

    @classmethod
    def box(cls, x_min: float, y_min: float, x_max: float, y_max: float, min_altitude: float, max_altitude: float):
        if not (x_min < x_max and y_min < y_max):
            raise ValueError(f"geofence box needs x_min < x_max and y_min < y_max, got {[x_min, y_min, x_max, y_max]}")
        poly = ((x_min, y_min), (x_max, y_min), (x_max, y_max), (x_min, y_max))
        return cls(poly, min_altitude, max_altitude, is_box=True)

    @classmethod
    def from_flat(cls, values: Sequence[float], min_altitude: float, max_altitude: float) -> Geofence:
        """4 numbers: box [x_min, y_min, x_max, y_max]; 6 or more (even): polygon [x1, y1, x2, y2, ...]."""
        v = [float(x) for x in values]
        if len(v) == 4:
            return cls.box(*v, min_altitude, max_altitude)
        if len(v) < 6 or len(v) % 2:
            raise ValueError(
                f"geofence: expected 4 numbers (box x_min, y_min, x_max, y_max) or an even count >= 6 "
                f"(polygon x1, y1, x2, y2, ...), got {len(v)}"
            )
        return cls(tuple((v[i], v[i + 1]) for i in range(0, len(v), 2)), min_altitude, max_altitude)

    def edges(self) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        p = self.polygon
        return [(p[i], p[(i + 1) % len(p)]) for i in range(len(p))]

    def area(self) -> float:
        p = self.polygon
        return 0.5 * sum(p[i][0] * p[(i + 1) % len(p)][1] - p[(i + 1) % len(p)][0] * p[i][1] for i in range(len(p)))

    def describe(self) -> str:
        if self.is_box:
            (x0, y0), _, (x1, y1), _ = self.polygon
            return f"box x [{x0:g}, {x1:g}] m, y [{y0:g}, {y1:g}] m"
        return f"polygon of {len(self.polygon)} vertices"

    def contains(self, x: float, y: float) -> bool:
        """Inside or on the boundary (even-odd rule)."""
        if self.clearance(x, y) < 1e-9:
            return True
        inside = False
        for (x1, y1), (x2, y2) in self.edges():
            if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
                inside = not inside
        return inside

    def clearance(self, x: float, y: float) -> float:
        """Distance to the nearest edge, m."""
        return min(_point_segment_distance((x, y), a, b) for a, b in self.edges())

    # -- checks: '' if fine, else the reason ----------------------------------------
    def altitude_violation(self, z: float) -> str:
        if z < self.min_altitude:
            return f"altitude {z:g} m is below the geofence floor {self.min_altitude:g} m"
        if z > self.max_altitude:
            return f"altitude {z:g} m is above the geofence ceiling {self.max_altitude:g} m"
        return ""

    def point_violation(self, x: float, y: float, what: str = "the point") -> str:
        if not self.contains(x, y):
            return f"{what} {fmt_point(x, y)} m is outside the geofence ({self.describe()})"
        return ""

    def circle_violation(self, cx: float, cy: float, r: float, what: str = "the circle") -> str:
        why = self.point_violation(cx, cy, f"the centre of {what}")
        if why:
            return why
        c = self.clearance(cx, cy)
        if c < r:
            return (
                f"{what} (radius {r:.0f} m about {fmt_point(cx, cy)} m) leaves the geofence "
                f"({self.describe()}): the centre is {c:.0f} m from its edge"
            )
        return ""

    def path_violation(self, p: Sequence[float], q: Sequence[float]) -> str:
        """'' if the straight path p -> q (xy) stays inside; checked only from a start inside the fence.

        Exact for a simple polygon: the path is cut at every edge crossing and
        the middle of each piece is tested.
        """
        if not self.contains(p[0], p[1]):
            return ""  # outside already: the vehicle may fly back in (the target itself is checked on its own)
        dx, dy = q[0] - p[0], q[1] - p[1]
        cuts = {0.0, 1.0}
        for (ax, ay), (bx, by) in self.edges():
            ex, ey = bx - ax, by - ay
            den = dx * ey - dy * ex
            if abs(den) < 1e-12:
                continue  # parallel: a collinear overlap lies on the boundary, which counts as inside
            t = ((ax - p[0]) * ey - (ay - p[1]) * ex) / den
            u = ((ax - p[0]) * dy - (ay - p[1]) * dx) / den
            if 0.0 <= t <= 1.0 and -1e-9 <= u <= 1.0 + 1e-9:
                cuts.add(t)
        ts = sorted(cuts)
        for a, b in zip(ts, ts[1:], strict=False):
            m = 0.5 * (a + b)
            if not self.contains(p[0] + m * dx, p[1] + m * dy):
                return (
                    f"the straight path from {fmt_point(p[0], p[1])} m to {fmt_point(q[0], q[1])} m "
                    f"leaves the geofence ({self.describe()})"
                )
        return ""
