"""The planner: a team file -> the processes to start (pure Python, no rclpy).

`plan(team, vehicles, ...)` turns a checked `Team` into an ordered list of
`ProcessSpec`: a name, the ``ros2 run`` argv, the files to write first (a
per-process parameter file for per-model overrides), the readiness condition
(topics that must have a subscriber or publisher before the team counts as
listening), and the restart policy. Every default that a team run needs and
that was once passed by hand lives here, once: `LOCKSTEP_DEFAULTS`.

The simulator is the last spec and has ``stage == 1``: the supervisor starts it
only once every stage-0 process is ready. It is the team's clock: its clean exit
(duration reached, exit status 0) ends the run. It checkpoints its state every
``checkpoint_period`` s of simulated time (default `SIM_CHECKPOINT_PERIOD`) to
``<run_dir>/sim_checkpoint.json`` (`SIM_CHECKPOINT`), so a crash (``kill -9``) is
restarted like any other process, with ``resume:=true`` (`ProcessSpec.restart_argv`):
the restarted simulator goes on from the last checkpoint's state and simulated time
(uav_sim_bridge/checkpoint.py; what is lost: docs/bringup.md, "The simulator: checkpoint and resume").
With ``checkpoint_period: 0`` (or a checkpoint_file of its own) in the
simulator's parameters it is not restarted, and any exit ends the run.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from uav_team_bringup.teamfile import Hosting, Team

#: Parameters every lockstep team needs, per level (the one place they are written).
#: level1 / lockstep_guidance_lag: vehicle control answers a lockstep tick only with guidance at most 0.3 s old,
#: so a level-2 process that falls behind slows the run instead of letting its vehicle fly stale guidance.
#: level2 / loop_wall_late: fdi_agent distrusts its evidence after this much wall time between two checks. Its
#: real-time default (1 s: a stalled process) would hold all the time in a lockstep run slower than 0.5x real
#: time (a 0.5 s check period of simulated time is then over 1 s of wall time), and no engine out would ever be
#: confirmed; in lockstep the simulator waits for the team, so the check in simulated time (loop_late_factor) and
#: the input ages are what tell a late loop, and the wall bound only catches a process stopped for 30 s.
LOCKSTEP_DEFAULTS: Mapping[str, Mapping[str, Any]] = {
    "level1": {"lockstep_guidance_lag": 0.3},
    "level2": {"loop_wall_late": 30.0},
}
#: level3_stack (every level-3 agent): wait up to 30 s for every vehicle's position before the first plan.
LEVEL3_FULL_DEFAULTS: Mapping[str, Any] = {"position_wait": 30.0}
#: What --mcap records when the team file names no topics: the mission's topics (+ per vehicle, below).
MISSION_TOPICS = ("/team/plan", "/team/tracks", "/team/performance", "/sim/ground_truth", "/sim/faults")
MISSION_VEHICLE_TOPICS = ("mission/task", "mission/status", "fdi/faults")

#: The per-vehicle agents (node names) each level's stack hosts: per-model overrides name one of them (or "*").
LEVEL_AGENTS: Mapping[str, tuple[str, ...]] = {
    "level1": ("sensing_agent", "vehicle_control_agent", "communication_agent"),
    "level2": (
        "local_situation_awareness_agent",
        "obstacle_avoidance_agent",
        "formation_control_agent",
        "fdi_agent",
        "local_mission_planning_agent",
    ),
}

#: The simulator's checkpoint, under the team's run directory, and its default period (s of simulated time).
SIM_CHECKPOINT = "sim_checkpoint.json"
SIM_CHECKPOINT_PERIOD = 1.0

SUBSCRIBERS = "subscribers"
PUBLISHERS = "publishers"


@dataclass(frozen=True)
class Endpoint:
    """Readiness: `topic` has at least one endpoint of `kind` (subscribers / publishers)."""

    kind: str
    topic: str


@dataclass(frozen=True)
class ProcessSpec:
    name: str
    argv: tuple[str, ...]
    level: str  # network, level1, level2, level3, recorder, mavlink, sim
    vehicles: tuple[str, ...] = ()
    ready: tuple[Endpoint, ...] = ()  # all must hold; empty = ready once started
    stage: int = 0  # 0: started first; 1: started once every stage-0 process is ready (the simulator)
    restart: bool = True  # restarted with back-off when it dies
    critical: bool = True  # when it cannot be kept running, the team stops
    ends_team: bool = (
        False  # its exit ends the run (the simulator; a restartable one: its clean exit); its code is the team's
    )
    restart_argv: tuple[str, ...] = ()  # the argv of a restart, if not `argv` (the simulator: with resume)
    files: Mapping[str, str] = field(default_factory=dict)  # path -> text, written before the start


def ros_value(v: Any) -> str:
    """A parameter value as ``-p name:=VALUE`` wants it (YAML, one line)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ",".join(ros_value(x) for x in v) + "]"
    if isinstance(v, str):
        text = yaml.safe_dump(v, default_flow_style=True, width=10**6).strip()
        return text[: -len("...")].strip() if text.endswith("...") else text
    return repr(v) if isinstance(v, float) else str(v)


