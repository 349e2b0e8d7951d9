"""How a scenario's targets and obstacles move: static, constant velocity, waypoints, or a circle.

A :class:`Motion` is a pure function of the simulated time: ``at(t) -> (position, velocity)``
(m and m/s, ENU). Kinds:

* ``constant``: ``p(t) = p0 + v t`` (``v = 0``: static);
* ``waypoints``: from the start position through the waypoints in order at constant
  ``speed``; at the end it stays at the last point (velocity 0), or with ``loop`` flies back
  to the start and round again;
* ``circle``: around ``center`` (the circle's plane is horizontal, at the centre's height)
  at ``radius`` and ``speed``, counter-clockwise unless ``clockwise``; it starts at the
  point of the circle in the direction of the start position from the centre.

Pure numpy: no rclpy, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

KINDS = ("constant", "waypoints", "circle")


@dataclass(frozen=True)
class Motion:
    kind: str
    start: tuple[float, float, float]  # m, ENU, the position at t = 0 (circle: its direction from the centre)
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s, constant
    waypoints: tuple[tuple[float, float, float], ...] = ()  # m, ENU
    speed: float = 0.0  # m/s, waypoints and circle
    loop: bool = False  # waypoints: back to the start and round again
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m, circle
    radius: float = 0.0  # m, circle
    clockwise: bool = False  # circle

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"motion kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if self.kind != "constant" and not (math.isfinite(self.speed) and self.speed > 0.0):
            raise ValueError(f"a {self.kind} motion needs a speed > 0 m/s, got {self.speed!r}")
        if self.kind == "waypoints" and not self.waypoints:
            raise ValueError("a waypoints motion needs at least one waypoint")
        if self.kind == "circle" and not (math.isfinite(self.radius) and self.radius > 0.0):
            raise ValueError(f"a circle motion needs a radius > 0 m, got {self.radius!r}")
        if self.kind == "waypoints":
            pts = np.array([self.start, *self.waypoints], dtype=float)
            if self.loop:
                pts = np.vstack([pts, pts[:1]])
            seg = np.diff(pts, axis=0)
            length = np.linalg.norm(seg, axis=1)
            object.__setattr__(self, "_pts", pts)
            object.__setattr__(self, "_seg", seg)
            object.__setattr__(self, "_len", length)
            object.__setattr__(self, "_cum", np.concatenate([[0.0], np.cumsum(length)]))

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), velocity (3,)) at simulated time t >= 0."""
        if self.kind == "constant":
            v = np.array(self.velocity, dtype=float)
            return np.array(self.start, dtype=float) + v * t, v
        if self.kind == "circle":
            c = np.array(self.center, dtype=float)
            d = np.array(self.start, dtype=float)[:2] - c[:2]
            phi0 = math.atan2(d[1], d[0]) if np.hypot(d[0], d[1]) > 0.0 else 0.0
            sense = -1.0 if self.clockwise else 1.0
            omega = sense * self.speed / self.radius
            phi = phi0 + omega * t
            pos = c + self.radius * np.array([math.cos(phi), math.sin(phi), 0.0])
            vel = self.radius * omega * np.array([-math.sin(phi), math.cos(phi), 0.0])
            return pos, vel
        cum, total = self._cum, float(self._cum[-1])  # type: ignore[attr-defined]
        s = self.speed * t
        if total <= 0.0:
            return self._pts[0].copy(), np.zeros(3)  # type: ignore[attr-defined]
        if self.loop:
            s = math.fmod(s, total)
        elif s >= total:
            return self._pts[-1].copy(), np.zeros(3)  # type: ignore[attr-defined]
        k = int(np.searchsorted(cum, s, side="right") - 1)
        k = min(max(k, 0), len(self._len) - 1)  # type: ignore[attr-defined]
        while self._len[k] <= 0.0 and k + 1 < len(self._len):  # type: ignore[attr-defined]
            k += 1  # a repeated point: no time spent there
        u = self._seg[k] / self._len[k]  # type: ignore[attr-defined]
        return self._pts[k] + u * (s - cum[k]), u * self.speed  # type: ignore[attr-defined]
