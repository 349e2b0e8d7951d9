"""Shared fixtures. Unit tests (tests/unit) need only the sources; integration
tests (tests/integration) need the built workspace: run them through
scripts/test.sh, or after `source scripts/env.sh`."""

from __future__ import annotations

import os
import random
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

# One DDS domain per test session, discovery on this machine only: parallel
# sessions (and the developer's own nodes) never see each other's traffic.
if "UAV_TEST_DOMAIN_ID" not in os.environ:
    os.environ["UAV_TEST_DOMAIN_ID"] = str(random.SystemRandom().randint(10, 99))
os.environ["ROS_DOMAIN_ID"] = os.environ["UAV_TEST_DOMAIN_ID"]
# LOCALHOST, unless scripts/env.sh selected the loopback Fast DDS profile: it confines DDS to 127.0.0.1
# itself, and rmw_fastrtps' LOCALHOST range would add sockets on every interface (docs/security.md).
_loopback = os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE", "").endswith("fastdds_loopback.xml")
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SYSTEM_DEFAULT" if _loopback else "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)


@pytest.fixture(scope="session")
def ros_log_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("ros_logs")
    os.environ["ROS_LOG_DIR"] = str(d)
    return d


@pytest.fixture(scope="session")
def ros_env(ros_log_dir: Path) -> None:
    """The built workspace must be on the environment (scripts/env.sh)."""
    try:
        import uav_team_msgs.msg  # noqa: F401
    except ImportError:
        pytest.exit(
            "uav_team_msgs is not importable: run scripts/test.sh, or `source scripts/env.sh` first", returncode=3
        )
    if not any((Path(p) / "ros2").exists() for p in os.environ.get("PATH", "").split(os.pathsep)):
        pytest.exit("no `ros2` on PATH: `source scripts/env.sh` first", returncode=3)


@pytest.fixture(scope="session")
def probe(ros_env):
    """The test-side rclpy node (one per session)."""
    from helpers.ros_harness import TestNode

    node = TestNode()
    yield node
    node.close()
    import rclpy

    rclpy.try_shutdown()


@pytest.fixture(autouse=True)
def _probe_entities_end_with_the_test(request: pytest.FixtureRequest):
    """What a test creates on the session's probe node (subscriptions, publishers, timers) ends with it.

    Else a test's callbacks outlive it: a publisher answering every ground-truth message with a formation
    command went on flying the next test's vehicles.
    """
    if "probe" not in request.fixturenames:
        yield
        return
    node = request.getfixturevalue("probe").node
    before = (set(node.subscriptions), set(node.publishers), set(node.timers))
    yield
    for s in [s for s in node.subscriptions if s not in before[0]]:
        node.destroy_subscription(s)
    for p in [p for p in node.publishers if p not in before[1]]:
        node.destroy_publisher(p)
    for t in [t for t in node.timers if t not in before[2]]:
        node.destroy_timer(t)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call):
    outcome = yield
    rep = outcome.get_result()
    launcher = getattr(item, "_uav_launcher", None)
    if launcher is not None and rep.failed:
        rep.sections.append(("node processes", launcher.report()))


@pytest.fixture
def launcher(request: pytest.FixtureRequest, ros_env, tmp_path: Path):
    """Start node processes; all of them are stopped (and checked gone) at teardown."""
    from helpers.ros_harness import Launcher

    lch = Launcher(tmp_path / "nodes")
    request.node._uav_launcher = lch
    yield lch
    lch.stop_all()
    survivors = [p.name for p in lch.procs if p.alive()]
    assert not survivors, f"processes outlived their test: {survivors}"
