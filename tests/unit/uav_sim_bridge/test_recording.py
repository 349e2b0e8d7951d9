"""Run recording core: rosbag2-style message definitions, topic filters, QoS metadata, MCAP writer."""

from __future__ import annotations

import io
import re
import struct
from pathlib import Path

import pytest

from uav_sim_bridge.recording import (
    SEPARATOR,
    DefinitionNotFound,
    McapRunWriter,
    OfferedQoS,
    TopicFilter,
    first_field_type,
    full_definition,
    header_stamp_ns,
    msg_dependencies,
    qos_profiles_yaml,
    request_policies,
    sequence_gaps,
    split_type,
    starts_with_header,
)

REPO = Path(__file__).resolve().parents[3]
MSG_SRC = REPO / "uav_team_msgs" / "msg"


def source_loader(package: str, namespace: str, name: str, ext: str) -> str:
    """uav_team_msgs from the source tree; every other package from the installed ament index."""
    if package == "uav_team_msgs":
        path = MSG_SRC / f"{name}{ext}"
        if not path.exists():
            raise DefinitionNotFound(str(path))
        return path.read_text()
    from uav_sim_bridge.recording import ament_loader

    return ament_loader(package, namespace, name, ext)


def _needs_installed_interfaces() -> None:
    pytest.importorskip("ament_index_python")
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    for pkg in ("std_msgs", "geometry_msgs", "builtin_interfaces"):
        try:
            get_package_share_directory(pkg)
        except PackageNotFoundError:
            pytest.skip(f"{pkg} is not installed (source scripts/env.sh)")


def delimited(definition: str) -> list[str]:
    """The `MSG: x` names after each 80-'=' delimiter, in order."""
    return re.findall(rf"(?m)^{SEPARATOR}\n(?:MSG|IDL): (\S+)$", definition)


# --- definitions, on stub files -----------------------------------------------------------
STUB = {
    ("a_msgs", "Top"): "# top comment\nuint8 MODE_X = 1\nB b\nc_msgs/C[] cs  # list\nc_msgs/msg/C other\n",
    ("a_msgs", "B"): "c_msgs/C c\nstring<=8 label\nint32[<=3] small\n",
    ("c_msgs", "C"): "builtin_interfaces/Time t\nfloat64 x 0.5\n",
    ("builtin_interfaces", "Time"): "int32 sec\nuint32 nanosec\n",
}


def stub_loader(package: str, namespace: str, name: str, ext: str) -> str:
    if ext != ".msg" or (package, name) not in STUB:
        raise DefinitionNotFound(f"{package}/{namespace}/{name}{ext}")
    return STUB[(package, name)]


def test_definition_is_the_root_text_then_each_dependency_once_depth_first_sorted() -> None:
    enc, text = full_definition("a_msgs/msg/Top", stub_loader)
    assert enc == "ros2msg"
    assert text.startswith(STUB[("a_msgs", "Top")])  # the file unchanged, comments kept (as rosbag2)
    # rosbag2 order: root deps sorted (a_msgs/B < c_msgs/C < c_msgs/msg/C), each expanded depth first;
    # c_msgs/C and c_msgs/msg/C are one type and appear once.
    assert delimited(text) == ["a_msgs/B", "c_msgs/C", "builtin_interfaces/Time"]
    assert text.count(SEPARATOR) == 3
    assert f"\n{SEPARATOR}\nMSG: a_msgs/B\n{STUB[('a_msgs', 'B')]}" in text


def test_dependencies_follow_rosbag2_field_rules() -> None:
    deps = msg_dependencies(STUB[("a_msgs", "Top")], "a_msgs")
    assert deps == {"a_msgs/B", "c_msgs/C", "c_msgs/msg/C"}  # constants, comments, primitives skipped
    assert msg_dependencies(STUB[("a_msgs", "B")], "a_msgs") == {"c_msgs/C"}  # bounded types are primitive
    assert msg_dependencies("builtin_interfaces/Time stamp\n", "x") == {"builtin_interfaces/Time"}


def test_missing_msg_falls_back_to_idl_and_missing_everything_raises() -> None:
    def idl_only(package: str, namespace: str, name: str, ext: str) -> str:
        if ext == ".idl" and name == "Top":
            return '#include "dep_msgs/msg/Dep.idl"\nmodule a_msgs { module msg { struct Top { dep_msgs::msg::Dep d; }; }; };\n'
        if ext == ".idl" and name == "Dep":
            return "module dep_msgs { module msg { struct Dep { double x; }; }; };\n"
        raise DefinitionNotFound(name + ext)

    enc, text = full_definition("a_msgs/msg/Top", idl_only)
    assert enc == "ros2idl"
    assert delimited(text) == ["a_msgs/msg/Top", "dep_msgs/msg/Dep"]
    with pytest.raises(DefinitionNotFound):
        full_definition("a_msgs/msg/Nope", stub_loader)
    with pytest.raises(ValueError):
        full_definition("not a type", stub_loader)
    assert split_type("pkg/Type") == split_type("pkg/msg/Type") == ("pkg", "msg", "Type")


