"""Complete ``ros2msg`` definitions of ROS types, as rosbag2 and foxglove_bridge give them (no rclpy).

A Foxglove client decodes a CDR channel from its schema: the type's own .msg
text followed by every dependency once (depth first, sorted), each after a line
of 80 ``=`` and ``MSG: pkg/Type``. The .msg files are read from the ament
index (``share/<pkg>/msg/<Type>.msg``). uav_sim_bridge/recording.py does the
same for MCAP files; level 3 keeps its own copy because it may not depend on
the simulator package (ARCHITECTURE section 2).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

SEPARATOR = "=" * 80
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
PRIMITIVES = frozenset(
    "bool byte char float32 float64 int8 uint8 int16 uint16 int32 uint32 int64 uint64 string wstring".split()
)
_TYPE = re.compile(r"^([a-zA-Z][a-zA-Z0-9_]*)/(?:(msg)/)?([a-zA-Z][a-zA-Z0-9_]*)$")

#: load(package, Type) -> the text of share/<package>/msg/<Type>.msg (FileNotFoundError if none)
Loader = Callable[[str, str], str]


def ament_msg_loader(package: str, name: str) -> str:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        share = Path(get_package_share_directory(package))
    except PackageNotFoundError as exc:
        raise FileNotFoundError(f"package {package} not found (for {package}/msg/{name})") from exc
    return (share / "msg" / f"{name}.msg").read_text()


def split(type_name: str) -> tuple[str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (pkg, Type); ValueError for anything else (services, actions)."""
    m = _TYPE.match(type_name)
    if not m:
        raise ValueError(f"not a ROS message type name: {type_name!r}")
    return m.group(1), m.group(3)


def dependencies(text: str, package: str) -> set[str]:
    out = set()
    for m in _FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t not in PRIMITIVES:
            out.add(t if "/" in t else f"{package}/{t}")
    return out


def full_definition(type_name: str, load: Loader = ament_msg_loader, max_depth: int = 50) -> str:
    """The complete ros2msg definition of a message type (FileNotFoundError when a .msg is missing)."""
    seen: set[tuple[str, str]] = set()

    def text_of(name: str, depth: int) -> str:
        if depth <= 0:
            raise RecursionError(f"definition of {type_name} nests deeper than {max_depth}")
        pkg, short = split(name)
        text = load(pkg, short)
        out = text
        for dep in sorted(dependencies(text, pkg)):
            key = split(dep)
            if key in seen:
                continue
            seen.add(key)
            out += f"\n{SEPARATOR}\nMSG: {key[0]}/{key[1]}\n" + text_of(dep, depth - 1)
        return out

    return text_of(type_name, max_depth)
