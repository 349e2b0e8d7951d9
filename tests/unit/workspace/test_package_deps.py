"""Every package.xml declares what its package's code imports (rosdep keys), so an
apt-Jazzy user's `rosdep install` brings everything, and dependencies point downward
(level 3 -> 2 -> 1 -> msgs)."""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
PACKAGES = sorted(p.parent.name for p in REPO.glob("*/package.xml"))

# Python module -> rosdep key, for modules whose key is not the module's own name.
ROSDEP_KEY = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "pymap3d": "python3-pymap3d",
    "pymavlink": "python3-pymavlink",
    "mcap": "python3-mcap",
    "mcap_ros2": "python3-mcap-ros2-support",
    "matplotlib": "python3-matplotlib",
    "jsbsim": "jsbsim",
    "foxglove": "python3-foxglove-sdk-pip",  # the foxglove-sdk PyPI package (rosdep pip key)
    "uav_team_common": "uav_team_msgs",  # the Python module uav_team_msgs installs beside the interfaces
}
# Modules that are ROS packages of the same name (message packages, rclpy, ament and rosidl tools).
ROS_SUFFIXES = ("_msgs", "_interfaces")
ROS_NAMES = {"rclpy", "ament_index_python", "rosidl_runtime_py", "launch", "launch_ros"}
BUILD_ONLY = {"setuptools"}
# Downward only: a package may depend on the ones after it in this list, never before.
LEVELS = ["uav_team_bringup", "uav_level3_planning", "uav_level2_formation", "uav_level1_vehicle", "uav_team_msgs"]


def imported_modules(pkg: str) -> set[str]:
    mods: set[str] = set()
    for f in (REPO / pkg).rglob("*.py"):
        tree = ast.parse(f.read_text(), filename=str(f))
        for n in ast.walk(tree):
            if isinstance(n, ast.Import):
                mods.update(a.name.split(".")[0] for a in n.names)
            elif isinstance(n, ast.ImportFrom) and n.level == 0 and n.module:
                mods.add(n.module.split(".")[0])
    return mods - set(sys.stdlib_module_names) - BUILD_ONLY - {pkg}


def rosdep_key(module: str) -> str | None:
    if module in ROSDEP_KEY:
        return ROSDEP_KEY[module]
    if module in ROS_NAMES or module.endswith(ROS_SUFFIXES) or module in PACKAGES:
        return module
    return None


def declared(pkg: str) -> set[str]:
    root = ET.parse(REPO / pkg / "package.xml").getroot()
    tags = ("depend", "exec_depend", "build_depend", "build_export_depend")
    return {e.text.strip() for t in tags for e in root.iter(t) if e.text}


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml_declares_every_import(pkg):
    unknown = sorted(m for m in imported_modules(pkg) if rosdep_key(m) is None)
    assert not unknown, f"{pkg} imports {unknown}: add their rosdep keys to ROSDEP_KEY in this test and package.xml"
    missing = sorted({rosdep_key(m) for m in imported_modules(pkg)} - declared(pkg) - {None, pkg})
    assert not missing, f"{pkg}/package.xml misses <exec_depend> for {missing}"


@pytest.mark.parametrize("pkg", [p for p in PACKAGES if p in LEVELS])
def test_dependencies_point_downward(pkg):
    above = set(LEVELS[: LEVELS.index(pkg)])
    up = sorted(declared(pkg) & above)
    assert not up, f"{pkg} depends on higher levels {up}"


def test_license_file_matches_package_xml():
    text = (REPO / "LICENSE").read_text()
    assert "Apache License" in text and "Version 2.0" in text
    for pkg in PACKAGES:
        lic = ET.parse(REPO / pkg / "package.xml").getroot().findtext("license")
        assert lic == "Apache-2.0", f"{pkg}: license {lic}"
