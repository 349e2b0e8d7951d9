#!/usr/bin/env python3
"""Benchmark of the boundary check every subscription runs (uav_team_common/validate.check_message).

Prints, per message type and size, the CPU microseconds of one check (``time.process_time`` over
many calls: this process only, little distorted by the machine's load), beside the CPU cost of
serializing and deserializing the same message with rclpy's own C serializer (what the middleware
spends on every delivery anyway): the ratio of the two says what the check adds per message. Then
a per-vehicle estimate for the team's hot paths, from stated rates and subscriber counts, as CPU
seconds per simulated second. No assertions: the figures are the output.

    python scripts/bench_validate.py            # every case, 2000 calls each
    python scripts/bench_validate.py --calls 200 --team 50
"""

from __future__ import annotations

import argparse
import os
import time

from rclpy.serialization import deserialize_message, serialize_message

from uav_team_common import validate as V
from uav_team_msgs.msg import (
    AutopilotSetpoint,
    Bearing,
    BearingArray,
    Detection,
    DetectionArray,
    GuidanceCommand,
    Neighbor,
    NeighborTable,
    Track,
    TrackArray,
    VehicleState,
)


def _cpu_per_call(fn, calls: int) -> float:
    fn()  # warm: the check's per-class plan is built once
    c0 = time.process_time()
    for _ in range(calls):
        fn()
    return (time.process_time() - c0) / calls


def _state() -> VehicleState:
    m = VehicleState(vehicle_id="uav1")
    m.header.stamp.sec = 100
    m.pose.position.x, m.pose.position.y, m.pose.position.z = 10.0, 20.0, 60.0
    return m


def _bearings(n: int) -> BearingArray:
    return BearingArray(vehicle_id="uav1", bearings=[Bearing(source_id=f"uav{i}", bearing=0.5) for i in range(n)])


_COV = [4.0, 0.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 9.0]  # m^2: a 2 m / 3 m (1-sigma) position


def _detections(n: int) -> DetectionArray:
    return DetectionArray(detections=[Detection(object_id=f"d{i}", position_covariance=_COV) for i in range(n)])


def _tracks(n: int) -> TrackArray:
    return TrackArray(tracks=[Track(track_id=f"uav{i}", position_covariance=_COV) for i in range(n)])


def _neighbors(n: int) -> NeighborTable:
    return NeighborTable(neighbors=[Neighbor(vehicle_id=f"uav{i}") for i in range(n)])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--calls", type=int, default=2000, help="calls per case (default 2000)")
    ap.add_argument("--team", type=int, default=5, help="team size of the per-vehicle estimate (default 5)")
    a = ap.parse_args()
    if a.calls < 1 or not 1 <= a.team <= 1000:
        ap.error("--calls must be at least 1 and --team within 1..1000")
    la = os.getloadavg()
    print(f"# bench_validate: {os.cpu_count()} CPUs, load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}, {a.calls} calls")
    cases = [
        ("VehicleState", _state()),
        ("GuidanceCommand", GuidanceCommand()),
        ("AutopilotSetpoint", AutopilotSetpoint()),
        ("BearingArray x5", _bearings(5)),
        ("BearingArray x50", _bearings(50)),
        ("DetectionArray x5", _detections(5)),
        ("DetectionArray x50", _detections(50)),
        ("TrackArray x5", _tracks(5)),
        ("TrackArray x50", _tracks(50)),
        ("NeighborTable x5", _neighbors(5)),
        ("NeighborTable x50", _neighbors(50)),
    ]
    print(f"{'message':<20} {'check us':>9} {'ser+deser us':>13} {'ratio':>6}")
    cost = {}
    for name, msg in cases:
        check = _cpu_per_call(lambda m=msg: V.check_message(m), a.calls)
        raw = serialize_message(msg)
        cls = type(msg)
        wire = _cpu_per_call(lambda m=msg, r=raw, t=cls: (serialize_message(m), deserialize_message(r, t)), a.calls)
        cost[name] = check
        print(f"{name:<20} {check * 1e6:>9.1f} {wire * 1e6:>13.1f} {check / wire:>6.2f}")
    # the hot paths per vehicle: rates of the default team, subscriber counts from the agents' code
    n = a.team
    tracks, detections = _tracks(n), _detections(n)
    per_n = {
        "tracks": _cpu_per_call(lambda: V.check_message(tracks), a.calls),
        "detections": _cpu_per_call(lambda: V.check_message(detections), a.calls),
    }
    paths = [
        (cost["VehicleState"], 50.0, 8, "state, own: vehicle control, communication, five level-2 agents, global SA"),
        (cost["AutopilotSetpoint"], 50.0, 1, "autopilot/setpoint: the simulator or bridge"),
        (cost["GuidanceCommand"], 10.0, 2, "guidance: formation -> avoidance -> vehicle control"),
        (cost["BearingArray x5"], 10.0, 1, "sensing/bearings: formation control"),
        (per_n["detections"], 10.0, 2, f"sensing/detections, {n} objects: local SA, avoidance"),
        (per_n["tracks"], 10.0, 1.0 / n, f"/sim/ground_truth, {n} tracks: once per level-1 process of {n} vehicles"),
    ]
    total = 0.0
    print(f"\n# per vehicle, team of {n} (check cost x rate x subscriptions)")
    for c1, hz, subs, what in paths:
        c = c1 * hz * subs
        total += c
        print(f"{c1 * 1e6:8.1f} us x {hz:>3.0f} Hz x {subs:5.2f} = {c * 1e3:7.3f} ms CPU per simulated s  {what}")
    print(f"total {total * 1e3:.3f} ms CPU per simulated s per vehicle ({total:.4f} CPU-s/s)")
    la = os.getloadavg()
    print(f"# load average at the end {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
