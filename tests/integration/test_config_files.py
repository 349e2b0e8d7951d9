"""Each agent's config/<agent>.yaml lists every declared parameter with its default."""

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_default_parameter_files_match_the_declarations(ros_env):
    r = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "gen_config.py"), "--check"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stdout + r.stderr