def test_first_field_and_header_detection() -> None:
    assert first_field_type("# c\n\nuint8 A=1\nuint8 B = 2\nstd_msgs/Header header  # x\nfloat64 y\n") == (
        "std_msgs/Header"
    )
    assert first_field_type("float64[3] v\n") == "float64"
    assert first_field_type("# only comments\n") is None
    assert starts_with_header(f"std_msgs/Header header\n\n{SEPARATOR}\nMSG: std_msgs/Header\nstring frame_id\n")
    assert not starts_with_header("builtin_interfaces/Time clock\n")


def test_header_stamp_is_read_from_cdr_in_either_byte_order() -> None:
    le = b"\x00\x01\x00\x00" + struct.pack("<iI", 12, 345) + b"\x04\x00\x00\x00map\x00"
    be = b"\x00\x00\x00\x00" + struct.pack(">iI", 12, 345) + b"\x00\x00\x00\x04map\x00"
    assert header_stamp_ns(le) == header_stamp_ns(be) == 12_000_000_345
    assert header_stamp_ns(b"\x00\x01\x00\x00") is None


# --- definitions of the real interfaces ---------------------------------------------------
def test_track_array_definition_holds_every_dependency_once() -> None:
    _needs_installed_interfaces()
    enc, text = full_definition("uav_team_msgs/msg/TrackArray", source_loader)
    assert enc == "ros2msg"
    assert text.startswith((MSG_SRC / "TrackArray.msg").read_text())
    names = delimited(text)
    # Header is used by TrackArray and by each Track: it still appears once.
    assert sorted(names) == sorted(
        [
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "uav_team_msgs/Track",
            "geometry_msgs/Point",
            "geometry_msgs/Vector3",
        ]
    )
    assert len(names) == len(set(names)) == text.count(SEPARATOR)
    assert starts_with_header(text)


@pytest.mark.parametrize("msg", sorted(p.stem for p in MSG_SRC.glob("*.msg")))
def test_every_project_message_definition_is_complete_and_parses(msg: str) -> None:
    """Each dependency once, nothing missing: mcap_ros2 (Foxglove's parser) builds a decoder from it."""
    _needs_installed_interfaces()
    pytest.importorskip("mcap_ros2")
    from mcap_ros2._dynamic import generate_dynamic

    type_name = f"uav_team_msgs/msg/{msg}"
    _, text = full_definition(type_name, source_loader)
    names = delimited(text)
    assert len(names) == len(set(names)), names
    # Every type any part refers to (bare names in the part's own package) has its part.
    parts = re.split(rf"\n{SEPARATOR}\nMSG: (\S+)\n", text)
    owners = [type_name, *parts[1::2]]
    wanted = set()
    for owner, body in zip(owners, parts[0::2], strict=True):
        wanted |= {"/".join(split_type(d)) for d in msg_dependencies(body, split_type(owner)[0])}
    assert {"/".join(split_type(n)) for n in names} == wanted
    assert type_name in generate_dynamic(type_name, text)


# --- topic filter -------------------------------------------------------------------------
def test_empty_filter_records_every_visible_topic() -> None:
    f = TopicFilter()
    assert f.accepts("/uav1/state") and f.accepts("/clock") and f.accepts("/rosout")
    assert not f.accepts("/team/execute_mission/_action/status")  # hidden, as ros2 bag record
    assert TopicFilter(include_hidden=True).accepts("/team/execute_mission/_action/status")


def test_topic_list_and_exclude_regexes() -> None:
    f = TopicFilter(topics=["/uav1/state", "clock", " "], exclude=[r"^/clock$"])
    assert f.topics == {"/uav1/state", "/clock"}
    assert f.accepts("/uav1/state")
    assert not f.accepts("/uav2/state")
    assert not f.accepts("/clock")  # exclude wins over the list
    g = TopicFilter(exclude=["sim/odom", "^/rosout$", ""])
    assert not g.accepts("/uav1/sim/odom") and not g.accepts("/rosout")
    assert g.accepts("/rosout_agg") and g.accepts("/uav1/state")
    assert TopicFilter(topics=["/a/_hidden"]).accepts("/a/_hidden")  # named explicitly
    with pytest.raises(ValueError, match="not a regular expression"):
        TopicFilter(exclude=["(unclosed"])


# --- QoS ----------------------------------------------------------------------------------
def test_request_matches_every_offer() -> None:
    rel_tl = OfferedQoS(reliability="reliable", durability="transient_local")
    be = OfferedQoS(reliability="best_effort", durability="volatile")
    assert request_policies([rel_tl]) == ("reliable", "transient_local")
    assert request_policies([rel_tl, OfferedQoS()]) == ("reliable", "volatile")
    assert request_policies([rel_tl, be]) == ("best_effort", "volatile")
    assert request_policies([]) == ("best_effort", "volatile")


