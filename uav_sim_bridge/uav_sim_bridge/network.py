"""Network emulator core: which broadcast reaches which vehicle, when (no ROS).

Every broadcast a vehicle sends is offered to each other known vehicle over the
directed link sender -> receiver. On each link, in this order:

0. **link down** - the sender or the receiver has its radio down (the simulator's
   comm_loss fault, `set_link_down`): dropped, in both directions.
1. **partition** - sender and receiver in different groups of an active
   partition: blocked. Groups are sets of ids; the ids no group lists form one
   more group together. Several active partitions combine: a link is blocked if
   any of them separates its ends.
2. **range** - the distance between the sender's position (from this broadcast)
   and the receiver's newest known position (from its own last broadcast) is
   above ``range``: out of range. A receiver whose position is not known yet
   (it has never sent) is treated as in range.
3. **loss** - lost with probability ``loss``, independently per link and message.
4. **bandwidth** - a channel of ``bandwidth`` bytes/s, one per receiver (shared
   by everything it receives) or one per link (``bandwidth_scope``), sends the
   message's serialized bytes after the ones already queued; a message that
   would wait longer than ``queue_limit`` is dropped.
5. **latency** - delivery at the end of transmission plus a latency drawn
   uniformly from ``[latency_mean - latency_jitter, latency_mean + latency_jitter]``
   (clipped at 0). With jitter, messages on a link may be delivered out of order.

Randomness: one generator per directed link, seeded from (seed, sender, receiver),
and two draws per offered message whatever its fate. The outcomes on a link so
depend only on the seed and the messages offered on that link: the same seed and
input give the same deliveries, and adding a vehicle leaves the other links'
draws unchanged.

Statistics are measured, not configured: per link, over a sliding window of
``stats_window`` seconds, the fraction of offered messages dropped (for any of
the reasons above), the latency from offer to actual delivery (the time `due` is
called with), the delivered message and byte rates, and whether the link
delivered anything within ``connected_timeout``.

Time is any monotonic clock in seconds (the node passes its own clock: sim time
under the simulator).
"""

from __future__ import annotations

import heapq
import math
import random
from collections import Counter, deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

#: Why a message was not delivered (keys of the drop counters).
LINK_DOWN = "link_down"
PARTITION = "partition"
RANGE = "range"
LOSS = "loss"
BANDWIDTH = "bandwidth"
DROP_REASONS = (LINK_DOWN, PARTITION, RANGE, LOSS, BANDWIDTH)

BANDWIDTH_SCOPES = ("receiver", "link")

Groups = tuple[frozenset[str], ...]
Position = tuple[float, float, float]


@dataclass(frozen=True)
class LinkModel:
    """The configured behaviour of every link (SI units; 0 disables range and bandwidth)."""

    range: float = 0.0  # m; 0 = unlimited
    loss: float = 0.0  # probability in [0, 1]
    latency_mean: float = 0.0  # s
    latency_jitter: float = 0.0  # s, half-width of the uniform spread
    bandwidth: float = 0.0  # bytes/s; 0 = unlimited
    bandwidth_scope: str = "receiver"  # "receiver" or "link"
    queue_limit: float = 1.0  # s a message may wait for bandwidth before it is dropped

    def validate(self) -> LinkModel:
        """Self, or ValueError naming the field, its value and what it must be."""
        for name in ("range", "latency_mean", "latency_jitter", "bandwidth", "queue_limit"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name}: expected a finite number >= 0, got {v}")
        if not (0.0 <= self.loss <= 1.0):
            raise ValueError(f"loss: expected a probability in [0, 1], got {self.loss}")
        if self.bandwidth_scope not in BANDWIDTH_SCOPES:
            raise ValueError(f"bandwidth_scope: expected one of {list(BANDWIDTH_SCOPES)}, got {self.bandwidth_scope!r}")
        return self


@dataclass(frozen=True)
class PartitionWindow:
    """A partition active for start <= t < end."""

    start: float
    end: float
    groups: Groups


