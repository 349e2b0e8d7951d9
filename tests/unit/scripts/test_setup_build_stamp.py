"""scripts/setup.sh skips colcon unless something a --symlink-install build depends on changed.

The stamp function is taken from setup.sh itself and run on a small package tree: editing an
existing source file keeps the stamp; a new file, an edited package.xml / setup.py / .msg changes it.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

SETUP = Path(__file__).resolve().parents[3] / "scripts" / "setup.sh"


def _stamp(root: Path) -> str:
    fn = re.search(r"^build_stamp\(\) \{.*?^\}", SETUP.read_text(), re.S | re.M)
    assert fn, "build_stamp() not found in setup.sh"
    script = f'ROOT="{root}"; MODE=venv; PY=python3; SKIP=()\n{fn.group(0)}\nbuild_stamp\n'
    return subprocess.run(["bash", "-c", script], capture_output=True, text=True, check=True).stdout.strip()


def test_stamp_follows_build_inputs_not_source_edits(tmp_path):
    pkg = tmp_path / "pkg_a"
    (pkg / "pkg_a").mkdir(parents=True)
    (pkg / "msg").mkdir()
    (pkg / "package.xml").write_text("<package/>")
    (pkg / "setup.py").write_text("setup()")
    (pkg / "pkg_a" / "mod.py").write_text("x = 1\n")
    (pkg / "msg" / "A.msg").write_text("int32 a\n")
    (tmp_path / "build").mkdir()
    (tmp_path / "build" / "ignored.txt").write_text("")
    s0 = _stamp(tmp_path)
    assert len(s0) == 64
    (pkg / "pkg_a" / "mod.py").write_text("x = 2\n")  # a source edit: symlinked, no build
    (pkg / "pkg_a" / "__pycache__").mkdir()
    (pkg / "pkg_a" / "__pycache__" / "mod.cpython-311.pyc").write_text("")
    (tmp_path / "build" / "other.txt").write_text("")
    assert _stamp(tmp_path) == s0
    changes = [
        lambda: (pkg / "pkg_a" / "new.py").write_text(""),  # a new module needs its symlink
        lambda: (pkg / "msg" / "A.msg").write_text("int64 a\n"),
        lambda: (pkg / "setup.py").write_text("setup(name='x')"),
        lambda: (pkg / "package.xml").write_text("<package format='3'/>"),
    ]
    seen = {s0}
    for change in changes:
        change()
        s = _stamp(tmp_path)
        assert s not in seen
        seen.add(s)
