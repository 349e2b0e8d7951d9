"""Full stack, JSBSim zagi_mav, lockstep: the obstacle avoidance acceptance of issue 5 ("Safety").

sim_bridge (lockstep) + level1_stack (sensing, vehicle control following
guidance, communication over an ideal network) + level2_stack (local situation
awareness, obstacle avoidance, ...). The formation law is played by the test:
on every ground-truth message it publishes each vehicle's nominal
formation/command (a heading-rate law towards the vehicle's goal, or holding
its heading); obstacle_avoidance_agent turns it into guidance/command. Every
number comes from what the simulator publishes on /sim/ground_truth and what
the agents publish on guidance/command.

* ten vehicles crossing head-on through one point: no pair ever closer than
  the safety radius (40 m), and every vehicle gets through to the far side;
* a moving obstacle (a simulator obstacle, a 30 m sphere at 10 m/s) crossing a
  five-vehicle line abreast: nobody inside its radius, and the vehicles keep
  the safety radius between them.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from helpers.ros_harness import wait_until_team_listens

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "uav_sim_bridge" / "scenarios"
SIM = ("-p", "use_sim_time:=true")
SAFETY_RADIUS = 40.0
G = 9.80665
W_MAX = G * math.tan(math.radians(30.0)) / 15.0


def _t(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class Nominal:
    """The test's formation law: on each ground-truth message, a heading-rate command per vehicle.

    `course_to(vehicle, x, y, course) -> desired course or None` (None: straight on).
    Records the ground truth, the nominal commands and the agents' guidance commands.
    """

    def __init__(self, probe, vehicles: list[str], course_to, gain: float = 0.5) -> None:
        from uav_team_common import names
        from uav_team_msgs.msg import GuidanceCommand, TrackArray

        self.vehicles, self.course_to, self.gain = vehicles, course_to, gain
        self.pubs = {
            v: probe.node.create_publisher(
                GuidanceCommand, names.vehicle_topic(v, names.FORMATION_COMMAND), names.COMMAND_QOS
            )
            for v in vehicles
        }
        self.nominal: dict[tuple[str, float], float] = {}  # (vehicle, stamp) -> nominal turn rate
        self.guidance: dict[str, list] = {v: [] for v in vehicles}
        self.ages: list[float] = []  # s of simulated time from a command's stamp to its arrival here
        for v in vehicles:
            probe.node.create_subscription(
                GuidanceCommand,
                names.vehicle_topic(v, names.GUIDANCE_COMMAND),
                lambda m, v=v: self._on_guidance(v, m),
                names.COMMAND_QOS,
            )
        self.truth: list[tuple[float, dict]] = []
        probe.node.create_subscription(TrackArray, names.SIM_GROUND_TRUTH, self._on_truth, names.SENSOR_QOS)

    def _on_guidance(self, v: str, msg) -> None:
        self.guidance[v].append(msg)
        if self.truth:
            self.ages.append(self.truth[-1][0] - _t(msg.header.stamp))

    def _on_truth(self, msg) -> None:
        from uav_team_msgs.msg import GuidanceCommand

        t = _t(msg.header.stamp)
        rows = {
            tr.track_id: (tr.position.x, tr.position.y, tr.position.z, tr.velocity.x, tr.velocity.y)
            for tr in msg.tracks
        }
        self.truth.append((t, rows))
        for v in self.vehicles:
            if v not in rows:
                continue
            x, y, _, vx, vy = rows[v]
            course = math.atan2(vy, vx)
            want = self.course_to(v, x, y, course)
            w = 0.0 if want is None else max(-W_MAX, min(W_MAX, self.gain * _wrap(want - course)))
            nan = float("nan")
            c = GuidanceCommand(vehicle_id=v, mode=GuidanceCommand.MODE_HEADING_RATE, law="test_nominal")
            c.header.stamp, c.header.frame_id = msg.header.stamp, "map"
            c.heading_rate, c.heading, c.altitude, c.airspeed = w, nan, 100.0, 15.0
            c.acceleration.x = c.acceleration.y = c.acceleration.z = nan
            c.velocity.x = c.velocity.y = c.velocity.z = nan
            self.nominal[(v, round(t, 3))] = w
            self.pubs[v].publish(c)

    def samples(self, ids: list[str]) -> tuple[np.ndarray, np.ndarray]:
        """(times (T,), positions (T, len(ids), 3)) of the ground-truth messages that hold every id."""
        keep = [(t, r) for t, r in self.truth if all(i in r for i in ids)]
        times = np.array([t for t, _ in keep])
        pos = np.array([[r[i][:3] for i in ids] for _, r in keep]).reshape(len(keep), len(ids), 3)
        return times, pos

    def save(self, path: Path, ids: list[str]) -> None:
        """Ground truth and guidance as arrays, for a look after the run (the test's tmp_path)."""
        times, pos = self.samples(ids)
        g = {
            f"guidance_{v}": np.array([(_t(m.header.stamp), m.heading_rate, float(m.modified)) for m in box])
            for v, box in self.guidance.items()
        }
        nominal = np.array([(i, t, w) for (v, t), w in self.nominal.items() for i in [self.vehicles.index(v)]])
        np.savez(path, times=times, positions=pos, nominal=nominal, **g)

    def interventions(self) -> dict:
        """Counts of the guidance commands, modified ones, and |safe - nominal| of the modified ones."""
        total = modified = 0
        dev = []
        episodes = 0
        for v, box in self.guidance.items():
            was = False
            for m in box:
                total += 1
                if m.modified:
                    modified += 1
                    episodes += int(not was)
                    nom = self.nominal.get((v, round(_t(m.header.stamp), 3)))
                    if nom is not None:
                        dev.append(abs(m.heading_rate - nom))
                was = m.modified
        dev = np.array(dev)
        ages = np.array(self.ages) if self.ages else np.zeros(1)
        return {
            "age_median": float(np.median(ages)),
            "age_max": float(ages.max()),
            "commands": total,
            "modified": modified,
            "episodes": episodes,
            "dev_mean": float(dev.mean()) if dev.size else 0.0,
            "dev_max": float(dev.max()) if dev.size else 0.0,
        }


def _run_team(launcher, probe, scenario: Path, ids: list[str], level2_args: tuple[str, ...] = ()):
    """Start the stacks (each split in two processes: one rclpy process uses one core), then the simulator.

    The simulator starts once every vehicle's obstacle avoidance listens to its formation command (else
    the first vehicles hold, circling, while the others fly: a different encounter). In lockstep it waits for vehicle control, which answers a tick only with guidance at most
    0.3 s old (`lockstep_guidance_lag`): a level-2 process that falls behind slows the run instead of
    flying stale guidance (the age of the guidance commands is in the report).
    """
    half = (len(ids) + 1) // 2
    for k, group in enumerate((ids[:half], ids[half:])):
        vehicles = ",".join(group)
        launcher.run(
            "uav_level1_vehicle", "level1_stack", *SIM,
            "-p", "initial_order:=follow_guidance", "-p", "sensor_range:=400.0", "-p", "lockstep_guidance_lag:=0.3",
            "-r", "comm/rx:=/team/comm/broadcast",  # an ideal network: every vehicle hears every broadcast
            args=("--vehicles", vehicles), name=f"level1_{k}",
        )  # fmt: skip
        launcher.run(
            "uav_level2_formation",
            "level2_stack",
            *SIM,
            *level2_args,
            args=("--vehicles", vehicles),
            name=f"level2_{k}",
        )
    wait_until_team_listens(probe, ids)
    return launcher.run(
        "uav_sim_bridge", "sim_bridge", "-p", f"scenario_file:={scenario}", "-p", "lockstep:=true", name="sim"
    )


def _pair_min(pos: np.ndarray) -> tuple[float, np.ndarray]:
    d = np.linalg.norm(pos[:, :, None, :] - pos[:, None, :, :], axis=-1)
    n = pos.shape[1]
    d[:, np.arange(n), np.arange(n)] = np.inf
    per_t = d.min(axis=(1, 2))
    return float(per_t.min()), per_t


@pytest.mark.scenario
def test_ten_mavs_crossing_head_on_through_one_point_keep_the_safety_radius(launcher, probe, tmp_path):
    from uav_sim_bridge.scenario import load_scenario

    scenario = SCENARIOS / "avoid_crossing10.yaml"
    sc = load_scenario(scenario)
    ids = sc.vehicle_ids()
    goals = {v.id: (-v.position[0], -v.position[1]) for v in sc.vehicles}
    arrived: set[str] = set()

    def course_to(v, x, y, course):
        # Towards the goal until within 60 m of it or past it (the goal more than 100 deg off the
        # course), then straight on: no turning back to a goal missed because of the avoidance.
        gx, gy = goals[v]
        to_goal = math.atan2(gy - y, gx - x)
        if math.hypot(gx - x, gy - y) < 60.0 or (math.hypot(x, y) > 100.0 and abs(_wrap(to_goal - course)) > 1.75):
            arrived.add(v)
        return None if v in arrived else to_goal

    law = Nominal(probe, ids, course_to)
    sim = _run_team(launcher, probe, scenario, ids)
    probe.spin_until(lambda: sim.proc.poll() is not None, timeout=900.0, what=f"the {sc.duration:g} s lockstep run")
    assert sim.proc.returncode == 0, sim.output()[-3000:]
    probe.spin_for(0.5)

    times, pos = law.samples(ids)
    law.save(tmp_path / "crossing.npz", ids)
    assert times.size > 0.8 * sc.duration * 10 and times[-1] > sc.duration - 1.0, f"{times.size} samples"
    d_min, per_t = _pair_min(pos)
    k = law.interventions()
    centre = np.hypot(pos[:, :, 0], pos[:, :, 1])
    report = (
        f"min separation {d_min:.1f} m at t = {times[int(np.argmin(per_t))]:.1f} s; closest to the centre "
        f"{centre.min():.1f} m; {k['modified']} of {k['commands']} guidance commands modified in {k['episodes']} "
        f"interventions; deviation from the nominal mean {k['dev_mean']:.3f} / max {k['dev_max']:.3f} rad/s; "
        f"guidance command age (nominal stamp to arrival, simulated time) median {k['age_median']:.2f} / max "
        f"{k['age_max']:.2f} s"
    )
    print(report)
    assert d_min >= SAFETY_RADIUS, report
    assert k["modified"] > 0, report
    # The encounter happened (they all went for the centre) and they got through it: past the centre
    # and at least 200 m from it at the end.
    assert np.all(centre.min(axis=0) < 150.0), report
    assert np.all(centre[-1] > 200.0), (np.round(centre[-1]), report)


@pytest.mark.scenario
def test_a_moving_obstacle_crossing_the_formation_never_enters_its_radius(launcher, probe, tmp_path):
    """The obstacle is a simulator obstacle (a 30 m sphere): detected with its radius, tracked, avoided."""
    from uav_sim_bridge.scenario import load_scenario

    scenario = SCENARIOS / "avoid_obstacle_crossing.yaml"
    sc = load_scenario(scenario)
    ids = sc.vehicle_ids()
    (ob,) = sc.obstacles
    law = Nominal(probe, ids, lambda v, x, y, course: 0.0)  # hold east
    sim = _run_team(launcher, probe, scenario, ids)
    probe.spin_until(lambda: sim.proc.poll() is not None, timeout=900.0, what=f"the {sc.duration:g} s lockstep run")
    assert sim.proc.returncode == 0, sim.output()[-3000:]
    probe.spin_for(0.5)

    times, pos = law.samples([*ids, ob.id])
    law.save(tmp_path / "obstacle.npz", [*ids, ob.id])
    assert times.size > 0.8 * sc.duration * 10, f"{times.size} samples"
    clearance = np.linalg.norm(pos[:, :-1, :] - pos[:, -1:, :], axis=-1) - ob.radius  # (T, 5)
    d_min, _ = _pair_min(pos[:, :-1, :])
    k = law.interventions()
    # Unavoided, the obstacle's centre would pass through the middle vehicle at t = 26.7 s.
    report = (
        f"min clearance from the obstacle's {ob.radius:g} m radius {clearance.min():.1f} m "
        f"(vehicle {ids[int(np.argmin(clearance.min(axis=0)))]}); min separation {d_min:.1f} m; "
        f"{k['modified']} of {k['commands']} guidance commands modified in {k['episodes']} interventions; "
        f"deviation from the nominal mean {k['dev_mean']:.3f} / max {k['dev_max']:.3f} rad/s; "
        f"guidance command age median {k['age_median']:.2f} / max {k['age_max']:.2f} s"
    )
    print(report)
    assert clearance.min() > 0.0, report
    assert d_min >= SAFETY_RADIUS, report
    assert k["modified"] > 0, report
