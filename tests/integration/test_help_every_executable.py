"""Every console_scripts entry point of the workspace: `--help` and bad arguments, through `ros2 run`.

- `--help` exits 0 and prints a usage, the executable's parameters (for an agent: each parameter
  of its PARAMS, marked live or read-only) and an example command;
- an unknown `--ros-args` flag, and a `-p` rule that does not parse, exit non-zero with a short
  message on stderr: no Python traceback.
"""

from __future__ import annotations

import ast
import importlib
import os
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _entry_points() -> list[tuple[str, str, str]]:
    """(package, executable, module) of every built package's console_scripts."""
    out = []
    for setup in sorted(REPO.glob("uav_*/setup.py")):
        pkg = setup.parent.name
        if not (REPO / "install" / pkg / "lib" / pkg).is_dir():
            continue  # a package not built in this workspace
        tree = ast.parse(setup.read_text())
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Constant)
                and isinstance(node.value, str)
                and "=" in node.value
                and ":" in node.value
            ):
                name, _, target = node.value.partition("=")
                name, module = name.strip(), target.strip().split(":")[0]
                if name.isidentifier() and module.startswith(pkg):
                    out.append((pkg, name, module))
    return out


ENTRY_POINTS = _entry_points()
RULE_SAMPLE = ("communication_agent", "level3_stack", "level2_stack", "sim_bridge", "recorder")


def _run(pkg: str, exe: str, *args: str) -> subprocess.CompletedProcess:
    """The run's result; a run that does not end in 300 s (a loaded machine) is a result too, not an error
    of the module fixture (which pytest would then repeat for every test)."""
    env = dict(os.environ, ROS_DOMAIN_ID=os.environ.get("UAV_TEST_DOMAIN_ID", "37"))
    cmd = ["ros2", "run", pkg, exe, *args]
    try:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired as exc:
        out = exc.stdout.decode(errors="replace") if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        return subprocess.CompletedProcess(cmd, -1, out, "did not end within 300 s")


@pytest.fixture(scope="module")
def outcomes(ros_env):
    # A bad -p rule goes the same way (uav_team_common.cli.init) as a bad flag: one executable per kind
    # of main (single agent, team stack, vehicle stack, sim_bridge's own, commander) is enough for it.
    cases = [(p, e, m, a) for p, e, m in ENTRY_POINTS for a in ("help", "flag")]
    cases += [(p, e, m, "rule") for p, e, m in ENTRY_POINTS if e in RULE_SAMPLE]
    argv = {"help": ("--help",), "flag": ("--ros-args", "--no-such-flag"), "rule": ("--ros-args", "-p", "rate:=[1,a")}
    extra = {"commander": ("watch",)}  # commander needs a subcommand before its ROS arguments

    def one(case):
        pkg, exe, _, kind = case
        pre = extra.get(exe, ()) if kind != "help" else ()
        pre = (*pre, "--vehicles", "uav1") if exe.endswith("_stack") and kind != "help" else pre
        return case, _run(pkg, exe, *pre, *argv[kind])

    with ThreadPoolExecutor(max_workers=3) as pool:
        return {(c[1], c[3]): r for c, r in pool.map(one, cases)}


def test_the_workspace_has_entry_points():
    assert len(ENTRY_POINTS) >= 20, ENTRY_POINTS


@pytest.mark.parametrize(("pkg", "exe", "module"), ENTRY_POINTS, ids=[e for _, e, _ in ENTRY_POINTS])
def test_help_lists_parameters_and_an_example(outcomes, pkg, exe, module):
    r = outcomes[(exe, "help")]
    assert r.returncode == 0, r.stdout + r.stderr
    text = r.stdout
    assert "usage" in text.lower() and ("example" in text.lower() or "e.g." in text), text
    assert "Traceback" not in text + r.stderr
    mod = importlib.import_module(module)
    agents = [mod] if hasattr(mod, "PARAMS") else []
    for obj in vars(mod).values():  # a stack: its agents' modules
        m = importlib.import_module(obj.__module__) if isinstance(obj, type) else None
        if m is not None and hasattr(m, "PARAMS") and m not in agents:
            agents.append(m)
    sections = text.split("Parameters of ")[1:]
    for m in agents:
        agent = m.__name__.rsplit(".", 1)[-1]
        section = next((s for s in sections if s.startswith(agent + " ")), None)
        assert section is not None, f"{exe} --help has no parameter section of {agent}"
        live = set(getattr(m, "LIVE", ()))
        for p in m.PARAMS:
            mark = "live" if p.name in live else "read-only"
            line = next((ln for ln in section.splitlines() if ln.startswith(f"  {p.name} = ")), None)
            assert line is not None, f"{exe} --help does not list {agent}.{p.name}"
            assert line.endswith(f"[{mark}]"), line


@pytest.mark.parametrize("kind", ["flag", "rule"])
@pytest.mark.parametrize(("pkg", "exe", "module"), ENTRY_POINTS, ids=[e for _, e, _ in ENTRY_POINTS])
def test_bad_arguments_give_a_line_not_a_traceback(outcomes, pkg, exe, module, kind):
    if (exe, kind) not in outcomes:
        pytest.skip(f"a bad -p rule is checked on {', '.join(RULE_SAMPLE)} (the same code path)")
    r = outcomes[(exe, kind)]
    assert r.returncode != 0, f"{exe} accepted bad arguments: {r.stdout}{r.stderr}"
    assert "Traceback" not in r.stdout + r.stderr, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert 1 <= len(lines) <= 3, r.stderr  # argparse: usage + error; ours: one line
