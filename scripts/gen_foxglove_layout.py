#!/usr/bin/env python3
"""Write the Foxglove layout of the team's live view, uav_level3_planning/config/foxglove_layout.json.

Built with the foxglove-sdk's layout types (foxglove.layouts), so the file is what the app imports
(Layouts -> Import from file). Panels: the 3D view in the `map` frame (TF + /team/markers), the plan
(/team/plan), the team's performance plotted (formation error, separation, coverage), the QoS table,
the faults of every vehicle and the log. `--check` exits 1 when the committed file differs.

    python scripts/gen_foxglove_layout.py          # rewrite the file
    python scripts/gen_foxglove_layout.py --check  # the unit tests run this
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

OUT = Path(__file__).resolve().parents[1] / "uav_level3_planning" / "config" / "foxglove_layout.json"


def layout_json() -> str:
    import foxglove.layouts as fl

    three_d = fl.ThreeDeePanel(
        title="Team (map frame)",
        config=fl.ThreeDeeConfig(
            follow_tf="map",
            topics={"/team/markers": fl.BaseRendererRosMarkerTopicSettings(visible=True)},
            scene=fl.BaseRendererSceneSettings(label_scale_factor=1.0),
        ),
    )
    perf = fl.PlotPanel(
        title="Team performance",
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value="/team/performance.formation_error", label="formation error [m]"),
                fl.PlotSeries(value="/team/performance.current_min_separation", label="min separation [m]"),
                fl.PlotSeries(value="/team/performance.max_gap_error", label="max gap error [deg]"),
            ],
            show_legend=True,
        ),
    )
    coverage = fl.PlotPanel(
        title="Coverage and mission quality",
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value="/team/performance.coverage", label="coverage"),
                fl.PlotSeries(value="/team/qos.mission_quality", label="mission quality"),
            ],
            show_legend=True,
        ),
    )
    plan = fl.RawMessagesPanel(title="Plan", config=fl.RawMessagesConfig(topic_path="/team/plan"))
    qos = fl.TablePanel(title="Links", config=fl.TableConfig(topic_path="/team/qos.links"))
    log = fl.LogPanel(title="Log")
    right = fl.SplitContainer(
        direction="column",
        items=[fl.SplitItem(proportion=1, content=plan), fl.SplitItem(proportion=1, content=qos)],
    )
    plots = fl.SplitContainer(
        direction="column",
        items=[fl.SplitItem(proportion=1, content=perf), fl.SplitItem(proportion=1, content=coverage)],
    )
    top = fl.SplitContainer(
        direction="row",
        items=[fl.SplitItem(proportion=2, content=three_d), fl.SplitItem(proportion=1, content=right)],
    )
    bottom = fl.SplitContainer(
        direction="row",
        items=[fl.SplitItem(proportion=2, content=plots), fl.SplitItem(proportion=1, content=log)],
    )
    root = fl.SplitContainer(
        direction="column", items=[fl.SplitItem(proportion=2, content=top), fl.SplitItem(proportion=1, content=bottom)]
    )
    return json.dumps(json.loads(fl.Layout(content=root).to_json()), indent=2, sort_keys=True) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if the committed layout is stale")
    a = ap.parse_args(argv)
    text = layout_json()
    if a.check:
        if not OUT.is_file() or OUT.read_text() != text:
            print(f"{OUT} is stale: run python scripts/gen_foxglove_layout.py", file=sys.stderr)
            return 1
        return 0
    OUT.write_text(text)
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