def _ros_args(params: Mapping[str, Any], remap: Mapping[str, str] = {}, params_file: str = "") -> list[str]:
    out: list[str] = []
    for k, v in params.items():
        out += ["-p", f"{k}:={ros_value(v)}"]
    for a, b in remap.items():
        out += ["-r", f"{a}:={b}"]
    if params_file:
        out += ["--params-file", params_file]
    return out


def _run(pkg: str, exe: str, args: Sequence[str], ros_args: Sequence[str]) -> tuple[str, ...]:
    argv = ["ros2", "run", pkg, exe, *args]
    if ros_args:
        argv += ["--ros-args", *ros_args]
    return tuple(argv)


def vehicle_groups(h: Hosting, ids: Sequence[str], level: str) -> list[tuple[str, ...]]:
    """The vehicles of each process of a per-vehicle level."""
    if h.groups:
        flat = [v for g in h.groups for v in g]
        unknown = sorted(set(flat) - set(ids))
        if unknown:
            raise ValueError(f"levels.{level}.hosts: unknown vehicles {unknown} (scenario: {list(ids)})")
        twice = sorted({v for v in flat if flat.count(v) > 1})
        if twice:
            raise ValueError(f"levels.{level}.hosts: vehicles hosted twice {twice}")
        missing = [v for v in ids if v not in flat]
        if missing:
            raise ValueError(f"levels.{level}.hosts: vehicles hosted nowhere {missing}")
        return [tuple(g) for g in h.groups]
    if h.shards == 0:
        return [(v,) for v in ids]
    n = min(h.shards, len(ids))
    size, extra = divmod(len(ids), n)
    out, i = [], 0
    for k in range(n):
        step = size + (1 if k < extra else 0)
        out.append(tuple(ids[i : i + step]))
        i += step
    return out


def _names(level: str, groups: list[tuple[str, ...]], per_vehicle: bool) -> list[str]:
    if len(groups) == 1:
        return [level]
    if per_vehicle:
        return [f"{level}_{g[0]}" for g in groups]
    return [f"{level}_{k}" for k in range(len(groups))]


def override_params(team: Team, vehicles: Sequence[str], models: Mapping[str, str], level: str) -> dict[str, Any]:
    """The parameter-file content of per-model overrides for `level`'s nodes of `vehicles` ({} when none apply)."""
    out: dict[str, Any] = {}
    for v in vehicles:
        for agent, params in team.overrides.get(models.get(v, ""), {}).items():
            if params and (agent == "*" or agent in LEVEL_AGENTS[level]):
                node = f"/{v}/*" if agent == "*" else f"/{v}/{agent}"
                out.setdefault(node, {"ros__parameters": {}})["ros__parameters"].update(params)
    return out