def parse_groups(text: str) -> Groups:
    """``"uav1,uav2|uav3"`` -> ({uav1, uav2}, {uav3}); ``""`` -> () (no partition).

    ValueError for an empty group or an id listed twice.
    """
    text = text.strip()
    if not text:
        return ()
    groups: list[frozenset[str]] = []
    seen: set[str] = set()
    for i, part in enumerate(text.split("|")):
        ids = [x.strip() for x in part.split(",")]
        if not all(ids):
            raise ValueError(f"group {i + 1} of {text!r} has an empty vehicle id (groups: 'a,b|c', ids by ',')")
        twice = seen.intersection(ids) | {x for x in ids if ids.count(x) > 1}
        if twice:
            raise ValueError(f"{text!r} lists {sorted(twice)} more than once; a vehicle is in one group")
        seen.update(ids)
        groups.append(frozenset(ids))
    return tuple(groups)


def parse_schedule(entries: Iterable[str]) -> tuple[PartitionWindow, ...]:
    """Entries ``"START END GROUPS"`` (s; END may be ``inf``) -> windows; empty entries are skipped.

    ValueError naming the entry for a malformed one.
    """
    out = []
    for k, entry in enumerate(entries):
        if not entry.strip():
            continue
        fields = entry.split(None, 2)
        where = f"entry {k} {entry!r}"
        if len(fields) != 3:
            raise ValueError(f"{where}: expected 'START END GROUPS', e.g. '10 30 uav1,uav2|uav3'")
        try:
            start, end = float(fields[0]), float(fields[1])
        except ValueError:
            raise ValueError(f"{where}: START and END must be numbers (s), END may be 'inf'") from None
        if not (math.isfinite(start) and start >= 0.0 and end > start):
            raise ValueError(f"{where}: expected 0 <= START < END, got START={start:g} END={end:g}")
        try:
            groups = parse_groups(fields[2])
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
        out.append(PartitionWindow(start, end, groups))
    return tuple(out)


def separates(groups: Groups, a: str, b: str) -> bool:
    """True if the partition puts a and b in different groups (unlisted ids share one group)."""
    ga = next((i for i, g in enumerate(groups) if a in g), -1)
    gb = next((i for i, g in enumerate(groups) if b in g), -1)
    return ga != gb


@dataclass(frozen=True)
class Delivery:
    """A message due at its receiver."""

    sender: str
    receiver: str
    offered_at: float  # s
    deliver_at: float  # s, as scheduled
    size: int  # bytes
    payload: Any = None


@dataclass(frozen=True)
class LinkStats:
    """What one directed link did over the statistics window (NaN where nothing was measured)."""

    sender: str
    receiver: str
    offered: int
    delivered: int
    dropped: dict[str, int]  # reason -> count (offers in the window)
    loss_rate: float  # dropped / offered, NaN if nothing was offered
    latency_mean: float  # s, NaN if nothing was delivered
    latency_max: float  # s, NaN if nothing was delivered
    rate: float  # Hz, messages delivered per second
    bandwidth: float  # bytes/s delivered
    connected: bool  # delivered something within connected_timeout


@dataclass
class _Link:
    rng: random.Random
    offers: deque = field(default_factory=deque)  # (t, reason or None)
    deliveries: deque = field(default_factory=deque)  # (t, latency, size)
    first_offer: float | None = None
    last_delivery: float | None = None
    totals: Counter = field(default_factory=Counter)  # offered, delivered, bytes, and each drop reason


