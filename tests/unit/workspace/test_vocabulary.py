"""uav_team_common.vocabulary mirrors every constant of the interface files exactly."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from uav_team_common.vocabulary import MIRRORS, Fault

IFACES = Path(__file__).resolve().parents[3] / "uav_team_msgs"
CONST = re.compile(r"^\s*(?:u?int\d+|string|float\d+|bool|byte|char)\s+([A-Z][A-Z0-9_]*)\s*=\s*([^#\s]+)")


def constants(path: Path) -> dict[str, str]:
    out: dict[str, str] = {}
    for line in path.read_text().splitlines():
        m = CONST.match(line)
        if m:
            out[m.group(1)] = m.group(2)
    return out


def interface_files() -> list[Path]:
    return sorted(p for d in ("msg", "srv", "action") for p in (IFACES / d).glob("*.*"))


@pytest.mark.parametrize("path", interface_files(), ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_every_constant_is_mirrored_with_its_value(path):
    key = f"{path.parent.name}/{path.stem}"
    consts = constants(path)
    mirrors = MIRRORS.get(key, ())
    covered = set()
    for prefix, enum in mirrors:
        in_file = {k[len(prefix) :]: v for k, v in consts.items() if k.startswith(prefix)}
        in_enum = {m.name: str(m.value) for m in enum}
        assert in_enum == in_file, f"{key} {prefix}*: vocabulary {in_enum} != interface {in_file}"
        covered |= {prefix + k for k in in_file}
    assert set(consts) == covered, f"{key}: constants without a vocabulary enum: {sorted(set(consts) - covered)}"


def test_fault_labels_round_trip_and_unknown_is_refused():
    for f in Fault:
        assert Fault.from_label(f.label) is f
    with pytest.raises(ValueError, match="unknown fault 'wings_off'.*engine_out"):
        Fault.from_label("wings_off")
