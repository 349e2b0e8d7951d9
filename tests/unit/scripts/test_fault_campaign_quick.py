"""scripts/fault_campaign.py --quick: every agent, simulator service and file kind against hostile inputs.

The acceptance of issue 12: 0 agent deaths and 0 wrong actions over the whole matrix (about 1,900 inputs),
each refusal naming the input and the reason. Runs in about a minute (a subprocess: one rclpy context).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]


def test_quick_campaign_has_no_agent_death_and_no_wrong_action():
    r = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "fault_campaign.py"), "--quick"],
        capture_output=True, text=True, timeout=600, env=dict(os.environ),
    )  # fmt: skip
    print(r.stdout)
    assert "| total" in r.stdout, r.stdout + r.stderr[-3000:]
    total = next(line for line in r.stdout.splitlines() if line.startswith("| total"))
    cells = [c.strip() for c in total.strip("|").split("|")]
    tried, deaths, wrong, clear = (int(c) for c in cells[1:5])
    assert tried > 1000 and clear > tried // 2, total
    assert deaths == 0 and wrong == 0, r.stdout
    assert r.returncode == 0


def test_dropped_for_good_reads_the_planners_revision_reasons():
    sys.path.insert(0, str(ROOT / "scripts"))
    from fault_campaign import dropped_for_good

    ids = ("uav1", "uav2", "uav3")
    reasons = ["initial", "t1 localized at (-200, -230) m, 1-sigma 3.0 m from 3 vehicles", "engine_out uav2"]
    assert dropped_for_good(reasons, ids, {"uav2"}) == []  # the injected fault: not a false drop
    assert dropped_for_good([*reasons, "engine_out uav1"], ids, {"uav2"}) == ["uav1"]
    assert dropped_for_good([*reasons, "engine_out uav1", "engine_out retracted uav1"], ids, {"uav2"}) == []
    assert dropped_for_good(["gps_loss uav3", "fault cleared uav3 (for 10 s)"], ids, set()) == []
    assert dropped_for_good(["gps_loss uav3", "gps_loss cleared uav3", "comm_loss uav3"], ids, set()) == ["uav3"]


def test_canary_losses_tell_the_last_chunk_and_a_dead_recorder_from_a_loss():
    sys.path.insert(0, str(ROOT / "scripts"))
    from fault_campaign import canary_losses

    s = 1_000_000_000
    sent = [(n, n * s // 10) for n in range(1, 101)]  # 10 Hz, message n at n / 10 s
    kill = 60 * s // 10 + s // 20  # the recorder killed at 6.05 s (after message 60)
    recorded = set(range(3, 51)) | set(range(71, 101))  # 1-2 before it subscribed; 51-60 unflushed; 61-70 down
    got = canary_losses(sent, recorded - {20}, [kill], allowance=3.0)
    assert (got["before"], got["last_chunk"], got["down"], got["lost"]) == (2, 10, 10, 1)
    assert got["lost_numbers"] == [20] and abs(got["last_chunk_s"] - 0.95) < 1e-9
    # More than the allowance before the kill is not the last chunk: lost.
    got = canary_losses(sent, set(range(3, 31)) | set(range(71, 101)), [kill], allowance=3.0)
    assert (got["last_chunk"], got["lost"], got["down"]) == (30, 0, 10)
    got = canary_losses(sent, set(range(3, 31)) | set(range(71, 101)), [kill], allowance=1.0)
    assert got["lost"] == 20 and got["last_chunk"] == 10
    assert canary_losses(sent, set(), [])["lost"] == 100  # nothing recorded at all
