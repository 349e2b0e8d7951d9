"""ament_python packaging of uav_level3_planning (built by colcon; see setup.cfg for script dirs)."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "uav_level3_planning"
HERE = Path(__file__).resolve().parent


def share_tree(*dirs: str) -> list[tuple[str, list[str]]]:
    """Install every file under the given directories to share/<pkg>/, keeping the layout."""
    out: dict[str, list[str]] = {}
    for d in dirs:
        for f in sorted((HERE / d).rglob("*")):
            if f.is_file() and "__pycache__" not in f.parts:
                rel = f.relative_to(HERE)
                out.setdefault(f"share/{PACKAGE}/{rel.parent}", []).append(str(rel))
    return list(out.items())


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        *share_tree(*[d for d in ("config", "scenarios", "models", "missions") if (HERE / d).is_dir()]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    entry_points={
        "console_scripts": [
            "mission_planning_agent = uav_level3_planning.nodes.mission_planning_agent:main",
            "knowledge_fusion_agent = uav_level3_planning.nodes.knowledge_fusion_agent:main",
            "level3_stack = uav_level3_planning.nodes.level3_stack:main",
            "commander = uav_level3_planning.nodes.commander:main",
            "performance_measurement_agent = uav_level3_planning.nodes.performance_measurement_agent:main",
            "qos_assessment_agent = uav_level3_planning.nodes.qos_assessment_agent:main",
            "global_situation_awareness_agent = uav_level3_planning.nodes.global_situation_awareness_agent:main",
            "view_agent = uav_level3_planning.nodes.view_agent:main",
            "foxglove_server = uav_level3_planning.nodes.foxglove_server:main",
            "commander_console = uav_level3_planning.nodes.commander_console:main",
        ],
    },
)
