"""Shared pytest setup for the unit tests.

Puts each ament_python package root on ``sys.path`` so the pure-Python cores
can be imported without building the workspace, e.g.
``import uav_level2_formation.laws.bearing_circular``.
"""

from __future__ import annotations

import sys
from pathlib import Path

_REPO_ROOT = Path(__file__).resolve().parents[2]

for _pkg in (
    "uav_level3_planning",
    "uav_level2_formation",
    "uav_level1_vehicle",
    "uav_sim_bridge",
    "uav_team_msgs",  # uav_team_common (the config reader used by scenario / mission files)
):
    _root = str(_REPO_ROOT / _pkg)
    if _root not in sys.path:
        sys.path.insert(0, _root)
