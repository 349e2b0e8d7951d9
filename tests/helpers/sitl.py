"""Real ArduPilot SITL for the tests: find the binaries, start and stop instances, watch them independently.

The binaries are looked for in ``$UAV_ARDUPILOT_SITL`` (a directory with ``sitl.sh`` and
``bin/``), else ``../shared/sitl/ardupilot`` beside the project root (what CI has). A test
that needs them calls :func:`sitl_dir_or_skip`.

Instance I serves MAVLink on TCP 5760+10*I (SERIAL0: the bridge's), 5762+10*I (the
test's own :class:`Monitor`) and 5763+10*I; its system id is I+1. ``SITL_SPEEDUP`` runs
the autopilot N times faster than real time (its clock, EKF and failsafes follow).
"""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from uav_level1_vehicle.core.vehicle_control import refusal_passes  # noqa: F401 (the SITL tests' retry rule)

REPO = Path(__file__).resolve().parents[2]
ORIGIN = (47.397742, 8.545594, 488.0)  # the ENU map origin of the SITL tests (home altitude = origin altitude)
ENV_VAR = "UAV_ARDUPILOT_SITL"
HOW_TO_GET = (
    f"no ArduPilot SITL: set {ENV_VAR} to a directory with sitl.sh and bin/arducopter, bin/arduplane "
    "(as ../shared/sitl/ardupilot beside the project; build: ArduPilot ./waf configure --board sitl && ./waf copter plane)"
)


def _usable(d: Path) -> bool:
    return (d / "sitl.sh").is_file() and (d / "bin").is_dir()


def sitl_dir() -> Path | None:
    """The SITL directory: ``$UAV_ARDUPILOT_SITL`` if set, else ../shared/sitl/ardupilot; None if unusable."""
    named = os.environ.get(ENV_VAR, "")
    d = Path(named) if named else REPO.parent / "shared" / "sitl" / "ardupilot"
    return d if _usable(d) else None


def sitl_dir_or_skip() -> Path:
    d = sitl_dir()
    if d is None:
        named = os.environ.get(ENV_VAR, "")
        pytest.skip(f"{ENV_VAR}={named!r} has no sitl.sh and bin/" if named else HOW_TO_GET)
    return d


def port_of(instance: int, serial: int = 0) -> int:
    """TCP port of SERIAL0 (5760+10*I), the monitor port (serial=2: 5762+10*I)."""
    return 5760 + 10 * instance + serial


