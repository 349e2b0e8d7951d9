"""Run recording to MCAP, the way rosbag2's MCAP storage writes it (no rclpy here).

- `full_definition` assembles a type's complete ``ros2msg`` definition as rosbag2
  does (``rosbag2_cpp::LocalMessageDefinitionSource``): the type's own ``.msg``
  text, unchanged (comments kept), then every dependency once, depth first in
  sorted order, each after a delimiter line of 80 ``=`` and ``MSG: pkg/Type``.
  A type without a ``.msg`` file falls back to ``.idl`` (``IDL: pkg/msg/Type``),
  again as rosbag2 does.
- `TopicFilter` decides which topics of the graph are recorded.
- `qos_profiles_yaml` renders the publishers' QoS as the ``offered_qos_profiles``
  channel metadata.
- `header_stamp_ns` reads ``header.stamp`` straight from CDR bytes.
- `McapRunWriter` writes schemas, channels and serialized CDR messages with
  ``mcap.writer.Writer`` and closes the file with its summary and footer.
"""

from __future__ import annotations

import re
import struct
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO

SEPARATOR = "=" * 80
#: rosbag2: field types of a .msg text ("foo_msgs/Bar" in "foo_msgs/Bar[] bar").
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
#: rosbag2: dependencies of an .idl text (#include <foo_msgs/msg/Bar.idl>).
_IDL_INCLUDE = re.compile(r"(?:^|\n)#include\s+(?:\"|<)([a-zA-Z0-9_/]+)\.idl(?:\"|>)")
#: rosbag2's primitive types (builtin_interfaces/Time etc. are dependencies like any other).
PRIMITIVE_TYPES = frozenset(
    {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32"}
    | {"int64", "uint64", "string", "wstring"}
)
_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_NAME = re.compile(rf"^({_NAME})/(?:({_NAME})/)?({_NAME})$")
MAX_DEPTH = 50  # rosbag2's ROSBAG2_CPP_LOCAL_MESSAGE_DEFINITION_SOURCE_MAX_RECURSION_DEPTH

# rmw enum values (rmw/types.h) as rosbag2 writes them in metadata version <= 8.
HISTORY = {"system_default": 0, "keep_last": 1, "keep_all": 2, "unknown": 3}
RELIABILITY = {"system_default": 0, "reliable": 1, "best_effort": 2, "unknown": 3, "best_available": 4}
DURABILITY = {"system_default": 0, "transient_local": 1, "volatile": 2, "unknown": 3, "best_available": 4}
LIVELINESS = {"system_default": 0, "automatic": 1, "manual_by_topic": 3, "unknown": 4, "best_available": 5}
INFINITE_NS = 0x7FFFFFFFFFFFFFFF  # RMW_DURATION_INFINITE


class DefinitionNotFound(LookupError):
    """No .msg / .idl file for a type (the message names the file that was looked for)."""


def split_type(type_name: str) -> tuple[str, str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (pkg, 'msg', Type); ValueError for anything else."""
    m = _TYPE_NAME.match(type_name)
    if not m:
        raise ValueError(f"not a ROS interface type name: {type_name!r}")
    return m.group(1), m.group(2) or "msg", m.group(3)


def msg_dependencies(text: str, package: str) -> set[str]:
    """Non-primitive field types of a .msg text, as rosbag2 finds them (bare names get `package/`)."""
    deps = set()
    for m in _MSG_FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in PRIMITIVE_TYPES:
            continue
        deps.add(t if "/" in t else f"{package}/{t}")
    return deps


def idl_dependencies(text: str) -> set[str]:
    return {m.group(1) for m in _IDL_INCLUDE.finditer(text)}


#: load(package, namespace, type, extension) -> file text, or raise DefinitionNotFound.
Loader = Callable[[str, str, str, str], str]


def ament_loader(package: str, namespace: str, name: str, ext: str) -> str:
    """Read ``share/<package>/<namespace>/<name><ext>`` through the ament index."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        share = Path(get_package_share_directory(package))
    except PackageNotFoundError as exc:
        raise DefinitionNotFound(f"package {package} (for {package}/{namespace}/{name}{ext})") from exc
    path = share / namespace / f"{name}{ext}"
    try:
        return path.read_text()
    except OSError as exc:
        raise DefinitionNotFound(str(path)) from exc


def full_definition(type_name: str, load: Loader = ament_loader) -> tuple[str, str]:
    """(schema encoding, complete definition text) of a type, as rosbag2 stores it.

    ``ros2msg`` from the .msg files when they exist, else ``ros2idl`` from the .idl
    files. Raises DefinitionNotFound when neither exists, ValueError for a bad name.
    """
    split_type(type_name)  # validate the root name
    for ext, encoding, kind in ((".msg", "ros2msg", "MSG"), (".idl", "ros2idl", "IDL")):
        seen: set[str] = set()

        def text_of(name: str, depth: int, ext=ext, kind=kind, seen=seen) -> str:
            if depth <= 0:
                raise RecursionError(f"reached max recursion depth resolving definition of {type_name}")
            pkg, ns, short = split_type(name)
            text = load(pkg, ns, short, ext)
            deps = msg_dependencies(text, pkg) if ext == ".msg" else idl_dependencies(text)
            out = text
            for dep in sorted(deps):
                key = "/".join(split_type(dep))  # pkg/Type and pkg/msg/Type are one type
                if key in seen:
                    continue
                seen.add(key)
                out += f"\n{SEPARATOR}\n{kind}: {dep}\n" + text_of(dep, depth - 1)
            return out

        try:
            body = text_of(type_name, MAX_DEPTH)
        except DefinitionNotFound:
            if ext == ".msg":
                continue  # rosbag2: "No .msg definition for ..., falling back to IDL"
            raise
        if ext == ".idl":
            body = f"{SEPARATOR}\nIDL: {type_name}\n" + body
        return encoding, body
    raise AssertionError("unreachable")


def first_field_type(msg_text: str) -> str | None:
    """Type of the first field of a .msg text (comments and constants skipped), or None."""
    for line in msg_text.splitlines():
        tokens = line.split("#", 1)[0].split(None, 2)
        if len(tokens) < 2:
            continue
        if "=" in tokens[1] or (len(tokens) > 2 and tokens[2].startswith("=")):
            continue  # a constant: "uint8 MODE_X=1" or "uint8 MODE_X = 1"
        return re.sub(r"\[[^\]]*\]$", "", tokens[0])
    return None


def starts_with_header(definition: str) -> bool:
    """True when the root message of a ``ros2msg`` definition begins with a std_msgs/Header."""
    root = definition.split(f"\n{SEPARATOR}\n", 1)[0]
    return first_field_type(root) in ("std_msgs/Header", "std_msgs/msg/Header")


def header_stamp_ns(cdr: bytes) -> int | None:
    """``header.stamp`` in ns of a serialized message whose first field is a std_msgs/Header.

    CDR: 4-byte encapsulation header (byte 1: 0/2 big endian, 1/3 little endian),
    then int32 sec and uint32 nanosec. None when the bytes are too short.
    """
    if len(cdr) < 12:
        return None
    endian = "<" if cdr[1] & 1 else ">"
    sec, nanosec = struct.unpack_from(endian + "iI", cdr, 4)
    return sec * 1_000_000_000 + nanosec


class TopicFilter:
    """Which topics to record.

    topics: absolute names to record (a missing leading '/' is added); empty = every topic.
    exclude: regular expressions; a topic matching any of them anywhere (re.search) is
    left out, also when it is listed in `topics`. Hidden topics (a name component
    starting with '_', e.g. action internals) are left out unless include_hidden,
    like ``ros2 bag record`` without ``--include-hidden-topics``.
    """

    def __init__(self, topics: Iterable[str] = (), exclude: Iterable[str] = (), include_hidden: bool = False):
        self.topics = frozenset(self.absolute(t) for t in topics if t.strip())
        self.exclude = []
        for rx in exclude:
            if not rx:
                continue
            try:
                self.exclude.append(re.compile(rx))
            except re.error as exc:
                raise ValueError(f"exclude: {rx!r} is not a regular expression: {exc}") from exc
        self.include_hidden = include_hidden

    @staticmethod
    def absolute(topic: str) -> str:
        topic = topic.strip()
        return topic if topic.startswith("/") else "/" + topic

    @staticmethod
    def hidden(topic: str) -> bool:
        return any(part.startswith("_") for part in topic.split("/") if part)

    def accepts(self, topic: str) -> bool:
        if self.topics and topic not in self.topics:
            return False
        if not self.include_hidden and self.hidden(topic) and topic not in self.topics:
            return False
        return not any(rx.search(topic) for rx in self.exclude)


@dataclass(frozen=True)
class OfferedQoS:
    """One publisher's QoS in rmw terms (policy names as in rmw, durations in ns)."""

    history: str = "unknown"
    depth: int = 0
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False


def _duration_yaml(ns: int, indent: str) -> list[str]:
    sec, nsec = divmod(max(int(ns), 0), 1_000_000_000)
    return [f"{indent}  sec: {sec}", f"{indent}  nsec: {nsec}"]


def qos_profiles_yaml(profiles: Sequence[OfferedQoS]) -> str:
    """The ``offered_qos_profiles`` channel metadata: a YAML list, policies as rmw integers.

    This is rosbag2's metadata-version-8 form, which its MCAP reader uses for a file
    without serialized bag metadata (the recorder writes none); Foxglove ignores it.
    """
    if not profiles:
        return "[]"
    lines: list[str] = []
    for q in profiles:
        lines += [
            f"- history: {HISTORY.get(q.history, 3)}",
            f"  depth: {int(q.depth)}",
            f"  reliability: {RELIABILITY.get(q.reliability, 3)}",
            f"  durability: {DURABILITY.get(q.durability, 3)}",
            "  deadline:",
            *_duration_yaml(q.deadline_ns, "  "),
            "  lifespan:",
            *_duration_yaml(q.lifespan_ns, "  "),
            f"  liveliness: {LIVELINESS.get(q.liveliness, 4)}",
            "  liveliness_lease_duration:",
            *_duration_yaml(q.liveliness_lease_duration_ns, "  "),
            f"  avoid_ros_namespace_conventions: {'true' if q.avoid_ros_namespace_conventions else 'false'}",
        ]
    return "\n".join(lines)


def request_policies(offers: Sequence[OfferedQoS]) -> tuple[str, str]:
    """(reliability, durability) to subscribe with so that every offer matches (rosbag2's rule).

    Reliable only if every publisher is reliable; transient local only if every
    publisher is transient local; otherwise best effort / volatile.
    """
    if not offers:
        return "best_effort", "volatile"
    rel = "reliable" if all(o.reliability == "reliable" for o in offers) else "best_effort"
    dur = "transient_local" if all(o.durability == "transient_local" for o in offers) else "volatile"
    return rel, dur


class McapRunWriter:
    """An MCAP file of serialized ROS 2 messages (profile ``ros2``, message encoding ``cdr``).

    One schema per type, one channel per topic; `close` writes the summary and
    footer and is safe to call more than once.
    """

    LIBRARY = "uav_sim_bridge recorder"

    def __init__(self, output: str | Path | IO[bytes], ros_distro: str = "jazzy", compression: str = "zstd"):
        import mcap
        from mcap.writer import CompressionType, Writer

        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
        if isinstance(output, (str, Path)):
            self._file: IO[bytes] | None = open(output, "wb")  # closed in close()
            stream: IO[bytes] = self._file
        else:
            self._file, stream = None, output
        library = f"{self.LIBRARY}; mcap {getattr(mcap, '__version__', '?')}"
        self._writer = Writer(stream, compression=comp)
        self._writer.start(profile="ros2", library=library)
        # rosbag2 (before serialized bag metadata) wrote exactly this record; its reader
        # then treats the channel QoS metadata as version 8 (integers), which is what we write.
        self._writer.add_metadata("rosbag2", {"ROS_DISTRO": ros_distro})
        self._schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self.closed = False

    def add_schema(self, type_name: str, encoding: str, definition: str) -> int:
        sid = self._schemas.get(type_name)
        if sid is None:
            sid = self._writer.register_schema(type_name, encoding, definition.encode())
            self._schemas[type_name] = sid
        return sid

    def add_topic(self, topic: str, schema_id: int, qos_yaml: str = "", type_hash: str = "") -> int:
        """The channel of a topic (registered on first use; schema_id 0 = no schema)."""
        cid = self.channels.get(topic)
        if cid is None:
            meta = {"offered_qos_profiles": qos_yaml, "topic_type_hash": type_hash}
            cid = self._writer.register_channel(topic, "cdr", schema_id, meta)
            self.channels[topic] = cid
            self.counts[topic] = 0
        return cid

    def write(self, topic: str, data: bytes, log_time: int, publish_time: int, sequence: int = 0) -> None:
        if self.closed:
            return
        self._writer.add_message(
            channel_id=self.channels[topic],
            log_time=max(int(log_time), 0),
            data=bytes(data),
            publish_time=max(int(publish_time), 0),
            sequence=int(sequence) & 0xFFFFFFFF,
        )
        self.counts[topic] += 1

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name, data)

    def flush(self) -> None:
        """Finish the current chunk and flush the stream (bounds what a hard kill loses)."""
        if not self.closed:
            self._writer.flush()

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.finish()
        finally:
            if self._file is not None:
                self._file.close()


# --- crash recovery ---------------------------------------------------------------------
def is_complete(path: str | Path) -> bool:
    """True when the MCAP at `path` ends with its summary and footer (the standard readers open it)."""
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            return make_reader(f).get_summary() is not None
    except Exception:  # the reader raises its own errors (and struct.error) for a truncated file
        return False


@dataclass(frozen=True)
class Recovered:
    messages: int
    channels: int
    truncated: bool  # the source ended inside a record (what a kill -9 leaves)
    reason: str


def recover(src: str | Path, dst: str | Path) -> Recovered:
    """Copy every complete record of a (possibly truncated) MCAP into a complete new file `dst`.

    A recorder killed with SIGKILL leaves its finished chunks (one per flush_period) and a
    partial last chunk, without summary and footer; the standard readers' seeking mode then
    fails. This reads the file as a stream (mcap.stream_reader), keeps schemas, channels,
    metadata and the messages of every complete chunk, and writes them with a summary.
    """
    from mcap.records import Channel, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
    from mcap.writer import CompressionType, Writer

    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    n = 0
    truncated, reason = False, "complete"
    with open(src, "rb") as f_in, open(dst, "wb") as f_out:
        w = Writer(f_out, compression=CompressionType.ZSTD)
        header_written = False
        new_schema: dict[int, int] = {}
        new_channel: dict[int, int] = {}
        try:
            for rec in StreamReader(f_in, skip_magic=False, emit_chunks=False).records:
                if not header_written and type(rec).__name__ == "Header":
                    w.start(profile=rec.profile, library=rec.library + "; recovered")
                    header_written = True
                    continue
                if not header_written:
                    w.start(profile="ros2", library="uav_sim_bridge recover")
                    header_written = True
                if isinstance(rec, Schema) and rec.id not in schemas:
                    schemas[rec.id] = rec
                    new_schema[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
                elif isinstance(rec, Channel) and rec.id not in channels:
                    channels[rec.id] = rec
                    sid = new_schema.get(rec.schema_id, 0)
                    new_channel[rec.id] = w.register_channel(rec.topic, rec.message_encoding, sid, rec.metadata)
                elif isinstance(rec, Metadata):
                    w.add_metadata(rec.name, rec.metadata)
                elif isinstance(rec, Message) and rec.channel_id in new_channel:
                    w.add_message(new_channel[rec.channel_id], rec.log_time, rec.data, rec.publish_time, rec.sequence)
                    n += 1
        except Exception as exc:  # EndOfFile, struct.error, a bad CRC in the cut chunk: the end of the data
            truncated, reason = True, f"{type(exc).__name__}: {exc}".strip(": ")
        if not header_written:
            w.start(profile="ros2", library="uav_sim_bridge recover")
        w.finish()
    return Recovered(n, len(channels), truncated, reason)


def repair_in_place(path: str | Path) -> Recovered:
    """`recover` into a temporary file beside `path`, then replace `path` with it (atomic)."""
    import os

    path = Path(path)
    tmp = path.with_name(path.name + ".recovering")
    result = recover(path, tmp)
    os.replace(tmp, path)
    return result


def fresh_path(path: str | Path) -> Path:
    """`path` if it does not exist, else the first free ``<stem>_<n><suffix>`` beside it."""
    path = Path(path)
    if not path.exists():
        return path
    n = 1
    while True:
        cand = path.with_name(f"{path.stem}_{n}{path.suffix}")
        if not cand.exists():
            return cand
        n += 1


# --- what a recording lost ----------------------------------------------------------------
@dataclass(frozen=True)
class TopicGaps:
    """Messages of one topic that a recording lacks, from the publishers' sequence numbers.

    The recorder writes each message's publication sequence number (DDS counts the samples of one
    writer 1, 2, 3, ...): a number skipped between two recorded messages of one writer is a message
    the recording lost (for a best-effort topic the middleware may also have dropped it). A writer
    started again (a process restarted) counts from 1 again: a restart, not a loss.
    """

    topic: str
    reliable: bool  # every publisher offered reliable delivery
    messages: int
    missing: int  # sequence numbers skipped within one writer's run (0 when not checked)
    restarts: int  # the sequence went back: a new writer (or a repeated latched sample)
    checked: bool
    reason: str  # why a topic could not be checked ("" when checked)


def _publishers_in(qos_yaml: str) -> tuple[int, bool]:
    rel = re.findall(r"^\s*reliability: (\d+)", qos_yaml, re.M)
    return len(re.findall(r"^- history:", qos_yaml, re.M)), bool(rel) and all(r == "1" for r in rel)


def sequence_gaps(path: str | Path) -> list[TopicGaps]:
    """Per topic of the MCAP at `path` (complete or cut by a crash: read as a stream up to the cut).

    A topic is checked when it had one publisher when recording started (its ``offered_qos_profiles``),
    every message carries a sequence number (recordings before this check wrote 0) and the numbers do
    not interleave (at most one restart per ten messages, or ten in all)."""
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    channels: dict[int, Channel] = {}
    seqs: dict[int, list[int]] = {}
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(rec, Channel):
                    channels.setdefault(rec.id, rec)
                elif isinstance(rec, Message):
                    seqs.setdefault(rec.channel_id, []).append(rec.sequence)
        except Exception:  # noqa: BLE001 - a cut file ends inside a record: count what precedes the cut
            pass
    out = []
    for cid, ch in sorted(channels.items(), key=lambda kv: kv[1].topic):
        q = seqs.get(cid, [])
        pubs, reliable = _publishers_in(ch.metadata.get("offered_qos_profiles", ""))
        missing = restarts = 0
        for a, b in zip(q, q[1:], strict=False):
            if b <= a:
                restarts += 1
            elif b > a + 1:
                missing += b - a - 1
        reason = ""
        if not q:
            reason = "no messages"
        elif 0 in q:
            reason = "no publication sequence numbers recorded"
        elif pubs != 1:
            reason = f"{pubs} publishers: their sequence numbers interleave"
        elif restarts > max(10, len(q) // 10):
            reason = f"{restarts} restarts in {len(q)} messages: several writers"
        out.append(TopicGaps(ch.topic, reliable, len(q), 0 if reason else missing, restarts, not reason, reason))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m uav_sim_bridge.recording recover BROKEN.mcap [OUT.mcap]`` (default: in place);
    ``python -m uav_sim_bridge.recording gaps RUN.mcap`` (messages lost, per topic)."""
    import argparse

    ap = argparse.ArgumentParser(
        prog="python -m uav_sim_bridge.recording",
        description="Make an MCAP cut off by a crash (kill -9) readable again; count what a recording lost.",
    )
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("recover", help="copy every complete chunk into a complete file")
    r.add_argument("src")
    r.add_argument("dst", nargs="?", help="output file (default: replace SRC)")
    g = sub.add_parser("gaps", help="messages the recording lost, per topic, from the publishers' sequence numbers")
    g.add_argument("src")
    a = ap.parse_args(argv)
    if a.cmd == "gaps":
        rows = sequence_gaps(a.src)
        for t in rows:
            kind = "reliable" if t.reliable else "best effort"
            what = f"{t.missing} missing, {t.restarts} restarts" if t.checked else f"not checked: {t.reason}"
            print(f"{t.topic}  [{kind}]  {t.messages} messages, {what}")
        rel = sum(t.missing for t in rows if t.reliable)
        be = sum(t.missing for t in rows if not t.reliable)
        n = sum(1 for t in rows if t.checked)
        print(f"{a.src}: {n} of {len(rows)} topics checked; missing: {rel} on reliable topics, {be} on best-effort")
        return 0
    if is_complete(a.src) and not a.dst:
        print(f"{a.src}: complete (summary and footer present); nothing to do")
        return 0
    res = repair_in_place(a.src) if not a.dst else recover(a.src, a.dst)
    print(
        f"{a.dst or a.src}: {res.messages} messages on {res.channels} channels recovered"
        + (f" (the source ended inside a record: {res.reason})" if res.truncated else "")
    )
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(main())
