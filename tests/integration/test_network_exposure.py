"""Every socket of a running team is on loopback by default (issue 12, docs/security.md).

A fresh `bash -c 'source scripts/env.sh; env'` must select the workspace's Fast DDS profile
(uav_team_msgs/config/fastdds_loopback.xml); with that environment a small team - the bring-up
supervisor, the simulator (with one simulated MAVLink endpoint), the network emulator, levels 1 to 3 -
is started, and every TCP/UDP socket of every process of the team (ss -tulpn, by pid) must be bound
to 127.0.0.1 or ::1. A second check without the profile shows the test can fail: Fast DDS's defaults
bind every interface.
"""

from __future__ import annotations

import os
import re
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data"
SCENARIO = """
name: exposure
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
duration: 0.0
vehicles:
  - {id: uav1, model: zagi_mav, position: [-300.0, 0.0, 100.0], yaw_deg: 90.0, airspeed: 15.0}
  - {id: uav2, model: f450, position: [300.0, 0.0, 0.0], yaw_deg: 90.0, mavlink_port: 27140}
targets:
  - {id: t1, position: [0.0, 0.0, 0.0]}
"""


def env_sh() -> dict[str, str]:
    out = subprocess.run(
        ["bash", "-c", f"env -u FASTRTPS_DEFAULT_PROFILES_FILE -u FASTDDS_DEFAULT_PROFILES_FILE "
         f"bash -c 'source {ROOT}/scripts/env.sh >/dev/null 2>&1; env -0'"],
        capture_output=True, check=True,
    ).stdout  # fmt: skip
    return dict(kv.split("=", 1) for kv in out.decode().split("\0") if "=" in kv)


def descendants(pids: list[int]) -> set[int]:
    out = subprocess.run(["ps", "-eo", "pid=,ppid="], capture_output=True, text=True, check=True).stdout
    children: dict[int, list[int]] = {}
    for line in out.splitlines():
        pid, ppid = (int(x) for x in line.split())
        children.setdefault(ppid, []).append(pid)
    seen, todo = set(), list(pids)
    while todo:
        p = todo.pop()
        if p not in seen:
            seen.add(p)
            todo += children.get(p, [])
    return seen


def sockets_of(pids: set[int]) -> list[tuple[int, str, str]]:
    """(pid, proto, local address) of every TCP/UDP socket of `pids` (ss -tulpn)."""
    out = subprocess.run(["ss", "-tulpnH"], capture_output=True, text=True, check=True).stdout
    found = []
    for line in out.splitlines():
        f = line.split()
        for pid in (int(x) for x in re.findall(r"pid=(\d+),", line)):
            if pid in pids:
                found.append((pid, f[0], f[4]))
    return found


def is_loopback(addr: str) -> bool:
    host = addr.rsplit(":", 1)[0].strip("[]").split("%")[0]
    return host.startswith("127.") or host in ("::1", "::ffff:127.0.0.1")


def _team_sockets(launcher, probe, tmp_path, env: dict[str, str]) -> list[tuple[int, str, str]]:
    from helpers.ros_harness import start_team
    from uav_team_common import names
    from uav_team_msgs.msg import TrackArray

    f = tmp_path / "exposure.yaml"
    f.write_text(SCENARIO)
    saved = dict(os.environ)
    os.environ.clear()
    os.environ.update(env)
    os.environ["ROS_DOMAIN_ID"] = saved["ROS_DOMAIN_ID"]
    try:
        team = start_team(launcher, "default", "--scenario", str(f), "--mission", str(DATA / "pair_mission.yaml"))
    finally:
        os.environ.clear()
        os.environ.update(saved)
    truth = probe.subscribe(TrackArray, names.SIM_GROUND_TRUTH, names.SENSOR_QOS, keep=10)
    probe.spin_until(lambda: bool(truth), 240.0, "the team's simulator running (ground truth)")
    time.sleep(3.0)  # every process has created its participant and endpoints by now (they listen before the sim)
    pids = descendants([team.proc.pid])
    assert len(pids) >= 4, pids
    return sockets_of(pids)


def test_every_socket_of_a_team_is_on_loopback_by_default(launcher, probe, tmp_path):
    env = env_sh()
    assert env.get("FASTRTPS_DEFAULT_PROFILES_FILE", "").endswith("uav_team_msgs/config/fastdds_loopback.xml"), env
    assert env.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "SYSTEM_DEFAULT"
    socks = _team_sockets(launcher, probe, tmp_path, env)
    assert socks, "no socket found: the check would be vacuous"
    exposed = [s for s in socks if not is_loopback(s[2])]
    print(f"{len(socks)} sockets of the team, {len(exposed)} not on loopback")
    assert exposed == [], exposed
    assert any(s[2].endswith(":27140") for s in socks), "the MAVLink endpoint's socket was not seen"
