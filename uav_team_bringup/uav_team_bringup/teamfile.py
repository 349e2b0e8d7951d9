"""The team file: one declarative description of a team run (pure Python, no rclpy).

A team file names the scenario (world and vehicles, in the simulator's scenario
format: vehicles are described once, there), the mission, which levels run and
how each is hosted (one process for all vehicles, shards, or one per vehicle),
lockstep or real time, recording, MAVLink links, per-level parameters and
per-vehicle-model overrides of agent parameters, and the supervision policy.
docs/bringup.md describes every key. `load_team` reads and checks it strictly
(unknown keys, wrong types and out-of-range values are refused with the key
path); `apply_sets` applies ``--set key.path=value`` overrides first.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from uav_team_common.config_reader import ConfigError, Reader

LEVELS = ("network", "level1", "level2", "level3", "recorder", "mavlink", "sim")
LEVEL3_STACKS = ("full", "planning", "none")
_ID = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,63}$")
_PARAM = re.compile(r"^[A-Za-z][A-Za-z0-9_.]{0,127}$")
MAX_SHARDS = 256
MAX_TEAM_FILE_BYTES = 1 << 20


@dataclass(frozen=True)
class Hosting:
    """How a per-vehicle level is hosted: `shards` processes (0 = one per vehicle) or explicit vehicle groups."""

    enabled: bool = True
    shards: int = 1
    groups: tuple[tuple[str, ...], ...] = ()  # explicit: each tuple is one process's vehicles
    parameters: Mapping[str, Any] = field(default_factory=dict)
    remap: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Supervision:
    restart: bool = True
    backoff_initial: float = 1.0  # s before the first restart
    backoff_max: float = 10.0  # s, the back-off doubles up to this
    max_restarts: int = 5  # consecutive restarts (each up less than stable_after) before giving up
    stable_after: float = 30.0  # s up after which the back-off starts again from backoff_initial
    ready_timeout: float = 180.0  # s of wall time for the team to listen before the simulator starts
    stop_grace: float = 5.0  # s between SIGTERM and SIGKILL when the team stops


@dataclass(frozen=True)
class Team:
    name: str
    file: str
    scenario: Path | None
    mission: Path | None
    lockstep: bool = False
    real_time_factor: float = 1.0
    duration: float = -1.0  # s simulated; < 0: the scenario's
    network: Hosting = Hosting(shards=1)
    level1: Hosting = Hosting()
    level2: Hosting = Hosting()
    level3: str = "planning"
    level3_parameters: Mapping[str, Any] = field(default_factory=dict)
    sim_parameters: Mapping[str, Any] = field(default_factory=dict)
    network_parameters: Mapping[str, Any] = field(default_factory=dict)
    mcap: str = ""
    record_topics: tuple[str, ...] = ()  # empty: the mission set (planner.MISSION_TOPICS)
    record_dir: str = ""
    mavlink_links: tuple[str, ...] = ()
    mavlink_parameters: Mapping[str, Any] = field(default_factory=dict)
    simulator: bool = True
    overrides: Mapping[str, Mapping[str, Mapping[str, Any]]] = field(default_factory=dict)
    supervision: Supervision = Supervision()


def _scalar_ok(v: Any) -> bool:
    if isinstance(v, bool | int | str):
        return not isinstance(v, int) or isinstance(v, bool) or abs(v) < 2**63
    if isinstance(v, float):
        return v == v and abs(v) != float("inf")
    return False


def _params(r: Reader, key: str) -> dict[str, Any]:
    """A mapping of ROS parameter names to scalars or flat lists of scalars."""
    if not r.has(key):
        r._get(key, None)  # mark as read
        return {}
    sec = r.section(key)
    out: dict[str, Any] = {}
    for name, v in sec._data.items():
        sec._get(str(name), None)
        if not isinstance(name, str) or not _PARAM.match(name):
            raise sec.error(str(name), "expected a parameter name (letters, digits, _ and .)")
        ok = _scalar_ok(v) or (isinstance(v, list) and all(_scalar_ok(x) for x in v) and len(v) <= 4096)
        if not ok or (isinstance(v, str) and len(v) > 4096):
            raise sec.error(name, f"expected a finite number, a boolean, a string or a list of them, got {v!r:.80}")
        out[name] = v
    return out


def _remap(r: Reader, key: str) -> dict[str, str]:
    if not r.has(key):
        r._get(key, None)
        return {}
    sec = r.section(key)
    out = {}
    for k, v in sec._data.items():
        sec._get(str(k), None)
        if not isinstance(k, str) or not isinstance(v, str) or not k or not v or " " in k + v or ":=" in k + v:
            raise sec.error(str(k), f"expected 'from: to' topic names, got {k!r}: {v!r:.80}")
        out[k] = v
    return out


def _hosting(r: Reader, key: str, default: Hosting) -> Hosting:
    if not r.has(key):
        r._get(key, None)
        return default
    raw = r._data[key]
    if isinstance(raw, bool):
        r._get(key, None)
        return Hosting(enabled=raw, shards=default.shards)
    sec = r.section(key)
    enabled = sec.bool("enabled", True)
    hosts = sec._data.get("hosts")
    shards = sec._data.get("shards", default.shards)
    sec._get("shards", None)
    if shards == "per_vehicle":
        shards = 0
    if not isinstance(shards, int) or isinstance(shards, bool) or not 0 <= shards <= MAX_SHARDS:
        raise sec.error("shards", f"expected an integer in [1, {MAX_SHARDS}] or 'per_vehicle', got {shards!r:.80}")
    groups: tuple[tuple[str, ...], ...] = ()
    if hosts is not None:
        items = sec._get("hosts", None)
        if not isinstance(items, list) or not items or len(items) > MAX_SHARDS:
            raise sec.error("hosts", "expected a non-empty list of vehicle-id lists (one per process)")
        out = []
        for i, g in enumerate(items):
            if not isinstance(g, list) or not g or not all(isinstance(v, str) and _ID.match(v) for v in g):
                raise sec.error(f"hosts[{i}]", f"expected a non-empty list of vehicle ids, got {g!r:.80}")
            out.append(tuple(g))
        groups = tuple(out)
    h = Hosting(enabled, shards, groups, _params(sec, "parameters"), _remap(sec, "remap"))
    sec.done()
    return h


def _overrides(r: Reader) -> dict[str, dict[str, dict[str, Any]]]:
    if not r.has("overrides"):
        r._get("overrides", None)
        return {}
    sec = r.section("overrides")
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for model in list(sec._data):
        if not isinstance(model, str) or not _ID.match(model):
            raise sec.error(str(model), "expected a vehicle model name")
        per_model = sec.section(model)
        out[model] = {}
        for agent in list(per_model._data):
            if not isinstance(agent, str) or not (agent == "*" or _ID.match(agent)):
                raise per_model.error(str(agent), "expected an agent (node) name or '*'")
            out[model][agent] = _params(per_model, agent)
        per_model.done()
    sec.done()
    return out


def _supervision(r: Reader) -> Supervision:
    d = Supervision()
    if not r.has("supervision"):
        r._get("supervision", None)
        return d
    s = r.section("supervision")
    sup = Supervision(
        restart=s.bool("restart", d.restart),
        backoff_initial=s.float("backoff_initial", d.backoff_initial, min=0.0, max=600.0, unit="s"),
        backoff_max=s.float("backoff_max", d.backoff_max, min=0.0, max=3600.0, unit="s"),
        max_restarts=s.int("max_restarts", d.max_restarts, min=0),
        stable_after=s.float("stable_after", d.stable_after, min=0.0, max=86400.0, unit="s"),
        ready_timeout=s.float("ready_timeout", d.ready_timeout, min=0.0, max=86400.0, unit="s"),
        stop_grace=s.float("stop_grace", d.stop_grace, min=0.1, max=600.0, unit="s"),
    )
    if sup.max_restarts > 1000:
        raise s.error("max_restarts", f"must be <= 1000, got {sup.max_restarts}")
    if sup.backoff_max < sup.backoff_initial:
        raise s.error("backoff_max", f"must be >= backoff_initial ({sup.backoff_initial:g} s)")
    s.done()
    return sup


Resolver = Callable[[str, str], Path]  # (kind "scenario" | "mission" | "team", name) -> path


def default_resolver(kind: str, name: str) -> Path:
    """A bare name (no slash, no .yaml) is looked up in the installed share directory of its package."""
    from ament_index_python.packages import get_package_share_directory

    pkg, sub = {
        "scenario": ("uav_sim_bridge", "scenarios"),
        "mission": ("uav_level3_planning", "missions"),
        "team": ("uav_team_bringup", "teams"),
    }[kind]
    return Path(get_package_share_directory(pkg)) / sub / f"{name}.yaml"


def resolve_path(kind: str, value: str, base: Path, resolver: Resolver) -> Path:
    """A path relative to `base` (the team file's directory), absolute, or a bare name of the installed set."""
    if "/" not in value and not value.endswith(".yaml"):
        return resolver(kind, value)
    p = Path(value).expanduser()
    return p if p.is_absolute() else (base / p)


def _set_path(data: dict, dotted: str, value: Any) -> None:
    keys = dotted.split(".")
    d = data
    for k in keys[:-1]:
        nxt = d.get(k)
        if nxt is None or isinstance(nxt, bool):
            nxt = {} if not isinstance(nxt, bool) else {"enabled": nxt}
            d[k] = nxt
        if not isinstance(nxt, dict):
            raise ValueError(f"--set {dotted}: {k!r} is not a mapping")
        d = nxt
    d[keys[-1]] = value


def apply_sets(data: dict, sets: list[str], file: str = "--set") -> dict:
    """Apply ``key.path=value`` overrides (value parsed as YAML) to the raw team-file mapping."""
    for s in sets:
        key, sep, raw = s.partition("=")
        if not sep or not re.fullmatch(r"[A-Za-z0-9_*/]+(\.[A-Za-z0-9_*/]+)*", key):
            raise ConfigError(file, "", f"expected key.path=value, got {s!r:.80}")
        try:
            value = yaml.safe_load(raw) if raw else ""
        except yaml.YAMLError as exc:
            raise ConfigError(file, key, f"value is not YAML: {raw!r:.80}") from exc
        try:
            _set_path(data, key, value)
        except ValueError as exc:
            raise ConfigError(file, key, str(exc)) from exc
    return data


def read_raw(file: str | Path) -> dict:
    """The raw mapping of a team file (size-limited; duplicate keys refused)."""
    name = str(file)
    try:
        p = Path(file)
        if p.stat().st_size > MAX_TEAM_FILE_BYTES:
            raise ConfigError(name, "", f"file larger than {MAX_TEAM_FILE_BYTES} bytes")
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(name, "", f"cannot read file ({exc.strerror or exc})") from exc
    try:
        data = yaml.load(text, Loader=_StrictLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError(name, "", f"malformed YAML{at}: {getattr(exc, 'problem', None) or exc!s:.200}") from exc
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(name, "", f"expected a mapping at the top level, got {type(data).__name__}")
    return data


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys and aliases (a team file has no need of anchors)."""

    def compose_node(self, parent, index):  # type: ignore[no-untyped-def]
        if self.check_event(yaml.AliasEvent):
            ev = self.peek_event()
            raise yaml.constructor.ConstructorError(None, None, "aliases (*name) are not allowed", ev.start_mark)
        return super().compose_node(parent, index)

    def construct_mapping(self, node, deep=False):  # type: ignore[no-untyped-def]
        seen = set()
        for k, _ in node.value:
            key = self.construct_object(k, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r:.60}", k.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def load_team(
    file: str | Path | None,
    sets: list[str] | None = None,
    resolver: Resolver = default_resolver,
    raw: dict | None = None,
) -> Team:
    """Read, override (``sets``) and check a team file (or a raw mapping); scenario/mission paths are resolved."""
    name = str(file) if file is not None else "<team>"
    data = raw if raw is not None else read_raw(file) if file is not None else {}
    data = apply_sets(dict(data), list(sets or []), name)
    base = Path(file).resolve().parent if file is not None else Path.cwd()
    r = Reader(data, name, "")
    team_name = r.str("name", Path(name).stem if file is not None else "team")
    if not _ID.match(team_name.replace("-", "_")):
        raise r.error("name", f"expected a short name (letters, digits, _ and -), got {team_name!r:.80}")
    scen = r._data.get("scenario")
    r._get("scenario", None)
    if scen is not None and (not isinstance(scen, str) or not scen):
        raise r.error("scenario", f"expected a scenario name or path, got {scen!r:.80}")
    mis = r._data.get("mission")
    r._get("mission", None)
    if mis is not None and (not isinstance(mis, str)):
        raise r.error("mission", f"expected a mission name or path, got {mis!r:.80}")
    scenario = resolve_path("scenario", scen, base, resolver) if scen else None
    mission = resolve_path("mission", mis, base, resolver) if mis else None

    clock = r.section("clock", {})
    mode = clock.str("mode", "realtime", choices=("lockstep", "realtime"))
    rtf = clock.float("real_time_factor", 1.0, min=0.01, max=1000.0)
    duration = clock.float("duration", -1.0, min=-1.0, max=1e7, unit="s")
    clock.done()

    levels = r.section("levels", {})
    network = _hosting(levels, "network", Hosting(shards=1))
    level1 = _hosting(levels, "level1", Hosting())
    level2 = _hosting(levels, "level2", Hosting())
    l3 = levels._data.get("level3", {})
    levels._get("level3", None)
    if isinstance(l3, bool):
        l3 = {"stack": "planning" if l3 else "none"}
    if isinstance(l3, str):
        l3 = {"stack": l3}
    if not isinstance(l3, Mapping):
        raise levels.error("level3", f"expected full, planning, none or a mapping, got {l3!r:.80}")
    l3r = Reader(l3, name, "levels.level3")
    level3 = l3r.str("stack", "planning", choices=LEVEL3_STACKS)
    level3_parameters = _params(l3r, "parameters")
    l3r.done()
    sim = levels.section("sim", {})
    simulator = sim.bool("enabled", True)
    sim_parameters = _params(sim, "parameters")
    sim.done()
    for h, key in ((network, "network"),):
        if h.groups or h.shards not in (1,):
            raise levels.error(key, "the network emulator serves the whole team: one process (shards: 1)")
    network_parameters = dict(network.parameters)
    levels.done()

    rec = r.section("recording", {})
    mcap = rec._data.get("mcap", "") or ""
    rec._get("mcap", None)
    if not isinstance(mcap, str):
        raise rec.error("mcap", f"expected a file path or empty, got {mcap!r:.80}")
    topics = tuple(rec.str_list("topics", []))
    for i, t in enumerate(topics):
        if not t.startswith("/") or " " in t:
            raise rec.error(f"topics[{i}]", f"expected an absolute topic name, got {t!r:.80}")
    record_dir = rec._data.get("record_dir", "") or ""
    rec._get("record_dir", None)
    if not isinstance(record_dir, str):
        raise rec.error("record_dir", f"expected a directory path or empty, got {record_dir!r:.80}")
    rec.done()
    if mcap and not Path(mcap).is_absolute():
        mcap = str(base / mcap)

    mav = r.section("mavlink", {})
    links = tuple(mav.str_list("links", []))
    mavlink_parameters = _params(mav, "parameters")
    mav.done()
    for i, link in enumerate(links):
        vid, sep, url = link.partition("=")
        if not sep or not _ID.match(vid) or "://" not in url:
            raise ConfigError(name, f"mavlink.links[{i}]", f"expected 'vehicle=scheme://address', got {link!r:.80}")

    team = Team(
        name=team_name,
        file=name,
        scenario=scenario,
        mission=mission,
        lockstep=mode == "lockstep",
        real_time_factor=rtf,
        duration=duration,
        network=network,
        level1=level1,
        level2=level2,
        level3=level3 if mission is not None or level3 == "none" else level3,
        level3_parameters=level3_parameters,
        sim_parameters=sim_parameters,
        network_parameters=network_parameters,
        mcap=mcap,
        record_topics=topics,
        record_dir=record_dir,
        mavlink_links=links,
        mavlink_parameters=mavlink_parameters,
        simulator=simulator,
        overrides=_overrides(r),
        supervision=_supervision(r),
    )
    r.done()
    if team.scenario is None:
        raise r.error("scenario", "required key is missing (a scenario name or path; or --scenario)")
    return team
