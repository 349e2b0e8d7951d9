"""Order a take-off through level 1 and wait until the vehicle is up (scripts/mixed_team_sitl.sh).

    python scripts/mixed_team_sitl_takeoff.py VEHICLE ALTITUDE [TIMEOUT_S]

Retries the order while level 1 refuses it for a passing reason: it does not know the vehicle yet (no
autopilot/status type, no state: the SITL's EKF takes about 40 s after start) or the autopilot link is
down (no HEARTBEAT yet, or none for link_timeout s on a loaded machine) -- every such refusal says
"retry". Each refusal is printed once. Exits 0 once /VEHICLE/state is within 2 m of ALTITUDE, 1 on
a refusal for another reason or after TIMEOUT_S (default 240).
"""

from __future__ import annotations

import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy

from uav_level1_vehicle.core.vehicle_control import refusal_passes
from uav_team_msgs.msg import VehicleState
from uav_team_msgs.srv import VehicleCommand


def main() -> int:
    vid, alt = sys.argv[1], float(sys.argv[2])
    timeout = float(sys.argv[3]) if len(sys.argv) > 3 else 240.0
    rclpy.init()
    node = rclpy.create_node("takeoff_" + vid)
    z = {"v": float("nan")}
    qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    node.create_subscription(VehicleState, f"/{vid}/state", lambda m: z.update(v=m.pose.position.z), qos)
    cli = node.create_client(VehicleCommand, f"/{vid}/vehicle_control/command")
    end = time.monotonic() + timeout
    accepted = False
    seen: set[str] = set()
    while time.monotonic() < end:
        if not accepted and cli.wait_for_service(timeout_sec=1.0):
            fut = cli.call_async(VehicleCommand.Request(order="takeoff", altitude=alt))
            rclpy.spin_until_future_complete(node, fut, timeout_sec=10.0)
            res = fut.result()
            if res is not None and res.accepted:
                accepted = True
                print(f"{vid}: takeoff accepted: {res.message}", flush=True)
            elif res is not None and not refusal_passes(res.message):
                print(f"{vid}: takeoff refused: {res.message}", file=sys.stderr)
                return 1
            elif res is not None and res.message not in seen:
                seen.add(res.message)
                print(f"{vid}: takeoff refused for now, retrying: {res.message}", flush=True)
        rclpy.spin_once(node, timeout_sec=0.5)
        if accepted and abs(z["v"] - alt) < 2.0:
            print(f"{vid}: at {z['v']:.1f} m", flush=True)
            return 0
    print(f"{vid}: not at {alt:g} m after {timeout:g} s (z = {z['v']:.1f} m)", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
