"""Liveness of the simulator's lockstep and of its simulated autopilots (pure, injected clocks).

`LockstepMembers`: who a lockstep tick waits for. A member that has not answered
(any setpoint) for `drop_after` seconds of *wall* time is dropped: the ticks stop
waiting for it and the team goes on; its vehicle keeps flying under its autopilot
(see `SetpointWatchdog`). A dropped member that answers again is taken back at
once. So a tick never waits longer than `drop_after` (plus one answer's latency)
on a dead member: one dead level-1 process used to run the team at RTF 0.009.
A simulator restarted from a checkpoint (simulated time back by up to one
checkpoint period) starts with fresh members and waits for every controller
again; an answer stamped after the simulated time (`answer(..., sim_time)`: sent
before the restart) proves its sender alive but answers no tick (`stale`).

`SetpointWatchdog`: the simulated autopilot's setpoint timeout, in *simulated*
time. A streamed mode (HEADING_ALT_SPEED, VELOCITY: meaningful only while it is
refreshed) without a new setpoint for `timeout` seconds turns into HOLD (loiter /
hover where it is); after `return_after` more seconds without a setpoint, RETURN
(home). Goal modes (POSITION, ORBIT, HOLD, LAND, TAKEOFF, RETURN) end safely on
their own and are left alone. A new setpoint ends the hold.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field


@dataclass
class LockstepMembers:
    drop_after: float  # s of wall time without an answer
    clock: Callable[[], float]  # wall clock (time.monotonic in the node)
    answered: dict[str, float] = field(default_factory=dict)  # member -> newest setpoint stamp (sim s)
    last_heard: dict[str, float] = field(default_factory=dict)  # member -> wall time of its newest answer
    dropped: dict[str, float] = field(default_factory=dict)  # member -> wall time it was dropped
    drops: int = 0
    readmissions: int = 0
    stale: int = 0  # answers stamped after the simulated time (sent before a resume from a checkpoint)

    def __post_init__(self) -> None:
        if not (self.drop_after > 0 and math.isfinite(self.drop_after)):
            raise ValueError(f"drop_after must be a finite number > 0 s, got {self.drop_after}")

    @property
    def members(self) -> list[str]:
        return list(self.answered)

    def add(self, vid: str) -> None:
        """A member from now on (its silence is counted from now)."""
        self.answered.setdefault(vid, -math.inf)
        self.last_heard[vid] = self.clock()
        self.dropped.pop(vid, None)

    def remove(self, vid: str) -> None:
        for d in (self.answered, self.last_heard, self.dropped):
            d.pop(vid, None)

    def restart_clock(self, members: Iterable[str] | None = None) -> None:
        """Count silence from now (e.g. when the lockstep starts after the start-up wait)."""
        now = self.clock()
        for v in self.answered if members is None else members:
            if v in self.answered:
                self.last_heard[v] = now

    def answer(self, vid: str, stamp: float, sim_time: float = math.inf) -> str:
        """A setpoint from `vid` stamped `stamp`; returns a message if this re-admits a dropped member.

        A stamp after `sim_time` (the simulator's time now) is of another time line - sent before the
        simulator resumed from a checkpoint: the member is heard (alive), but no tick counts as answered.
        """
        if vid not in self.answered:
            self.add(vid)
        if stamp > sim_time + 1e-6:
            self.stale += 1
        else:
            self.answered[vid] = max(self.answered[vid], stamp)
        self.last_heard[vid] = self.clock()
        if vid in self.dropped:
            away = self.clock() - self.dropped.pop(vid)
            self.readmissions += 1
            return f"{vid} answers again after {away:.1f} s: back in the lockstep"
        return ""

    @property
    def all_dropped(self) -> bool:
        """Every member is dropped (e.g. the one process hosting every vehicle's controller died)."""
        return bool(self.answered) and len(self.dropped) == len(self.answered)

    def waiting_for(self, t: float) -> list[str]:
        """Live members that have not answered tick t yet."""
        return [v for v, a in self.answered.items() if v not in self.dropped and a < t - 1e-6]

    def check(self, t: float) -> list[tuple[str, float]]:
        """Drop the members tick t waits for that have been silent too long; returns (member, silence)."""
        now = self.clock()
        out = []
        for v in self.waiting_for(t):
            silence = now - self.last_heard[v]
            if silence > self.drop_after:
                self.dropped[v] = now
                self.drops += 1
                out.append((v, silence))
        return out


STREAMED, HOLD, RETURN = "streamed", "hold", "return"


@dataclass
class SetpointWatchdog:
    timeout: float  # s (simulated) without a setpoint before a streamed mode holds
    return_after: float  # s (simulated) more before it returns home
    streamed_modes: frozenset[int]
    last: dict[str, float] = field(default_factory=dict)  # vehicle -> sim time of its newest accepted setpoint
    mode: dict[str, int] = field(default_factory=dict)  # vehicle -> that setpoint's mode
    state: dict[str, str] = field(default_factory=dict)  # vehicle -> "", HOLD or RETURN (what the watchdog did)

    def __post_init__(self) -> None:
        for name in ("timeout", "return_after"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"{name} must be a finite number > 0 s, got {v}")

    def accepted(self, vid: str, mode: int, t: float) -> None:
        self.last[vid], self.mode[vid], self.state[vid] = t, mode, ""

    def forget(self, vid: str) -> None:
        for d in (self.last, self.mode, self.state):
            d.pop(vid, None)

    def due(self, t: float) -> list[tuple[str, str, float]]:
        """(vehicle, HOLD or RETURN, age) for each vehicle whose autopilot must act now (once per step)."""
        out = []
        for vid, t0 in self.last.items():
            if self.mode[vid] not in self.streamed_modes:
                continue
            age = t - t0
            st = self.state.get(vid, "")
            if st == "" and age > self.timeout:
                self.state[vid] = HOLD
                out.append((vid, HOLD, age))
            elif st == HOLD and age > self.timeout + self.return_after:
                self.state[vid] = RETURN
                out.append((vid, RETURN, age))
        return out
