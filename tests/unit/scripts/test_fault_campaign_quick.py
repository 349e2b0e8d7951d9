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