def plan(
    team: Team,
    vehicles: Sequence[tuple[str, str]],
    run_dir: str | Path,
    *,
    mission_vehicles: Sequence[str] | None = None,
    origin: tuple[float, float, float] | None = None,
) -> list[ProcessSpec]:
    """The processes of `team` for the scenario's (vehicle id, model) list; parameter files go under `run_dir`."""
    ids = [v for v, _ in vehicles]
    models = dict(vehicles)
    if not ids:
        raise ValueError("the scenario has no vehicles")
    if len(set(ids)) != len(ids):
        raise ValueError(f"duplicate vehicle ids {ids}")
    unknown_models = sorted(set(team.overrides) - set(models.values()))
    if unknown_models:
        raise ValueError(
            f"overrides: no vehicle of the scenario has model {unknown_models} (models: {sorted(set(models.values()))})"
        )
    known = {a for agents in LEVEL_AGENTS.values() for a in agents}
    for model, per_agent in team.overrides.items():
        bad = sorted(set(per_agent) - known - {"*"})
        if bad:
            raise ValueError(f"overrides.{model}: unknown agents {bad} (per-vehicle agents: {sorted(known)})")
    run_dir = Path(run_dir)
    sim_time = {"use_sim_time": True} if team.simulator else {}
    vlist = list(ids)
    specs: list[ProcessSpec] = []

    if team.network.enabled:
        specs.append(
            ProcessSpec(
                "network",
                _run(
                    "uav_sim_bridge",
                    "network_emulator",
                    (),
                    _ros_args({**sim_time, "vehicles": vlist, **team.network_parameters}, team.network.remap),
                ),  # fmt: skip
                "network",
                tuple(ids),
                tuple(Endpoint(PUBLISHERS, f"/{v}/comm/rx") for v in ids),
            )
        )

    for level, pkg, exe, host, ready_topics in (
        ("level1", "uav_level1_vehicle", "level1_stack", team.level1, ("guidance/command", "sim/odom")),
        ("level2", "uav_level2_formation", "level2_stack", team.level2, ("formation/command", "mission/task")),
    ):
        if not host.enabled:
            continue
        params: dict[str, Any] = dict(sim_time)
        if team.lockstep:
            params.update(LOCKSTEP_DEFAULTS.get(level, {}))
        params.update(host.parameters)
        groups = vehicle_groups(host, ids, level)
        for name, group in zip(_names(level, groups, host.shards == 0 and not host.groups), groups, strict=True):
            files: dict[str, str] = {}
            pfile = ""
            over = override_params(team, group, models, level)
            if over:
                pfile = str(run_dir / "params" / f"{name}.yaml")
                files[pfile] = yaml.safe_dump(over, sort_keys=True)
            specs.append(
                ProcessSpec(
                    name,
                    _run(pkg, exe, ("--vehicles", ",".join(group)), _ros_args(params, host.remap, pfile)),
                    level,
                    group,
                    tuple(Endpoint(SUBSCRIBERS, f"/{v}/{t}") for v in group for t in ready_topics),
                    files=files,
                )
            )

    if team.level3 != "none":
        mv = list(mission_vehicles) if mission_vehicles is not None else vlist
        ready3 = tuple(Endpoint(SUBSCRIBERS, f"/{v}/fdi/faults") for v in mv) if team.mission else ()
        p3: dict[str, Any] = dict(sim_time)
        if team.mission is not None:
            p3["mission_file"] = str(team.mission)
        if team.level3 == "full":
            p3.update({"vehicles": vlist, **LEVEL3_FULL_DEFAULTS})
            exe3 = "level3_stack"
        else:
            exe3 = "mission_planning_agent"
        p3.update(team.level3_parameters)
        specs.append(ProcessSpec("level3", _run("uav_level3_planning", exe3, (), _ros_args(p3)), "level3", (), ready3))

    if team.mcap:
        topics = list(team.record_topics) or [
            *MISSION_TOPICS,
            *(f"/{v}/{t}" for v in ids for t in MISSION_VEHICLE_TOPICS),
        ]
        specs.append(
            ProcessSpec(
                "recorder",
                _run("uav_sim_bridge", "recorder", (), _ros_args({**sim_time, "output": team.mcap, "topics": topics})),
                "recorder",
                critical=False,  # a team flies without its recording
            )
        )

    if team.mavlink_links:
        pm: dict[str, Any] = {**sim_time, "links": list(team.mavlink_links)}
        pm["vehicles"] = vlist
        if origin is not None:
            pm.update({"origin_lat": origin[0], "origin_lon": origin[1], "origin_alt": origin[2]})
        pm.update(team.mavlink_parameters)
        link_ids = sorted({link.partition("=")[0] for link in team.mavlink_links})
        bad = [v for v in link_ids if v not in ids]
        if bad:
            raise ValueError(f"mavlink.links: vehicles {bad} are not in the scenario ({ids})")
        specs.append(ProcessSpec("mavlink", _run("uav_sim_bridge", "mavlink_bridge", (), _ros_args(pm)), "mavlink"))

    if team.simulator:
        ps: dict[str, Any] = {"scenario_file": str(team.scenario), "lockstep": team.lockstep}
        ps["real_time_factor"] = team.real_time_factor
        if team.duration >= 0.0:
            ps["duration"] = team.duration
        if team.record_dir:
            ps["record_dir"] = team.record_dir
        ps["checkpoint_file"] = str(run_dir / SIM_CHECKPOINT)
        ps["checkpoint_period"] = SIM_CHECKPOINT_PERIOD
        own = "checkpoint_file" in team.sim_parameters or "resume" in team.sim_parameters
        ps.update(team.sim_parameters)
        # Restartable only when it resumes from its checkpoints: a plain restart would send simulated time back to 0.
        resumable = not own and float(ps["checkpoint_period"]) > 0.0
        argv = _run("uav_sim_bridge", "sim_bridge", (), _ros_args(ps))
        specs.append(
            ProcessSpec(
                "sim",
                argv,
                "sim",
                tuple(ids),
                (Endpoint(PUBLISHERS, "/clock"),),
                stage=1,
                restart=resumable,
                ends_team=True,
                restart_argv=(*argv, "-p", "resume:=true") if resumable else (),
            )
        )
    names = [s.name for s in specs]
    assert len(set(names)) == len(names), names
    return specs