def test_offered_qos_yaml_is_rosbag2s_integer_form() -> None:
    yaml = pytest.importorskip("yaml")
    text = qos_profiles_yaml(
        [OfferedQoS(history="keep_last", depth=1, reliability="best_effort", durability="transient_local")]
    )
    (q,) = yaml.safe_load(text)
    assert q["history"] == 1 and q["depth"] == 1 and q["reliability"] == 2 and q["durability"] == 1
    assert q["deadline"] == {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE
    assert q["liveliness"] == 1 and q["avoid_ros_namespace_conventions"] is False
    assert yaml.safe_load(qos_profiles_yaml([])) == []


# --- writer -------------------------------------------------------------------------------
def test_writer_round_trip_with_the_mcap_reader() -> None:
    pytest.importorskip("mcap_ros2")
    from mcap.reader import make_reader
    from mcap_ros2._dynamic import serialize_dynamic
    from mcap_ros2.decoder import DecoderFactory

    definition = (
        STUB[("c_msgs", "C")] + f"\n{SEPARATOR}\nMSG: builtin_interfaces/Time\n" + STUB[("builtin_interfaces", "Time")]
    )
    encode = serialize_dynamic("c_msgs/msg/C", definition)["c_msgs/msg/C"]
    buf = io.BytesIO()
    w = McapRunWriter(buf)
    sid = w.add_schema("c_msgs/msg/C", "ros2msg", definition)
    assert w.add_schema("c_msgs/msg/C", "ros2msg", definition) == sid  # one schema per type
    w.add_topic("/a", sid, qos_profiles_yaml([OfferedQoS()]), "RIHS01_00")
    w.add_topic("/b", sid)
    for i in range(5):
        w.write(
            "/a", encode({"t": {"sec": i, "nanosec": 0}, "x": float(i)}), log_time=i * 10, publish_time=i, sequence=i
        )
    w.write("/b", encode({"t": {"sec": 0, "nanosec": 0}, "x": -1.0}), log_time=3, publish_time=3)
    w.flush()
    w.close()
    w.close()  # idempotent
    w.write("/a", b"", 0, 0)  # ignored after close
    buf.seek(0)
    reader = make_reader(buf, decoder_factories=[DecoderFactory()])
    summary = reader.get_summary()
    assert summary is not None and summary.statistics.message_count == 6
    assert reader.get_header().profile == "ros2"
    chans = {c.topic: c for c in summary.channels.values()}
    assert chans["/a"].message_encoding == "cdr" and chans["/a"].metadata["topic_type_hash"] == "RIHS01_00"
    assert "reliability: 1" in chans["/a"].metadata["offered_qos_profiles"]
    assert summary.schemas[chans["/a"].schema_id].encoding == "ros2msg"
    got = [(ch.topic, m.log_time, m.publish_time, m.sequence, d.x) for _, ch, m, d in reader.iter_decoded_messages()]
    assert got[0] == ("/a", 0, 0, 0, 0.0) and ("/b", 3, 3, 0, -1.0) in got
    assert [g[4] for g in got if g[0] == "/a"] == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert w.counts == {"/a": 5, "/b": 1}


def test_sequence_gaps_count_skipped_publication_numbers_per_writer(tmp_path: Path) -> None:
    pytest.importorskip("mcap")
    path = tmp_path / "gaps.mcap"
    w = McapRunWriter(path)
    one_reliable = qos_profiles_yaml([OfferedQoS(history="keep_last", depth=10)])
    w.add_topic("/a", 0, one_reliable)  # one writer, two lost, then restarted (a process killed and started again)
    w.add_topic("/b", 0, qos_profiles_yaml([OfferedQoS(reliability="best_effort")]))  # best effort, none lost
    w.add_topic("/c", 0, qos_profiles_yaml([OfferedQoS(), OfferedQoS()]))  # two writers: cannot be checked
    w.add_topic("/d", 0, one_reliable)  # written without sequence numbers
    w.add_topic("/e", 0, one_reliable)  # no messages
    for i, seq in enumerate([1, 2, 3, 6, 7, 1, 2, 4]):
        w.write("/a", b"\0\1\0\0", log_time=i, publish_time=i, sequence=seq)
    for seq in range(5, 30):
        w.write("/b", b"", log_time=seq, publish_time=seq, sequence=seq)
    for seq in (1, 7, 2, 8):
        w.write("/c", b"", 1, 1, seq)
    w.write("/d", b"", 1, 1, 0)
    w.close()
    got = {g.topic: g for g in sequence_gaps(path)}
    assert (got["/a"].missing, got["/a"].restarts, got["/a"].reliable, got["/a"].checked) == (3, 1, True, True)
    assert (got["/b"].missing, got["/b"].reliable, got["/b"].messages) == (0, False, 25)
    assert not got["/c"].checked and "2 publishers" in got["/c"].reason and got["/c"].missing == 0
    assert not got["/d"].checked and "sequence numbers" in got["/d"].reason
    assert not got["/e"].checked and got["/e"].reason == "no messages"
    # A file cut by a kill -9 (no summary, a partial last record) is read up to the cut.
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size - 40])
    assert {g.topic for g in sequence_gaps(cut)} >= {"/a", "/b"}
