"""FDI trusts its evidence only with fresh inputs and an on-time loop; an engine-out false alarm is retracted.

A starved process (a CPU hog on both cores) delivers states in bursts, late statuses and late checks:
the energy residual then spikes although the engine runs. Random campaign: nominal flights with random
starvation patterns raise no alarm; a real engine out under the same starvation is still found.
"""

from __future__ import annotations

import random

import numpy as np

from uav_level2_formation.fdi.detectors import ENGINE_OUT, FaultDetector
from uav_level3_planning.core.readmission import FaultLedger


def starved_flight(det, rng, rnd, t0, t1, engine_out_at=None, starve=True):
    """50 Hz states, 5 Hz status, 10 Hz checks, with random stalls of 0.3-2 s: the held-back states are then
    published at once, stamped at publication (1 ms apart) with the values of their own times - what a starved
    sensing timer does - so the energy rate of the burst is a spike; the held-back checks do not run."""
    out = []
    k, n = int(t0 * 50), int(t1 * 50)
    queue: list = []
    stall_until = -1.0
    wall = 0.0

    def speed(t):
        return 15.0 + 2.0 * np.sin(t / 3.0), 2.0 / 3.0 * np.cos(t / 3.0)  # V, dV/dt

    while k < n:
        t = k / 50
        if starve and t > stall_until and rnd.random() < 0.004:
            stall_until = t + rnd.uniform(0.3, 2.0)
        thr = 0.6 if engine_out_at is None or t < engine_out_at else min(1.0, 0.6 + (t - engine_out_at))
        v, vdot = speed(t)
        edot = det.expected_energy_rate(v, thr, 0.0)
        if engine_out_at is not None and t >= engine_out_at:
            edot -= det.cfg.thrust_power * thr**2 * v
        climb = (edot - v * vdot) / 9.80665 + rng.normal(0, 0.1)
        queue.append(("state", v, climb))
        if k % 10 == 0:
            queue.append(("status", thr, 0.0))
        if t > stall_until:
            burst = len(queue) > 2
            for i, (kind, x, y) in enumerate(queue):
                ts = t + 0.001 * i if burst else t
                if kind == "state":
                    det.on_state(ts, x, y)
                else:
                    det.on_status(ts, x)
            queue.clear()
            if k % 5 == 0:
                wall += 0.1
                out += det.check(t, wall)
        else:
            wall += 0.02  # the stalled loop: wall time goes on, no check runs
        k += 1
    return out


def test_starvation_campaign_no_false_alarm_and_engine_out_still_found():
    rnd, rng = random.Random(11), np.random.default_rng(11)
    false_alarms, missed = [], []
    for seed in range(20):
        rnd.seed(seed)
        det = FaultDetector()
        found = starved_flight(det, rng, rnd, 0.0, 120.0)
        if any(d.active for d in found):
            false_alarms.append(seed)
        assert det.degraded_events > 0  # the starvation was seen
        det = FaultDetector()
        found = starved_flight(det, rng, rnd, 0.0, 60.0, engine_out_at=30.0, starve=seed % 2 == 0)
        hits = [d for d in found if d.fault == ENGINE_OUT and d.active]
        bound = 10.0 if seed % 2 == 0 else 2.0  # starved: evidence counts only between stalls (seen: <= 6.1 s)
        if not hits or not 30.0 < hits[0].t <= 30.0 + bound:
            missed.append(seed)
    assert false_alarms == [] and missed == [], (false_alarms, missed)


def test_unguarded_core_would_false_alarm_under_the_same_starvation():
    """The campaign is not vacuous: with the gates disabled (huge tolerances) the same inputs alarm."""
    from uav_level2_formation.fdi.detectors import FdiConfig

    cfg = FdiConfig(
        input_max_age=1e3,
        status_max_age=1e3,
        max_input_gap=1e3,
        loop_late_factor=1e3,
        loop_wall_late=1e3,
        min_state_rate=0.0,
    )
    rnd, rng = random.Random(11), np.random.default_rng(11)
    alarmed = 0
    for seed in range(20):
        rnd.seed(seed)
        found = starved_flight(FaultDetector(cfg), rng, rnd, 0.0, 120.0)
        alarmed += any(d.active for d in found)
    assert alarmed > 0


def test_engine_out_false_alarm_is_retracted_and_level3_readmits():
    det, rng = FaultDetector(), np.random.default_rng(3)
    rnd = random.Random(0)
    starved_flight(det, rng, rnd, 0.0, 20.0, starve=False)
    # a 2 s engine dip (a transient the model calls an engine out), then a healthy engine
    found = starved_flight(det, rng, rnd, 20.0, 22.0, engine_out_at=20.0, starve=False)
    assert any(d.fault == ENGINE_OUT and d.active for d in found)
    found = starved_flight(det, rng, rnd, 22.0, 35.0, starve=False)
    cleared = [d for d in found if d.fault == ENGINE_OUT and not d.active]
    assert [d.retracted for d in cleared] == [False, True], cleared
    led = FaultLedger(delay=0.0)
    assert led.detected("uav2", "engine_out")
    assert not led.cleared("uav2", "engine_out", 30.0)  # a plain clearing: sticky, stays out
    assert led.cleared("uav2", "engine_out", 35.0, retracted=True) and "uav2" not in led.lost


def test_a_real_engine_out_is_never_retracted():
    det, rng = FaultDetector(), np.random.default_rng(5)
    rnd = random.Random(0)
    starved_flight(det, rng, rnd, 0.0, 20.0, starve=False)
    found = starved_flight(det, rng, rnd, 20.0, 80.0, engine_out_at=20.0, starve=False)
    assert [(d.active, d.retracted) for d in found if d.fault == ENGINE_OUT] == [(True, False)]
