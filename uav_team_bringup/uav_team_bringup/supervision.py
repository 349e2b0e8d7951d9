"""Restart policy of a supervised process (pure Python, injected clock: times are arguments).

A process that exits is restarted after a back-off that doubles with each
consecutive failure (``backoff_initial`` ... ``backoff_max``); a process that
stayed up for ``stable_after`` seconds starts again from ``backoff_initial``.
After ``max_restarts`` consecutive failures the supervisor gives up on it. An
exit with status 2 is a refused configuration (every agent exits 2 with a
one-line reason when its parameters are wrong): restarting cannot help, so it
is fatal at once.
"""

from __future__ import annotations

from dataclasses import dataclass

from uav_team_bringup.teamfile import Supervision

CONFIG_REFUSED = 2


@dataclass(frozen=True)
class Decision:
    action: str  # "restart" | "give_up" | "fatal"
    delay: float = 0.0  # s before the restart
    reason: str = ""


class RestartPolicy:
    def __init__(self, sup: Supervision, restartable: bool = True) -> None:
        self.sup = sup
        self.restartable = restartable and sup.restart
        self.failures = 0  # consecutive short-lived runs
        self.restarts = 0  # total restarts

    def on_exit(self, returncode: int | None, up_for: float) -> Decision:
        """Decide what to do with a process that exited after `up_for` s with `returncode` (<0: signal)."""
        if returncode == CONFIG_REFUSED:
            return Decision("fatal", reason="exit status 2: the process refused its configuration")
        if not self.restartable:
            return Decision("give_up", reason="not restarted (restart policy)")
        if up_for >= self.sup.stable_after:
            self.failures = 0
        self.failures += 1
        if self.failures > self.sup.max_restarts:
            return Decision(
                "give_up",
                reason=f"{self.failures - 1} restarts in a row, each up less than {self.sup.stable_after:g} s",
            )
        delay = min(self.sup.backoff_max, self.sup.backoff_initial * 2.0 ** (self.failures - 1))
        self.restarts += 1
        return Decision("restart", delay=delay)


def describe_exit(returncode: int | None) -> str:
    import signal

    if returncode is None:
        return "still running"
    if returncode < 0:
        try:
            return f"killed by {signal.Signals(-returncode).name}"
        except ValueError:
            return f"killed by signal {-returncode}"
    return f"exit status {returncode}"
