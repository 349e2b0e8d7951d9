"""scripts/reproduce_seeds.py --quick (issue 13, deliverable 7): every claim of the three seeds has a row.

Runs the quick mode in-process (short runs, no JSBSim) and checks the table:
every seed present, every row with a section, a model and one of the four
verdicts, the seed-002 6-DOF rows present (not run in --quick), the figures
written.  No timed assertion (the full run's time is printed by the script).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[3] / "scripts" / "reproduce_seeds.py"
VERDICTS = ("reproduced", "refuted", "not applicable", "not run (--quick)")


def test_quick_report_has_a_row_with_a_verdict_for_every_claim(tmp_path: Path) -> None:
    spec = importlib.util.spec_from_file_location("reproduce_seeds", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    sys.modules[spec.name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    assert mod.main(["--quick", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "report.md").read_text()
    rows = [line for line in text.splitlines() if line.startswith("| 00")]
    seeds = {r.split("|")[1].strip() for r in rows}
    assert seeds == {"000", "001", "002"}, seeds
    for r in rows:
        cells = [c.strip() for c in r.strip("|").split("|")]
        assert len(cells) == 7, r
        assert cells[1] and cells[3], r
        assert cells[4].strip("*") in VERDICTS, r
    joined = "\n".join(rows)
    for needle in (
        "Fig. 13",
        "Figs. 5 and 7",
        "Figs. 9 and 10",
        "Figs. 11 and 12",
        "Theorem 1",
        "Theorem 2",
        "Fig. 6 (c, d)",
        "Sec. IV (framework",
        "Conclusion (reachability)",
    ):
        assert needle in joined, needle
    assert (tmp_path / "s000_fig13.png").is_file()
