"""uav_team_bringup's package root on sys.path (the unit tests need only the sources)."""

from __future__ import annotations

import sys
from pathlib import Path

_ROOT = str(Path(__file__).resolve().parents[3] / "uav_team_bringup")
if _ROOT not in sys.path:
    sys.path.insert(0, _ROOT)
