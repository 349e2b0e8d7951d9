"""config_reader: hostile files are refused quickly with a short, clear error (issue 12)."""

from __future__ import annotations

import os
import time

import pytest

from uav_team_common.config_reader import ConfigError, Limits, load_yaml


def _load(tmp_path, text: str, **kw):
    f = tmp_path / "f.yaml"
    f.write_text(text)
    return load_yaml(f, **kw)


def _refused(tmp_path, text: str, needle: str, **kw) -> str:
    t0 = time.monotonic()
    with pytest.raises(ConfigError) as e:
        _load(tmp_path, text, **kw)
    msg = str(e.value)
    assert needle in msg, msg
    assert len(msg) < 400, msg  # never the whole value
    assert time.monotonic() - t0 < 10.0  # bounded (not a timing claim: a hang would never end)
    return msg


def test_anchor_bomb_refused_without_building_it(tmp_path):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, 12):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]")
    _refused(tmp_path, "\n".join(lines) + "\n", "anchor bomb")


def test_small_aliases_still_work(tmp_path):
    r = _load(tmp_path, "base: &b {x: 1}\nother: *b\n")
    assert r.section("other").int("x") == 1


def test_recursive_alias_refused(tmp_path):
    _refused(tmp_path, "a: &a [1, *a]\n", "recursive alias")


def test_deep_nesting_refused(tmp_path):
    _refused(tmp_path, "a: " + "[" * 5000 + "]" * 5000 + "\n", "nesting deeper")
    _refused(tmp_path, "a: " + "{b: " * 40 + "1" + "}" * 40 + "\n", "nesting deeper")


def test_duplicate_keys_refused(tmp_path):
    _refused(tmp_path, "name: a\nseed: 1\nname: b\n", "duplicate key 'name'")


def test_big_integer_is_a_clean_error(tmp_path):
    msg = _refused(tmp_path, "x: " + "9" * 5000 + "\n", "f.yaml")
    assert "9" * 100 not in msg
    r = _load(tmp_path, "x: " + "9" * 400 + "\n")
    with pytest.raises(ConfigError, match="finite"):
        r.float("x")
    with pytest.raises(ConfigError, match="<="):
        r.int("x")


def test_oversize_and_not_a_regular_file(tmp_path):
    _refused(tmp_path, "a: " + "x" * 2000 + "\n", "exceeds the limit", limits=Limits(max_bytes=1000))
    with pytest.raises(ConfigError, match="not a regular file"):
        load_yaml("/dev/zero")
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="not a regular file"):
        load_yaml(fifo)  # a FIFO with no writer would block a plain open()
    with pytest.raises(ConfigError, match="cannot read"):
        load_yaml(tmp_path / "missing.yaml")


def test_long_values_are_quoted_short(tmp_path):
    r = _load(
        tmp_path, "v: [" + ", ".join(["1.0e+30"] * 3) + "]\nname: " + "y" * 5000 + "\nl: [" + "1, " * 3000 + "1]\n"
    )
    for call in (lambda: r.vector("v", 3), lambda: r.str("name", choices=("a",)), lambda: r.vector("l", 3)):
        with pytest.raises(ConfigError) as e:
            call()
        assert len(str(e.value)) < 300, str(e.value)


def test_huge_vectors_and_positions_refused(tmp_path):
    r = _load(tmp_path, "p: [1.0e+30, 0, 100]\nq: [0, 0, 1.0e+6]\nok: [100, -200, 50]\n")
    with pytest.raises(ConfigError, match="within"):
        r.vector("p", 3)
    with pytest.raises(ConfigError, match="altitude"):
        r.position("q")
    assert r.position("ok") == (100.0, -200.0, 50.0)


def test_scenario_team_size_ids_and_positions(tmp_path):
    from uav_sim_bridge.scenario import MAX_VEHICLES, load_scenario

    head = "name: s\norigin: {lat: 47.0, lon: 8.0, alt: 400.0}\nduration: 10.0\nvehicles:\n"
    v = "  - {{id: uav{i}, model: unicycle, position: [{x}, 0.0, 100.0], yaw: 0.0, airspeed: 15.0}}\n"
    f = tmp_path / "s.yaml"
    f.write_text(head + "".join(v.format(i=i, x=i * 10.0) for i in range(MAX_VEHICLES + 1)))
    with pytest.raises(ConfigError, match="exceed the limit"):
        load_scenario(f)
    f.write_text(head + v.format(i=1, x="1.0e+30"))
    with pytest.raises(ConfigError, match="vehicles\\[0\\].position"):
        load_scenario(f)
    f.write_text(head + v.format(i=1, x=0.0).replace("uav1", "u" * 200))
    with pytest.raises(ConfigError) as e:
        load_scenario(f)
    assert "lowercase id" in str(e.value) and len(str(e.value)) < 300
    f.write_text(head + v.format(i=1, x=0.0))
    assert load_scenario(f).vehicle_ids() == ["uav1"]