@dataclass
class SitlProcess:
    """One running SITL instance (its own process group)."""

    vehicle: str
    instance: int
    home: tuple[float, float, float, float]
    run_dir: Path
    speedup: float
    proc: subprocess.Popen
    log: Path
    started: float = field(default_factory=time.monotonic)

    @property
    def port(self) -> int:
        return port_of(self.instance)

    @property
    def monitor_port(self) -> int:
        return port_of(self.instance, 2)

    @property
    def system_id(self) -> int:
        return self.instance + 1

    def alive(self) -> bool:
        return self.proc.poll() is None

    def output(self) -> str:
        try:
            return self.log.read_text(errors="replace")
        except OSError:
            return ""

    def kill(self) -> None:
        """SIGKILL the process group (the autopilot dies at once, as on a power loss)."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass


def start_sitl(
    vehicle: str,
    instance: int,
    home: tuple[float, float, float, float],
    run_dir: Path,
    speedup: float = 1.0,
    extra_parm: Path | None = None,
    wipe: bool = True,
) -> SitlProcess:
    """Start ``vehicle`` (copter, plane, quadplane) as SITL instance ``instance`` at ``home`` (lat, lon, alt AMSL, heading).

    ``wipe`` False restarts an instance in its run directory without sitl.sh's wipe (eeprom.bin kept, as an
    autopilot that reboots keeps its parameters).
    """
    d = sitl_dir_or_skip()
    run_dir = Path(run_dir)
    log = run_dir.parent / f"sitl-{vehicle}-{instance}-{int(time.monotonic() * 1000)}.log"
    env = dict(os.environ, SITL_SPEEDUP=f"{speedup:g}")
    lat, lon, alt, hdg = home
    if wipe:
        cmd = [str(d / "sitl.sh"), vehicle, str(instance), f"{lat:.7f}", f"{lon:.7f}", f"{alt:.2f}", f"{hdg:g}"]
        cmd.append(str(run_dir))
        if extra_parm is not None:
            cmd.append(str(extra_parm))
        cwd = None
    else:  # the binary directly, as sitl.sh runs it, but keeping the run directory
        binary, model, parm = {
            "copter": ("arducopter", "+", "copter.parm"),
            "plane": ("arduplane", "plane", "plane.parm"),
            "quadplane": ("arduplane", "quadplane", "quadplane.parm"),
        }[vehicle]
        defaults = str(d / "params" / parm) + (f",{extra_parm}" if extra_parm is not None else "")
        cmd = [str(d / "bin" / binary), "--model", model, "--speedup", f"{speedup:g}", "--defaults", defaults]
        cmd += [f"-I{instance}", "--sysid", str(instance + 1), "--home", f"{lat:.7f},{lon:.7f},{alt:.2f},{hdg:g}"]
        run_dir.mkdir(parents=True, exist_ok=True)
        cwd = str(run_dir)
    fh = log.open("w")
    proc = subprocess.Popen(
        cmd, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True, env=env, cwd=cwd
    )
    fh.close()
    return SitlProcess(vehicle, instance, home, run_dir, speedup, proc, log)


def setup_signing_ahead(conn, key: bytes, link_id: int, timeout: float = 10.0) -> None:
    """Sign a pymavlink connection's frames with ``key``, starting at the autopilot's own signing timestamp.

    SITL's signing clock runs at SITL_SPEEDUP times real time, so a new stream stamped with the
    wall clock is soon more than a minute behind the autopilot's and refused as stale (the bridge
    is not affected: it follows the newest timestamp it receives). The timestamp is read from a
    signed frame of the autopilot (pymavlink parses signed frames without a key).
    """
    ts = None
    end = time.monotonic() + timeout
    while ts is None and time.monotonic() < end:
        m = conn.recv_match(blocking=True, timeout=0.5)
        buf = m.get_msgbuf() if m is not None else b""
        if len(buf) > 13 and buf[0] == 0xFD and buf[2] & 0x01:
            ts = int.from_bytes(bytes(buf[-12:-6]), "little")
    if ts is None:
        ts = int((time.time() - 1420070400) * 1e5)
    conn.setup_signing(key, sign_outgoing=True, initial_timestamp=ts + 1, link_id=link_id)


class Monitor:
    """An independent pymavlink client on an instance's second port: SITL's own telemetry.

    Runs a reader thread; ``latest(name)`` is the newest message of a type, ``history`` the
    GLOBAL_POSITION_INT frames received (wall time, message).
    """

    def __init__(
        self,
        port: int,
        rate_hz: float = 10.0,
        source_system: int = 254,
        timeout: float = 30.0,
        key: bytes | None = None,
    ) -> None:
        from pymavlink import mavutil

        self._mavutil = mavutil
        deadline = time.monotonic() + timeout
        last_exc: Exception | None = None
        self.conn = None
        while time.monotonic() < deadline:
            try:
                self.conn = mavutil.mavlink_connection(
                    f"tcp:127.0.0.1:{port}", source_system=source_system, source_component=191, autoreconnect=False
                )
                break
            except OSError as exc:  # SERIAL2 opens a moment after SERIAL0 is served
                last_exc = exc
                time.sleep(0.2)
        if self.conn is None:
            raise RuntimeError(f"monitor: cannot connect to 127.0.0.1:{port}: {last_exc}")
        if key is not None:  # an autopilot with signing on refuses unsigned requests on this port
            setup_signing_ahead(self.conn, key, source_system % 256)
        self.rate_hz = rate_hz
        self._lock = threading.Lock()
        self._latest: dict[str, object] = {}
        self.history: list[tuple[float, object]] = []
        self.statustext: list[tuple[float, str]] = []
        self._stop = threading.Event()
        self.target: tuple[int, int] | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _request(self) -> None:
        m = self.conn.mav
        tsys, tcomp = self.target or (1, 1)
        for msg_id in (33, 0, 74, 1, 24):  # GLOBAL_POSITION_INT, HEARTBEAT, VFR_HUD, SYS_STATUS, GPS_RAW_INT
            m.command_long_send(tsys, tcomp, 511, 0, msg_id, 1e6 / self.rate_hz, 0, 0, 0, 0, 0)

    def _run(self) -> None:
        next_hb = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            try:
                if now >= next_hb:
                    next_hb = now + 1.0
                    self.conn.mav.heartbeat_send(6, 8, 0, 0, 0)  # GCS, INVALID
                msg = self.conn.recv_match(blocking=True, timeout=0.2)
            except (OSError, ValueError):
                if self._stop.wait(0.2):
                    return
                continue
            if msg is None:
                continue
            mtype = msg.get_type()
            if mtype == "HEARTBEAT" and msg.autopilot != 8 and self.target is None:
                self.target = (msg.get_srcSystem(), msg.get_srcComponent())
                self._request()
            # only the autopilot's own messages: ArduPilot routes other ports' traffic here (the bridge's GCS
            # HEARTBEAT, base_mode 0, would read as "disarmed")
            if self.target is None or (msg.get_srcSystem(), msg.get_srcComponent()) != self.target:
                continue
            with self._lock:
                self._latest[mtype] = msg
                if mtype == "GLOBAL_POSITION_INT":
                    self.history.append((time.monotonic(), msg))
                elif mtype == "STATUSTEXT":
                    self.statustext.append((time.monotonic(), str(msg.text)))

    def latest(self, name: str):
        with self._lock:
            return self._latest.get(name)

    def positions_since(self, t0: float) -> list:
        with self._lock:
            return [m for t, m in self.history if t >= t0]

    def param(self, name: str, timeout: float = 10.0) -> float | None:
        """Read a parameter (PARAM_REQUEST_READ) through this independent connection."""
        tsys, tcomp = self.target or (1, 1)
        t0 = time.monotonic()
        self.conn.mav.param_request_read_send(tsys, tcomp, name.encode(), -1)
        while time.monotonic() - t0 < timeout:
            pv = self.latest("PARAM_VALUE")
            if pv is not None and str(pv.param_id).rstrip("\x00") == name:
                with self._lock:
                    self._latest.pop("PARAM_VALUE", None)
                return float(pv.param_value)
            time.sleep(0.1)
            if time.monotonic() - t0 > timeout / 2:
                self.conn.mav.param_request_read_send(tsys, tcomp, name.encode(), -1)
        return None

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=3)
        try:
            self.conn.close()
        except OSError:
            pass


# --------------------------------------------------------------------------- test-side helpers
def origin_args() -> tuple[str, ...]:
    return ("-p", f"origin_lat:={ORIGIN[0]}", "-p", f"origin_lon:={ORIGIN[1]}", "-p", f"origin_alt:={ORIGIN[2]}")


def home_of(east: float, north: float = 0.0) -> tuple[float, float, float, float]:
    from uav_sim_bridge import frames

    lat, lon, alt = frames.enu_to_geodetic(east, north, 0.0, ORIGIN)
    return (lat, lon, alt, 0.0)


def enu_of(gpi) -> np.ndarray:
    from uav_sim_bridge import frames

    return np.asarray(frames.global_int_to_enu(gpi.lat, gpi.lon, gpi.alt, ORIGIN), dtype=float)


def order(probe, vehicle: str, timeout: float = 90.0, **fields):
    from uav_team_common import names
    from uav_team_msgs.srv import VehicleCommand

    req = VehicleCommand.Request(**{k: v for k, v in fields.items() if k != "position"})
    if "position" in fields:
        req.position.x, req.position.y, req.position.z = (float(c) for c in fields["position"])
    return probe.call(VehicleCommand, names.vehicle_topic(vehicle, names.VEHICLE_COMMAND_SRV), req, timeout)


def order_ok(probe, vehicle: str, **fields):
    res = order(probe, vehicle, **fields)
    assert res.accepted, f"{vehicle}: {fields.get('order')} refused: {res.message}"
    return res


def armed(mon: Monitor) -> bool | None:
    hb = mon.latest("HEARTBEAT")
    return None if hb is None else bool(hb.base_mode & 128)


def subscribe_status(probe, vids):
    from uav_team_common import names
    from uav_team_msgs.msg import AutopilotStatus

    return {
        v: probe.subscribe(AutopilotStatus, names.vehicle_topic(v, names.AUTOPILOT_STATUS), names.COMMAND_QOS, 50)
        for v in vids
    }
