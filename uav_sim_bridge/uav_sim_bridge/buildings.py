"""Urban buildings as boxes, and the ground: what a simulated vehicle can fly into.

A :class:`Building` is a box standing on the ground (z = 0 of the map frame, the scenario
origin's height): footprint centre ``(x, y)``, size ``(dx, dy)`` along its own axes, rotated
``yaw`` (rad, CCW from east), ``height`` m. :func:`collisions` says which vehicles are inside
a building or below the ground. The simulator reports such collisions; its sensors do not
see buildings yet (a box is not the sphere a detection or a track describes): the planner
keeps out of them from the mission's own building list.

Pure numpy: no rclpy, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class Building:
    id: str
    center: tuple[float, float]  # m, ENU footprint centre
    size: tuple[float, float]  # m, along its own x and y
    height: float  # m above the ground
    yaw: float = 0.0  # rad, ENU

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in (*self.center, *self.size, self.height, self.yaw)):
            raise ValueError(f"building {self.id!r}: every number must be finite")
        if min(self.size) <= 0.0 or self.height <= 0.0:
            raise ValueError(f"building {self.id!r}: size and height must be > 0 m, got {self.size}, {self.height}")

    def local(self, points: ArrayLike) -> np.ndarray:
        """(N, 2) horizontal positions in the building's own axes."""
        p = np.atleast_2d(np.asarray(points, dtype=float))[:, :2] - np.array(self.center)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.column_stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1]])

    def contains(self, points: ArrayLike) -> np.ndarray:
        """(N,) bool: inside the box (ENU points, (N, 3))."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        q = self.local(pts)
        return (
            (np.abs(q[:, 0]) <= self.size[0] / 2)
            & (np.abs(q[:, 1]) <= self.size[1] / 2)
            & (pts[:, 2] >= 0.0)
            & (pts[:, 2] <= self.height)
        )


def collisions(
    ids: list[str], positions: ArrayLike, buildings: tuple[Building, ...], ground: float = 0.0
) -> dict[str, str]:
    """{vehicle id: what it is in} for every vehicle inside a building ("building <id>") or below `ground` ("ground")."""
    pts = np.atleast_2d(np.asarray(positions, dtype=float)).reshape(-1, 3)
    out: dict[str, str] = {}
    for b in buildings:
        for i in np.flatnonzero(b.contains(pts)):
            out.setdefault(ids[i], f"building {b.id}")
    for i in np.flatnonzero(pts[:, 2] < ground):
        out.setdefault(ids[i], "ground")
    return out
