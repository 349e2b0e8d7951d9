"""The committed Foxglove layout and RViz config match what the live view publishes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[3]
CONFIG = REPO / "uav_level3_planning" / "config"


def _panels(node):
    if isinstance(node, dict):
        if node.get("type") == "panel":
            yield node
        for v in node.values():
            yield from _panels(v)
    elif isinstance(node, list):
        for v in node:
            yield from _panels(v)


def test_foxglove_layout_is_generated_and_names_streamed_topics():
    r = subprocess.run([sys.executable, str(REPO / "scripts" / "gen_foxglove_layout.py"), "--check"],
                       capture_output=True, text=True, timeout=60)  # fmt: skip
    assert r.returncode == 0, r.stderr
    from uav_level3_planning.nodes.foxglove_server import TEAM_TOPICS

    layout = json.loads((CONFIG / "foxglove_layout.json").read_text())
    panels = list(_panels(layout))
    kinds = {p["panelType"] for p in panels}
    assert {"ThreeDee", "Plot", "RawMessages", "Table", "Log"} <= kinds
    three_d = next(p for p in panels if p["panelType"] == "ThreeDee")
    assert three_d["config"]["followTf"] == "map" and "/team/markers" in three_d["config"]["topics"]
    used = set(three_d["config"]["topics"])
    for p in panels:
        for key in ("topicPath",):
            if key in p.get("config", {}):
                used.add(p["config"][key].split(".")[0])
        for s in p.get("config", {}).get("paths", []):
            used.add(s["value"].split(".")[0])
    assert used <= set(TEAM_TOPICS), used - set(TEAM_TOPICS)


def test_rviz_config_shows_tf_and_every_marker_namespace():
    from uav_level3_planning.core.markers import (
        RingView,
        RouteView,
        TargetView,
        TrackView,
        VehicleView,
        ZoneView,
        build_scene,
    )

    cfg = yaml.safe_load((CONFIG / "team.rviz").read_text())
    vm = cfg["Visualization Manager"]
    assert vm["Global Options"]["Fixed Frame"] == "map"
    displays = {d["Class"]: d for d in vm["Displays"]}
    assert "rviz_default_plugins/TF" in displays
    markers = displays["rviz_default_plugins/MarkerArray"]
    assert markers["Topic"]["Value"] == "/team/markers"
    scene = build_scene(
        0.0,
        [VehicleView("uav1", 0, 0, 0, 0)],
        [TrackView("t1", 0, 0, 0, 1.0)],
        [RouteView("uav1", "r", ((0, 0, 0), (1, 1, 1)))],
        [ZoneView("b", "building", ((0, 0), (1, 0), (1, 1))), ZoneView("h", "hazard", center=(0, 0), radius=5)],
        [TargetView("t1", 0, 0)],
        [RingView("f", "t1", (0, 0), 50.0)],
    )
    assert {m.ns for m in scene} == set(markers["Namespaces"])


def test_parameter_files_of_the_view_nodes_are_current():
    """config/<node>.yaml of view_agent, foxglove_server and commander_console, as gen_config renders them."""
    sys.path.insert(0, str(REPO / "scripts"))
    import gen_config

    for agent in ("view_agent", "foxglove_server", "commander_console"):
        path = CONFIG / f"{agent}.yaml"
        assert path.read_text() == gen_config.render("uav_level3_planning", agent), f"{path} is stale"
        params = yaml.safe_load(path.read_text())["/**"]["ros__parameters"]
        mod = gen_config._module("uav_level3_planning", agent)
        assert set(params) == {p.name for p in mod.PARAMS}
        assert not getattr(mod, "LIVE", ()), f"{agent}: every parameter is read-only (declared so)"


def test_tf2_msgs_in_use_has_jazzys_type_hash():
    """vendor/tf2_msgs (pip wheels) or ROS's own: TFMessage with the upstream type hash, so RViz, Foxglove and tf2_ros
    subscribers match /tf (the hash Jazzy's tf2_msgs 0.36 publishes)."""
    from ament_index_python.packages import get_package_share_directory

    desc = json.loads((Path(get_package_share_directory("tf2_msgs")) / "msg" / "TFMessage.json").read_text())
    hashes = {h["type_name"]: h["hash_string"] for h in desc["type_hashes"]}
    assert hashes["tf2_msgs/msg/TFMessage"] == "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
