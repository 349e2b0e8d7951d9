"""QoS assessment of the team's communication (qos_assessment_agent, level 3; pure Python).

Input: what the receivers measure — every vehicle's neighbour table says, per
sender, the age of the last broadcast, the fraction of expected broadcasts that
arrived (link quality) and the mean one-way latency — plus the age of each
vehicle's state estimate. Output: per directed link latency, loss, delivered
rate and whether it is up; the connected components of the team (a link is up
if either direction delivers within `max_age`); a mission quality criterion in
[0, 1] = (fraction of vehicle pairs that can reach each other, over any number
of hops) x (1 - mean loss of the up links); and alerts in plain words.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class QosConfig:
    max_loss: float = 0.3  # loss rate that raises an alert
    max_latency: float = 0.5  # s
    max_age: float = 2.0  # s since a neighbour's last broadcast: older = link down
    max_state_age: float = 1.0  # s: an older state estimate raises an alert
    broadcast_rate: float = 10.0  # Hz, the communication agents' transmit rate

    def validate(self) -> None:
        if not 0.0 < self.max_loss <= 1.0:
            raise ValueError(f"max_loss must be in (0, 1], got {self.max_loss}")
        for k in ("max_latency", "max_age", "max_state_age", "broadcast_rate"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{k} must be a finite number > 0, got {v}")


@dataclass(frozen=True)
class Observed:
    """One neighbour-table entry: `to_id` received `from_id`'s broadcasts."""

    from_id: str
    to_id: str
    age: float  # s
    link_quality: float  # [0, 1]
    latency: float  # s


@dataclass(frozen=True)
class Link:
    from_id: str
    to_id: str
    latency_mean: float
    loss_rate: float
    rate: float  # Hz delivered
    connected: bool


@dataclass(frozen=True)
class Assessment:
    links: tuple[Link, ...]
    components: tuple[tuple[str, ...], ...]
    mission_quality: float
    alerts: tuple[str, ...]


def components(vehicles: Iterable[str], edges: Iterable[tuple[str, str]]) -> list[tuple[str, ...]]:
    """Connected components of the undirected graph (sorted, largest first)."""
    parent = {v: v for v in vehicles}

    def find(v: str) -> str:
        while parent[v] != v:
            parent[v] = parent[parent[v]]
            v = parent[v]
        return v

    for a, b in edges:
        if a in parent and b in parent:
            parent[find(a)] = find(b)
    groups: dict[str, list[str]] = {}
    for v in parent:
        groups.setdefault(find(v), []).append(v)
    return sorted((tuple(sorted(g)) for g in groups.values()), key=lambda g: (-len(g), g))


def assess(
    vehicles: Iterable[str],
    observed: Iterable[Observed],
    state_ages: Mapping[str, float],
    cfg: QosConfig = QosConfig(),
) -> Assessment:
    vs = sorted(set(vehicles))
    seen = {(o.from_id, o.to_id): o for o in observed if o.from_id in vs and o.to_id in vs and o.from_id != o.to_id}
    links, alerts = [], []
    for a in vs:
        for b in vs:
            if a == b:
                continue
            o = seen.get((a, b))
            if o is None:
                links.append(Link(a, b, math.nan, 1.0, 0.0, False))
                continue
            up = o.age <= cfg.max_age
            loss = min(max(1.0 - o.link_quality, 0.0), 1.0) if up else 1.0
            links.append(Link(a, b, o.latency, loss, (1.0 - loss) * cfg.broadcast_rate if up else 0.0, up))
            if up and loss > cfg.max_loss:
                alerts.append(f"link {a}->{b}: loss {loss:.0%} above {cfg.max_loss:.0%}")
            if up and math.isfinite(o.latency) and o.latency > cfg.max_latency:
                alerts.append(f"link {a}->{b}: latency {o.latency * 1000:.0f} ms above {cfg.max_latency * 1000:.0f} ms")
    up_edges = [(lk.from_id, lk.to_id) for lk in links if lk.connected]
    comps = components(vs, up_edges)
    if len(vs) >= 2:
        for v in vs:
            if not any(v in e for e in up_edges):
                alerts.append(f"{v} is isolated: no link to any other vehicle within {cfg.max_age:g} s")
        if len(comps) > 1:
            alerts.append("team partitioned: " + " | ".join(",".join(c) for c in comps))
    for v in vs:
        age = state_ages.get(v, math.inf)
        if age > cfg.max_state_age:
            alerts.append(f"{v}: no state estimate yet" if math.isinf(age) else f"{v}: state estimate {age:.1f} s old")
    pairs = len(vs) * (len(vs) - 1) / 2
    reach = sum(len(c) * (len(c) - 1) / 2 for c in comps) / pairs if pairs else 1.0
    up_loss = [lk.loss_rate for lk in links if lk.connected]
    quality = reach * (1.0 - (sum(up_loss) / len(up_loss) if up_loss else 0.0)) if pairs else 1.0
    return Assessment(tuple(links), tuple(comps), float(min(max(quality, 0.0), 1.0)), tuple(alerts))
