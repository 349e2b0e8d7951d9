"""Detection sensor model (sensing agent core): obstacles, targets and vehicles within range.

An omnidirectional detector (a radar- or vision-like sensor) of range
``max_range`` (3-D distance). One *scan* sees the objects of the world:

* each object within range is detected with probability ``1 - miss_probability``
  (independent misses, one draw per object per scan);
* the detection measures the object's position **relative** to the vehicle,
  with white Gaussian noise ``position_sigma`` per axis, and reports it in the
  map frame through the vehicle's own position *estimate* (as a real sensor
  would: the map position of a detection inherits the vehicle's own navigation
  error, so that relative geometry - what separation and closest approach need -
  is only as bad as the sensor);
* velocity: the object's ground velocity with noise ``velocity_sigma`` per axis
  (a Doppler-like measurement; consumers may ignore it);
* a scan holds a false alarm with probability ``false_alarm_probability``: a
  detection of class UNKNOWN, no id, NaN velocity, uniformly distributed in the
  sensor's sphere.

Range and bearing (CCW from the vehicle's heading, in [0, 2 pi), the
convention of `bearings`) are those of the measured relative position.
Pure numpy: no rclpy, no global state; pass a seeded Generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from uav_level1_vehicle.core.bearings import wrap_2pi

CLASS_UNKNOWN = 0  # Detection.CLASS_UNKNOWN: what a false alarm is labelled


@dataclass(frozen=True)
class DetectorModel:
    max_range: float = 150.0  # m, 3-D
    miss_probability: float = 0.0  # per object in range, per scan
    false_alarm_probability: float = 0.0  # per scan
    position_sigma: float = 1.0  # m, per axis, of the relative position
    velocity_sigma: float = 0.3  # m/s, per axis

    def validate(self) -> None:
        if not (self.max_range >= 0.0):  # also rejects NaN; inf allowed
            raise ValueError(f"max_range must be >= 0 m, got {self.max_range!r}")
        for name in ("miss_probability", "false_alarm_probability"):
            v = getattr(self, name)
            if not (0.0 <= v <= 1.0):
                raise ValueError(f"{name} must be a probability in [0, 1], got {v!r}")
        if self.false_alarm_probability > 0.0 and not math.isfinite(self.max_range):
            raise ValueError("false alarms need a finite max_range (they are drawn inside the sensor's sphere)")
        for name in ("position_sigma", "velocity_sigma"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")


@dataclass(frozen=True)
class WorldObjects:
    """What is out there (ground truth), as arrays over M objects."""

    ids: tuple[str, ...]
    classes: np.ndarray  # (M,) int, Detection.CLASS_*
    positions: np.ndarray  # (M, 3) m, ENU
    velocities: np.ndarray  # (M, 3) m/s, ENU
    radii: np.ndarray  # (M,) m (0 if unknown)

    @staticmethod
    def empty() -> WorldObjects:
        return WorldObjects((), np.zeros(0, dtype=int), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))


@dataclass(frozen=True)
class Detections:
    """One scan's output, as arrays over K detections (false alarms last)."""

    ids: tuple[str, ...]  # ground-truth id, "" for a false alarm
    classes: np.ndarray  # (K,) int
    positions: np.ndarray  # (K, 3) m, ENU map (through the own estimate)
    velocities: np.ndarray  # (K, 3) m/s (NaN for a false alarm)
    ranges: np.ndarray  # (K,) m, of the measured relative position
    bearings: np.ndarray  # (K,) rad, CCW from own heading, [0, 2 pi)
    radii: np.ndarray  # (K,) m
    position_variance: float  # m^2 per axis, of the relative position (the own estimate's comes on top)
    false_alarm: np.ndarray  # (K,) bool (ground truth of the model, for tests)

    def __len__(self) -> int:
        return len(self.ids)


def detect(
    own_true_position: ArrayLike,
    own_yaw: float,
    own_estimated_position: ArrayLike,
    world: WorldObjects,
    model: DetectorModel,
    rng: np.random.Generator,
) -> Detections:
    """One scan of the detector from a vehicle at `own_true_position` heading `own_yaw` (rad, ENU)."""
    p_true = np.asarray(own_true_position, dtype=float).reshape(3)
    p_est = np.asarray(own_estimated_position, dtype=float).reshape(3)
    rel = world.positions.reshape(-1, 3) - p_true
    dist = np.linalg.norm(rel, axis=1)
    seen = dist <= model.max_range
    if model.miss_probability > 0.0:
        seen &= rng.random(len(dist)) >= model.miss_probability
    idx = np.flatnonzero(seen)
    rel_m = rel[idx]
    vel = world.velocities.reshape(-1, 3)[idx].astype(float)
    if model.position_sigma > 0.0:
        rel_m = rel_m + rng.normal(0.0, model.position_sigma, rel_m.shape)
    if model.velocity_sigma > 0.0:
        vel = vel + rng.normal(0.0, model.velocity_sigma, vel.shape)
    ids = [world.ids[i] for i in idx]
    classes = list(world.classes[idx].astype(int))
    radii = list(world.radii[idx].astype(float))
    fa = [False] * len(idx)
    rel_all, vel_all = [rel_m], [vel]
    if model.false_alarm_probability > 0.0 and rng.random() < model.false_alarm_probability:
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        r = model.max_range * rng.random() ** (1.0 / 3.0)  # uniform in the sphere's volume
        rel_all.append((u * r)[None])
        vel_all.append(np.full((1, 3), np.nan))
        ids.append("")
        classes.append(CLASS_UNKNOWN)
        radii.append(0.0)
        fa.append(True)
    rel_out = np.concatenate(rel_all).reshape(-1, 3)
    return Detections(
        ids=tuple(ids),
        classes=np.array(classes, dtype=int),
        positions=p_est + rel_out,
        velocities=np.concatenate(vel_all).reshape(-1, 3),
        ranges=np.linalg.norm(rel_out, axis=1),
        bearings=wrap_2pi(np.arctan2(rel_out[:, 1], rel_out[:, 0]) - own_yaw),
        radii=np.array(radii, dtype=float),
        position_variance=model.position_sigma**2,
        false_alarm=np.array(fa, dtype=bool),
    )