def plan_team(team: Team, run_dir: str | Path) -> list[ProcessSpec]:
    """`plan` with the vehicles, models and origin read from the team's scenario (and its mission's vehicles)."""
    from uav_sim_bridge.scenario import load_scenario

    sc = load_scenario(team.scenario) if team.scenario is not None else None
    if sc is None:
        raise ValueError("the team has no scenario")
    mission_vehicles = None
    if team.mission is not None:
        from uav_level3_planning.core.mission import load_mission

        mission_vehicles = list(load_mission(team.mission).vehicles)
        extra = sorted(set(mission_vehicles) - set(sc.vehicle_ids()))
        if extra:
            raise ValueError(f"mission {team.mission}: vehicles {extra} are not in the scenario {team.scenario}")
    return plan(
        team,
        [(v.id, v.model) for v in sc.vehicles],
        run_dir,
        mission_vehicles=mission_vehicles,
        origin=(sc.origin.lat, sc.origin.lon, sc.origin.alt),
    )


def describe(specs: Sequence[ProcessSpec]) -> str:
    """A human-readable plan (``team --plan``)."""
    lines = []
    for s in specs:
        flags = [f"stage {s.stage}", "restart" if s.restart else "no restart"]
        if s.ends_team:
            flags.append("its clean exit ends the team" if s.restart else "ends the team")
        if not s.critical:
            flags.append("not critical")
        ready = ", ".join(f"{e.topic} has {e.kind}" for e in s.ready) or "started"
        lines.append(f"{s.name} ({'; '.join(flags)})\n  {' '.join(s.argv)}\n  ready when: {ready}")
        if s.restart_argv:
            lines.append(f"  restarted as: {' '.join(s.restart_argv)}")
        for path in s.files:
            lines.append(f"  writes {path}")
    return "\n".join(lines)
