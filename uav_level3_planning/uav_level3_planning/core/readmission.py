"""Which vehicles are out of the plan because of a fault, and when they may come back (level 3; pure Python).

A FaultReport that requests a re-plan takes the vehicle out at once. Its
clearing brings it back only after the fault has stayed cleared for
``delay`` seconds: a detector that flaps near its threshold (an engine-out
residual of a gliding aircraft, a GPS fix that comes and goes) must not make
level 3 hand the vehicle its tasks back and take them away again every few
seconds. ``delay`` = 0 re-admits at the clearing, as before.

Faults in ``sticky`` (default: engine_out) keep the vehicle out for the rest of
the mission whatever FDI says later: an engine that failed in flight does not
come back by itself, and its "clearing" is a flight phase the detector's model
does not describe (a glide at constant energy rate, the aircraft on the ground).
A new mission (:meth:`clear`) starts with every vehicle in. A clearing that
FDI marks as a *retraction* of a false alarm (``retracted``: FaultReport active
false with replan_requested true; FDI confirmed the vehicle healthy) re-admits
the vehicle even from a sticky fault.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass
class FaultLedger:
    delay: float = 0.0  # s a cleared fault must stay cleared before the vehicle is planned in again
    sticky: frozenset[str] = frozenset({"engine_out"})  # faults whose vehicle stays out whatever FDI says later
    lost: dict[str, str] = field(default_factory=dict)  # vehicle -> fault name that took it out
    returning: set[str] = field(default_factory=set)  # lost vehicles whose FDI action is to return home
    _cleared_at: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.delay) and self.delay >= 0):
            raise ValueError(f"re-admission delay must be a finite number >= 0 s, got {self.delay}")

    def detected(self, vehicle: str, fault: str, returning: bool = False) -> bool:
        """A fault that requests a re-plan; True if this takes the vehicle out now (re-plan)."""
        if vehicle in self.lost:
            if self.lost[vehicle] == fault:
                self._cleared_at.pop(vehicle, None)  # back before it was re-admitted: it stays out
            return False
        self.lost[vehicle] = fault
        if returning:
            self.returning.add(vehicle)
        return True

    def cleared(self, vehicle: str, fault: str, now: float, retracted: bool = False) -> bool:
        """The fault cleared; True if the vehicle is back at once (re-plan), else it waits for `delay`.

        A sticky fault stays unless FDI `retracted` it (a false alarm)."""
        if self.lost.get(vehicle) != fault or (fault in self.sticky and not retracted):
            return False
        self._cleared_at[vehicle] = now
        return self.due(now) == [vehicle]

    def due(self, now: float) -> list[str]:
        """Vehicles whose fault has stayed cleared for `delay` s: re-admitted now (call it periodically)."""
        back = [v for v, t in self._cleared_at.items() if now - t >= self.delay - 1e-9]
        for v in back:
            del self._cleared_at[v]
            del self.lost[v]
            self.returning.discard(v)
        return back

    def clear(self) -> None:
        self.lost.clear()
        self.returning.clear()
        self._cleared_at.clear()


__all__ = ["FaultLedger"]
