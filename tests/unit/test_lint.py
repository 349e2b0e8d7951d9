"""The code base passes ruff (lint and format) and the type checker (mypy), configured in pyproject.toml."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("cmd", [["check"], ["format", "--check"]], ids=["lint", "format"])
def test_ruff_is_clean(cmd):
    ruff = shutil.which("ruff")
    assert ruff, "ruff is not installed (it is in requirements.txt): run scripts/setup.sh"
    r = subprocess.run([ruff, *cmd, "."], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr


def test_mypy_is_clean(tmp_path):
    # [tool.mypy] in pyproject.toml: the six packages; the modules of its baseline list do not count yet
    r = subprocess.run(
        [sys.executable, "-m", "mypy", "--cache-dir", str(tmp_path / "mypy_cache")],
        cwd=REPO, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert "No module named mypy" not in r.stderr, (
        "mypy is not installed (it is in requirements.txt): run scripts/setup.sh"
    )
    assert r.returncode == 0, r.stdout[-6000:] + r.stderr[-2000:]


def test_test_module_basenames_are_unique():
    # pytest imports test modules by basename (the test folders are not packages): two files with one name
    # make the whole collection fail
    seen: dict[str, Path] = {}
    clashes = []
    for p in sorted((REPO / "tests").rglob("test_*.py")):
        if p.name in seen:
            clashes.append(f"{seen[p.name].relative_to(REPO)} and {p.relative_to(REPO)}")
        seen.setdefault(p.name, p)
    assert not clashes, clashes
