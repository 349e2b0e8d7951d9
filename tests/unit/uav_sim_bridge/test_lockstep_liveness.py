"""lockstep.py: dead members are dropped within drop_after of wall time and taken back; setpoint timeout."""

from __future__ import annotations

import math
import random

import pytest

from uav_sim_bridge.lockstep import HOLD, RETURN, LockstepMembers, SetpointWatchdog


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_dead_member_dropped_the_team_goes_on_and_it_is_taken_back():
    wall = FakeClock()
    m = LockstepMembers(4.0, wall)
    for v in ("uav1", "uav2", "uav3"):
        m.add(v)
    tick = 0.05
    for k in range(1, 21):  # everyone answers 20 ticks
        for v in ("uav1", "uav2", "uav3"):
            m.answer(v, k * tick)
        wall.t += 0.01
        assert m.waiting_for(k * tick) == [] and m.check(k * tick) == []
    # uav2 dies: the next tick waits for it, never longer than drop_after
    t = 21 * tick
    m.answer("uav1", t)
    m.answer("uav3", t)
    waited = 0.0
    while m.waiting_for(t):
        dropped = m.check(t)
        if dropped:
            break
        wall.t += 0.05
        waited += 0.05
    assert dropped == [("uav2", pytest.approx(4.0 + 0.01 + 0.05, abs=0.06))] and waited <= 4.1
    assert m.waiting_for(t) == [] and m.drops == 1
    for k in range(22, 40):  # the team goes on without waiting
        m.answer("uav1", k * tick)
        m.answer("uav3", k * tick)
        assert m.waiting_for(k * tick) == []
    assert "back in the lockstep" in m.answer("uav2", 39 * tick)
    assert m.readmissions == 1 and not m.dropped
    assert m.waiting_for(40 * tick) == ["uav1", "uav2", "uav3"]


def test_random_campaign_no_tick_waits_longer_than_drop_after():
    """Random deaths, answer latencies and revivals: the wall time a tick waits is bounded by drop_after + one step."""
    rnd = random.Random(3)
    for seed in range(50):
        rnd.seed(seed)
        wall = FakeClock()
        drop_after = rnd.uniform(0.5, 5.0)
        m = LockstepMembers(drop_after, wall)
        ids = [f"uav{i}" for i in range(rnd.randint(1, 8))]
        for v in ids:
            m.add(v)
        alive = {v: True for v in ids}
        step = 0.01
        for k in range(1, 200):
            t = k * 0.05
            for v in ids:
                if rnd.random() < 0.02:
                    alive[v] = not alive[v]
            latency = {v: rnd.uniform(0.0, 0.2) for v in ids}
            start = wall.t
            while True:
                for v in ids:
                    if alive[v] and wall.t - start >= latency[v]:
                        m.answer(v, t)
                m.check(t)
                if not m.waiting_for(t):
                    break
                wall.t += step
            assert wall.t - start <= drop_after + 0.2 + 2 * step, f"seed {seed} tick {k}"
            assert all(v not in m.dropped for v in ids if alive[v] and m.answered[v] >= t)


def test_drop_after_must_be_positive():
    with pytest.raises(ValueError):
        LockstepMembers(0.0, FakeClock())
    with pytest.raises(ValueError):
        LockstepMembers(math.inf, FakeClock())


def test_watchdog_holds_then_returns_streamed_modes_only():
    w = SetpointWatchdog(1.0, 30.0, frozenset({1, 3}))
    w.accepted("uav1", 1, 10.0)  # streamed
    w.accepted("uav2", 2, 10.0)  # a goal mode
    assert w.due(10.9) == []
    assert w.due(11.05) == [("uav1", HOLD, pytest.approx(1.05))]
    assert w.due(20.0) == []  # once
    assert w.due(41.1) == [("uav1", RETURN, pytest.approx(31.1))]
    assert w.due(100.0) == []
    w.accepted("uav1", 3, 100.0)  # a new setpoint ends it
    assert w.due(101.5) == [("uav1", HOLD, pytest.approx(1.5))]


def test_all_dropped_when_the_only_process_dies():
    wall = FakeClock()
    m = LockstepMembers(1.0, wall)
    for v in ("uav1", "uav2"):
        m.add(v)
    assert not m.all_dropped
    wall.t = 2.0
    assert len(m.check(0.05)) == 2 and m.all_dropped
    m.answer("uav1", 0.05)
    assert not m.all_dropped


def test_a_vehicle_model_that_raises_is_frozen_and_the_others_fly_on():
    """A 59 m/s wind raised IndexError in the F450's thrust table and ended the simulator."""
    from pathlib import Path

    import numpy as np

    from uav_sim_bridge.scenario import load_scenario
    from uav_sim_bridge.sim_core import TeamSimulator

    sim = TeamSimulator(load_scenario(Path(__file__).parents[2] / "data" / "pair.yaml"))
    bad = sorted(sim.autopilots)[0]

    def boom(guide):
        raise IndexError("list index out of range")

    sim.autopilots[bad].step = boom
    p0 = {v: s.position.copy() for v, s in sim.states().items()}
    for _ in range(120):
        sim.step()
    assert list(sim.failed) == [bad] and "IndexError" in sim.failed[bad]
    s = sim.states()
    assert np.allclose(s[bad].position, p0[bad])
    assert all(np.linalg.norm(s[v].position - p0[v]) > 5.0 for v in s if v != bad)
