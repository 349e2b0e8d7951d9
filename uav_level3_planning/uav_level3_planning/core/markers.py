"""The team's live view as plain marker specs (no rclpy): vehicles, tracks, routes, zones, targets, rings.

`build_scene` turns what the view agent knows (plain views of VehicleState,
TrackArray, TeamPlan, the mission's zones and targets) into a list of `Mk`
specs, one per RViz / Foxglove marker, in the ENU `map` frame (REP 103/105).
`MarkerBook` keeps every marker's id stable across updates (namespace + key ->
id) and says which markers disappeared, so the node sends DELETE for them:
a vehicle lost from the picture, a task gone from the plan, a dropped track.

Namespaces (RViz shows them as a tree; each can be switched off):
``vehicles`` (a box per vehicle along its heading; grey when its state is older
than `stale_after`), ``vehicle_labels`` (id, speed, "GPS lost" / "stale"),
``tracks`` (fused tracks, sphere of 1-sigma size, ids as text), ``routes``
(each task's planned route, one colour per vehicle), ``zones`` (no-fly red,
hazard orange: prisms as line loops at floor and ceiling, circles as
cylinders), ``buildings`` (grey boxes/prisms), ``targets`` (mission targets:
last report or estimate), ``formation`` (the ring of a circular formation,
about the fused track of its target when there is one, else the planned
centre).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

# visualization_msgs/Marker type codes (the message's constants; kept here so this core needs no ROS).
ARROW, CUBE, SPHERE, CYLINDER, LINE_STRIP, LINE_LIST = 0, 1, 2, 3, 4, 5
TEXT_VIEW_FACING = 9

Color = tuple[float, float, float, float]  # r, g, b, a in [0, 1]

#: One colour per vehicle, in the order vehicles are first seen (colour-blind safe, Okabe-Ito).
PALETTE: tuple[Color, ...] = (
    (0.0, 0.45, 0.70, 1.0),
    (0.90, 0.62, 0.0, 1.0),
    (0.0, 0.62, 0.45, 1.0),
    (0.80, 0.47, 0.65, 1.0),
    (0.34, 0.71, 0.91, 1.0),
    (0.84, 0.37, 0.0, 1.0),
    (0.94, 0.89, 0.26, 1.0),
)
STALE: Color = (0.5, 0.5, 0.5, 0.6)
NO_FLY: Color = (0.85, 0.1, 0.1, 0.9)
HAZARD: Color = (1.0, 0.55, 0.0, 0.9)
BUILDING: Color = (0.55, 0.55, 0.6, 0.8)
TRACK: Color = (0.8, 0.0, 0.8, 0.8)
TARGET: Color = (0.9, 0.0, 0.0, 1.0)
RING: Color = (0.1, 0.8, 0.2, 0.9)
TEXT: Color = (1.0, 1.0, 1.0, 1.0)


@dataclass(frozen=True)
class VehicleView:
    vehicle_id: str
    x: float  # m, ENU map
    y: float
    z: float
    yaw: float  # rad, ENU, CCW from east
    speed: float = 0.0  # m/s, ground speed
    gps_valid: bool = True
    stamp: float = 0.0  # s, when the state was measured (the view agent's clock)


@dataclass(frozen=True)
class TrackView:
    track_id: str
    x: float
    y: float
    z: float
    sigma: float  # m, 1-sigma horizontal position uncertainty
    sources: int = 0


@dataclass(frozen=True)
class RouteView:
    vehicle_id: str
    task_id: str
    points: tuple[tuple[float, float, float], ...]


@dataclass(frozen=True)
class ZoneView:
    zone_id: str
    kind: str  # "no_fly" | "hazard" | "building"
    polygon: tuple[tuple[float, float], ...] = ()  # empty: a circle of `radius` about `center`
    center: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.0
    floor: float = 0.0
    ceiling: float = 100.0


@dataclass(frozen=True)
class TargetView:
    target_id: str
    x: float
    y: float
    localized: bool = False


@dataclass(frozen=True)
class RingView:
    """A circular formation: radius about a centre (the target's fused track when known)."""

    formation_id: str
    target_id: str
    center: tuple[float, float]
    radius: float
    altitude: float = 0.0


@dataclass
class Mk:
    """One marker, as visualization_msgs/Marker says it (frame `map`, pose = position + yaw)."""

    ns: str
    key: str
    type: int
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw: float = 0.0
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    color: Color = TEXT
    points: list[tuple[float, float, float]] = field(default_factory=list)
    text: str = ""
    id: int = -1  # set by MarkerBook


@dataclass(frozen=True)
class SceneConfig:
    vehicle_size: float = 6.0  # m, length of the vehicle box (exaggerated so it shows at district scale)
    stale_after: float = 2.0  # s without a state: the vehicle is drawn grey and labelled stale
    line_width: float = 1.5  # m
    ring_segments: int = 72
    track_min_size: float = 3.0  # m, smallest track sphere

    def validate(self) -> None:
        for name in ("vehicle_size", "stale_after", "line_width", "track_min_size"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v}")
        if not 8 <= self.ring_segments <= 1000:
            raise ValueError(f"ring_segments must be in [8, 1000], got {self.ring_segments}")


def _finite(*vals: float) -> bool:
    return all(math.isfinite(v) for v in vals)


def vehicle_color(index: int) -> Color:
    return PALETTE[index % len(PALETTE)]


def circle(cx: float, cy: float, r: float, z: float, n: int) -> list[tuple[float, float, float]]:
    """A closed polyline of n segments."""
    return [(cx + r * math.cos(2 * math.pi * k / n), cy + r * math.sin(2 * math.pi * k / n), z) for k in range(n + 1)]


def _zone_markers(z: ZoneView, cfg: SceneConfig) -> list[Mk]:
    ns = "buildings" if z.kind == "building" else "zones"
    color = {"no_fly": NO_FLY, "hazard": HAZARD}.get(z.kind, BUILDING)
    height = max(z.ceiling - z.floor, 0.1)
    out: list[Mk] = []
    if z.polygon:
        pts = [p for p in z.polygon if _finite(*p)]
        if len(pts) < 3:
            return []
        if z.kind == "building":  # a prism: the outline at floor and roof plus the vertical edges
            lines: list[tuple[float, float, float]] = []
            ring = pts + pts[:1]
            for (ax, ay), (bx, by) in zip(ring, ring[1:], strict=False):
                for h in (z.floor, z.ceiling):
                    lines += [(ax, ay, h), (bx, by, h)]
                lines += [(ax, ay, z.floor), (ax, ay, z.ceiling)]
            out.append(Mk(ns, z.zone_id, LINE_LIST, scale=(cfg.line_width, 0, 0), color=color, points=lines))
        else:
            for level, h in (("floor", z.floor), ("ceiling", z.ceiling)):
                loop = [(x, y, h) for x, y in pts + pts[:1]]
                out.append(
                    Mk(ns, f"{z.zone_id}/{level}", LINE_STRIP, scale=(cfg.line_width, 0, 0), color=color, points=loop)
                )
        cx = sum(p[0] for p in pts) / len(pts)
        cy = sum(p[1] for p in pts) / len(pts)
    else:
        cx, cy = z.center
        if not (_finite(cx, cy, z.radius) and z.radius > 0):
            return []
        faded = (color[0], color[1], color[2], 0.25)
        out.append(
            Mk(
                ns,
                z.zone_id,
                CYLINDER,
                position=(cx, cy, z.floor + height / 2),
                scale=(2 * z.radius, 2 * z.radius, height),
                color=faded,
            )  # fmt: skip
        )
    label = f"{z.zone_id} ({z.kind.replace('_', '-')})"
    out.append(Mk(f"{ns}_labels", z.zone_id, TEXT_VIEW_FACING, position=(cx, cy, z.ceiling + 5), scale=(0, 0, 8),
                  color=TEXT, text=label))  # fmt: skip
    return out


def build_scene(
    now: float,
    vehicles: Sequence[VehicleView],
    tracks: Sequence[TrackView] = (),
    routes: Sequence[RouteView] = (),
    zones: Sequence[ZoneView] = (),
    targets: Sequence[TargetView] = (),
    rings: Sequence[RingView] = (),
    colors: dict[str, int] | None = None,
    cfg: SceneConfig = SceneConfig(),
) -> list[Mk]:
    """Every marker of the scene at time `now` (s, the clock the vehicle stamps are on).

    `colors` maps vehicle id -> palette index (kept by the caller so a vehicle keeps
    its colour); vehicles not in it get the next free index. Non-finite inputs are
    left out (the caller logs them), never drawn at the origin.
    """
    colors = {} if colors is None else colors
    out: list[Mk] = []
    for v in vehicles:
        if v.vehicle_id not in colors:
            colors[v.vehicle_id] = len(colors)
    for v in vehicles:
        if not _finite(v.x, v.y, v.z, v.yaw):
            continue
        stale = now - v.stamp > cfg.stale_after
        color = STALE if stale else vehicle_color(colors[v.vehicle_id])
        s = cfg.vehicle_size
        out.append(Mk("vehicles", v.vehicle_id, CUBE, (v.x, v.y, v.z), v.yaw, (s, s / 2, s / 4), color))
        notes = [f"{v.speed:.0f} m/s"] if math.isfinite(v.speed) else []
        if not v.gps_valid:
            notes.append("GPS lost")
        if stale:
            notes.append(f"stale {now - v.stamp:.0f} s")
        out.append(Mk("vehicle_labels", v.vehicle_id, TEXT_VIEW_FACING, (v.x, v.y, v.z + s), 0.0, (0, 0, s),
                      TEXT, text=f"{v.vehicle_id} {' '.join(notes)}".strip()))  # fmt: skip
    for t in tracks:
        if not _finite(t.x, t.y, t.z):
            continue
        d = max(2 * t.sigma if math.isfinite(t.sigma) else 0.0, cfg.track_min_size)
        out.append(Mk("tracks", t.track_id, SPHERE, (t.x, t.y, t.z), 0.0, (d, d, d), TRACK))
        out.append(Mk("track_labels", t.track_id, TEXT_VIEW_FACING, (t.x, t.y, t.z + d + 3), 0.0, (0, 0, 6), TEXT,
                      text=f"{t.track_id} ±{t.sigma:.1f} m ({t.sources})"))  # fmt: skip
    for r in routes:
        pts = [p for p in r.points if _finite(*p)]
        if len(pts) < 2:
            continue
        idx = colors.setdefault(r.vehicle_id, len(colors))
        out.append(Mk("routes", f"{r.vehicle_id}/{r.task_id}", LINE_STRIP, scale=(cfg.line_width, 0, 0),
                      color=vehicle_color(idx), points=pts))  # fmt: skip
    for z in zones:
        out += _zone_markers(z, cfg)
    for g in targets:
        if not _finite(g.x, g.y):
            continue
        out.append(Mk("targets", g.target_id, CYLINDER, (g.x, g.y, 1.0), 0.0, (4, 4, 2), TARGET))
        out.append(Mk("target_labels", g.target_id, TEXT_VIEW_FACING, (g.x, g.y, 8.0), 0.0, (0, 0, 6), TEXT,
                      text=f"{g.target_id}{' (localized)' if g.localized else ''}"))  # fmt: skip
    for ring in rings:
        cx, cy = ring.center
        if not (_finite(cx, cy, ring.radius, ring.altitude) and ring.radius > 0):
            continue
        out.append(Mk("formation", ring.formation_id, LINE_STRIP, scale=(cfg.line_width, 0, 0), color=RING,
                      points=circle(cx, cy, ring.radius, ring.altitude, cfg.ring_segments)))  # fmt: skip
    return out


class MarkerBook:
    """Stable marker ids per (ns, key), and the markers of the last update that are gone now."""

    def __init__(self) -> None:
        self._ids: dict[tuple[str, str], int] = {}
        self._shown: set[tuple[str, str]] = set()

    def assign(self, markers: Iterable[Mk]) -> tuple[list[Mk], list[tuple[str, int]]]:
        """(markers with their ids, [(ns, id) to delete]); a duplicate (ns, key) is a ValueError."""
        out = []
        now: set[tuple[str, str]] = set()
        for m in markers:
            k = (m.ns, m.key)
            if k in now:
                raise ValueError(f"two markers with namespace {m.ns!r} and key {m.key!r}")
            now.add(k)
            if k not in self._ids:
                self._ids[k] = sum(1 for ns, _ in self._ids if ns == m.ns)
            m.id = self._ids[k]
            out.append(m)
        gone = sorted((ns, self._ids[(ns, key)]) for ns, key in self._shown - now)
        self._shown = now
        return out, gone


def ring_center(planned: tuple[float, float], target_id: str, tracks: Sequence[TrackView]) -> tuple[float, float]:
    """Where a ring is drawn: the fused track of its target if there is a finite one, else the planned centre."""
    for t in tracks:
        if t.track_id == target_id and target_id and _finite(t.x, t.y):
            return (t.x, t.y)
    return planned