class NetworkModel:
    """Links between the known vehicles, the in-flight messages and their statistics."""

    def __init__(
        self,
        link: LinkModel | None = None,
        seed: int = 0,
        vehicles: Iterable[str] = (),
        schedule: Sequence[PartitionWindow] = (),
        stats_window: float = 5.0,
        connected_timeout: float = 1.0,
    ) -> None:
        if not (stats_window > 0 and connected_timeout > 0):
            raise ValueError(
                f"stats_window and connected_timeout must be > 0 s, got {stats_window}, {connected_timeout}"
            )
        self.link = (link or LinkModel()).validate()
        self.seed = int(seed)
        self.stats_window = float(stats_window)
        self.connected_timeout = float(connected_timeout)
        self.schedule: tuple[PartitionWindow, ...] = tuple(schedule)
        self.partition: Groups = ()  # set at run time, on top of the schedule
        self._down: set[str] = set()  # vehicles whose radio is down
        self._vehicles: list[str] = []
        self._positions: dict[str, Position] = {}
        self._links: dict[tuple[str, str], _Link] = {}
        self._busy: dict[Any, float] = {}  # bandwidth channel -> time its queue is sent
        self._heap: list[tuple[float, int, Delivery]] = []
        self._count = 0
        for v in vehicles:
            self.add_vehicle(v)

    # -- configuration ------------------------------------------------------------
    @property
    def vehicles(self) -> tuple[str, ...]:
        """Every known vehicle, sorted."""
        return tuple(self._vehicles)

    def add_vehicle(self, vehicle_id: str) -> bool:
        """Know a vehicle (as receiver and sender); True if it was new."""
        if vehicle_id in self._vehicles:
            return False
        self._vehicles.append(vehicle_id)
        self._vehicles.sort()
        return True

    def set_link(self, link: LinkModel) -> None:
        """Change the link model from now on (messages in flight keep their schedule)."""
        self.link = link.validate()

    def set_link_down(self, vehicle_id: str, down: bool) -> None:
        """Take a vehicle's radio down (nothing from or to it gets through) or bring it back up."""
        if down:
            self._down.add(vehicle_id)
        else:
            self._down.discard(vehicle_id)

    @property
    def links_down(self) -> frozenset[str]:
        """The vehicles whose radio is down."""
        return frozenset(self._down)

    def set_partition(self, groups: Groups) -> None:
        self.partition = tuple(groups)

    def set_schedule(self, schedule: Sequence[PartitionWindow]) -> None:
        self.schedule = tuple(schedule)

    def active_partitions(self, t: float) -> list[Groups]:
        """The partitions in force at t: the run-time one and every scheduled window containing t."""
        out = [w.groups for w in self.schedule if w.start <= t < w.end and w.groups]
        if self.partition:
            out.append(self.partition)
        return out

    def separated(self, a: str, b: str, t: float) -> bool:
        return any(separates(g, a, b) for g in self.active_partitions(t))

    def position(self, vehicle_id: str) -> Position | None:
        return self._positions.get(vehicle_id)

    # -- traffic ------------------------------------------------------------------
    def _link_state(self, sender: str, receiver: str) -> _Link:
        key = (sender, receiver)
        st = self._links.get(key)
        if st is None:
            # str seeds are hashed with SHA-512 by `random`: stable across runs and platforms.
            st = self._links[key] = _Link(rng=random.Random(f"{self.seed}:{sender}>{receiver}"))
        return st

    def offer(
        self, sender: str, t: float, pos: Sequence[float] | None, size: int, payload: Any = None
    ) -> list[tuple[str, float]]:
        """A broadcast from `sender` at time t (s) from position pos (m, or None if unknown) of `size` bytes.

        Schedules it for every other known vehicle it reaches; returns those
        (receiver, deliver_at) in receiver order. The sender becomes known.
        """
        self.add_vehicle(sender)
        if pos is not None:
            p = tuple(float(x) for x in pos)
            if len(p) == 3 and all(math.isfinite(x) for x in p):
                self._positions[sender] = p  # type: ignore[assignment]
        here = self._positions.get(sender)
        m = self.link
        partitions = self.active_partitions(t)
        out: list[tuple[str, float]] = []
        for r in self._vehicles:
            if r == sender:
                continue
            st = self._link_state(sender, r)
            u_loss, u_lat = st.rng.random(), st.rng.random()  # always both: the stream stays aligned
            reason = None
            deliver_at = math.nan
            there = self._positions.get(r)
            if sender in self._down or r in self._down:
                reason = LINK_DOWN
            elif any(separates(g, sender, r) for g in partitions):
                reason = PARTITION
            elif m.range > 0.0 and here is not None and there is not None and math.dist(here, there) > m.range:
                reason = RANGE
            elif u_loss < m.loss:
                reason = LOSS
            else:
                ready = t
                if m.bandwidth > 0.0:
                    channel = r if m.bandwidth_scope == "receiver" else (sender, r)
                    start = max(t, self._busy.get(channel, -math.inf))
                    if start - t > m.queue_limit:
                        reason = BANDWIDTH
                    else:
                        ready = self._busy[channel] = start + size / m.bandwidth
                if reason is None:
                    latency = max(0.0, m.latency_mean + m.latency_jitter * (2.0 * u_lat - 1.0))
                    deliver_at = ready + latency
            self._record_offer(st, t, reason)
            if reason is None:
                self._count += 1
                d = Delivery(sender, r, t, deliver_at, int(size), payload)
                heapq.heappush(self._heap, (deliver_at, self._count, d))
                out.append((r, deliver_at))
        return out

    def due(self, t: float) -> list[Delivery]:
        """Every message due by t, in delivery order; their delivery is recorded at t."""
        out = []
        while self._heap and self._heap[0][0] <= t:
            d = heapq.heappop(self._heap)[2]
            st = self._link_state(d.sender, d.receiver)
            st.deliveries.append((t, t - d.offered_at, d.size))
            st.last_delivery = t
            st.totals["delivered"] += 1
            st.totals["bytes"] += d.size
            self._prune(st, t)
            out.append(d)
        return out

    def next_due(self) -> float | None:
        """When the next message in flight is due (s), None if none is."""
        return self._heap[0][0] if self._heap else None

    @property
    def in_flight(self) -> int:
        return len(self._heap)

    # -- statistics ---------------------------------------------------------------
    def _record_offer(self, st: _Link, t: float, reason: str | None) -> None:
        if st.first_offer is None:
            st.first_offer = t
        st.offers.append((t, reason))
        st.totals["offered"] += 1
        if reason is not None:
            st.totals[reason] += 1
        self._prune(st, t)

    def _prune(self, st: _Link, t: float) -> None:
        old = t - self.stats_window
        while st.offers and st.offers[0][0] < old:
            st.offers.popleft()
        while st.deliveries and st.deliveries[0][0] < old:
            st.deliveries.popleft()

    def totals(self, sender: str, receiver: str) -> Counter:
        """Counts since the start on one link: offered, delivered, bytes and each drop reason."""
        st = self._links.get((sender, receiver))
        return Counter(st.totals) if st else Counter()

    def link_stats(self, t: float) -> list[LinkStats]:
        """Statistics of every directed link between known vehicles over (t - stats_window, t]."""
        out = []
        for s in self._vehicles:
            for r in self._vehicles:
                if s != r:
                    out.append(self._stats(s, r, t))
        return out

    def _stats(self, s: str, r: str, t: float) -> LinkStats:
        st = self._links.get((s, r))
        nan = math.nan
        if st is None:
            return LinkStats(s, r, 0, 0, dict.fromkeys(DROP_REASONS, 0), nan, nan, nan, 0.0, 0.0, False)
        self._prune(st, t)
        dropped = dict.fromkeys(DROP_REASONS, 0)
        for _, reason in st.offers:
            if reason is not None:
                dropped[reason] += 1
        n_off, n_del = len(st.offers), len(st.deliveries)
        lat = [x[1] for x in st.deliveries]
        span = self.stats_window
        if st.first_offer is not None and t - st.first_offer < span:
            span = max(t - st.first_offer, 1e-9)  # the link is younger than the window
        return LinkStats(
            sender=s,
            receiver=r,
            offered=n_off,
            delivered=n_del,
            dropped=dropped,
            loss_rate=sum(dropped.values()) / n_off if n_off else nan,
            latency_mean=sum(lat) / n_del if n_del else nan,
            latency_max=max(lat) if n_del else nan,
            rate=n_del / span,
            bandwidth=sum(x[2] for x in st.deliveries) / span,
            connected=st.last_delivery is not None and t - st.last_delivery <= self.connected_timeout,
        )
