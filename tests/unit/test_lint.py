"""The code base passes ruff (lint and format), configured in pyproject.toml."""

import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("cmd", [["check"], ["format", "--check"]], ids=["lint", "format"])
def test_ruff_is_clean(cmd):
    ruff = shutil.which("ruff")
    assert ruff, "ruff is not installed (it is in requirements.txt): run scripts/setup.sh"
    r = subprocess.run([ruff, *cmd, "."], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
