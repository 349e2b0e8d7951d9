"""Communication core: the neighbour table kept from received team broadcasts.

Pure Python. Each received broadcast carries the sender's sequence number and
transmit time; from them the tracker measures, per neighbour, the age of the
newest report, the one-way latency and the link quality (the fraction of the
sender's broadcasts that arrived, over a sliding window of sequence numbers).
Neighbours not heard from for `expiry` seconds leave the table.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Report:
    sender: str
    seq: int
    t_sent: float  # s, sender's stamp
    t_received: float  # s, receiver's clock
    position: tuple[float, float, float]  # m, ENU
    velocity: tuple[float, float, float]  # m/s, ENU
    yaw: float  # rad, ENU
    turn_rate: float = math.nan  # rad/s, CCW (NaN: the sender did not say)


@dataclass(frozen=True)
class NeighborEntry:
    vehicle_id: str
    position: tuple[float, float, float]
    velocity: tuple[float, float, float]
    yaw: float
    age: float  # s since the newest report was sent
    link_quality: float  # [0, 1]
    latency: float  # s, mean over the window
    turn_rate: float = math.nan  # rad/s, CCW, as reported


@dataclass
class _Link:
    last: Report
    window: deque = field(default_factory=deque)  # (seq, latency) of recent receptions


def report_is_valid(r: Report) -> str:
    """'' if the report can be used, else why not."""
    vals = (r.t_sent, r.t_received, *r.position, *r.velocity, r.yaw)
    if not all(math.isfinite(v) for v in vals):
        return "non-finite field"
    if not r.sender:
        return "empty sender id"
    return ""


class NeighborTracker:
    """Neighbour table of one vehicle."""

    def __init__(self, own_id: str, expiry: float = 2.0, window: int = 50) -> None:
        if not (expiry > 0 and math.isfinite(expiry)):
            raise ValueError(f"expiry must be > 0 s, got {expiry}")
        if window < 2:
            raise ValueError(f"window must be >= 2 broadcasts, got {window}")
        self.own_id = own_id
        self.expiry = expiry
        self.window = window
        self._links: dict[str, _Link] = {}
        self.rejected = 0

    def receive(self, r: Report) -> bool:
        """Take one broadcast; False (and counted) if it is invalid, our own, or older than the newest."""
        if report_is_valid(r) or r.sender == self.own_id:
            self.rejected += 1
            return False
        link = self._links.get(r.sender)
        if link is None:
            link = self._links[r.sender] = _Link(r)
        elif r.seq <= link.last.seq:
            if r.seq < link.last.seq - self.window:  # the sender restarted: start over
                link = self._links[r.sender] = _Link(r)
            else:
                return False  # duplicate or reordered old report
        link.last = r
        link.window.append((r.seq, r.t_received - r.t_sent))
        while link.window and link.window[0][0] <= r.seq - self.window:
            link.window.popleft()
        return True

    def table(self, now: float) -> list[NeighborEntry]:
        """Fresh neighbours, sorted by id; expired ones are dropped."""
        out = []
        for vid in sorted(self._links):
            link = self._links[vid]
            age = now - link.last.t_sent
            if age > self.expiry:
                del self._links[vid]
                continue
            seqs = [s for s, _ in link.window]
            expected = seqs[-1] - seqs[0] + 1
            quality = len(seqs) / expected if expected > 0 else 1.0
            latency = sum(lat for _, lat in link.window) / len(link.window)
            r = link.last
            out.append(NeighborEntry(vid, r.position, r.velocity, r.yaw, age, min(1.0, quality), latency, r.turn_rate))
        return out
