"""ament_python packaging of uav_team_bringup (built by colcon; see setup.cfg for script dirs)."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "uav_team_bringup"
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
        *share_tree(*[d for d in ("teams", "launch") if (HERE / d).is_dir()]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    entry_points={
        "console_scripts": [
            "team = uav_team_bringup.cli:main",
        ],
    },
)
