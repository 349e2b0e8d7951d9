"""MAVLink 2 message signing: key files, signing outgoing traffic, checking incoming traffic (no ROS).

Used by both ends of the project's links: ``mavlink_bridge`` (the ground side) and the
simulator's per-vehicle endpoint (:mod:`uav_sim_bridge.mavlink_endpoint`), so signing is
tested end to end with one implementation of the rules.

The protocol (https://mavlink.io/en/guide/message_signing.html)
-----------------------------------------------------------------
A signed MAVLink 2 frame sets bit 0 of ``incompat_flags`` and carries 13 more bytes:
``link_id`` (1 byte), ``timestamp`` (6 bytes, little endian, units of 10 us since
2015-01-01 00:00:00 UTC) and ``signature`` = the first 6 bytes of
``SHA-256(secret_key + header + payload + CRC + link_id + timestamp)``. A receiver accepts
a frame only if the signature matches and its timestamp is newer than the last one seen
on the same *stream* ``(link_id, system id, component id)``; a stream never seen before is
accepted if its timestamp is at most one minute behind the receiver's own timestamp
(the largest of its clock and every accepted timestamp). That defeats replay.

Key file
--------
One file holds the 32-byte secret key, in one of three forms (detected in this order):

* **raw**: exactly 32 bytes, nothing else (``head -c 32 /dev/urandom > uav1.key``);
* **hex**: 64 hexadecimal digits (``openssl rand -hex 32 > uav1.key``);
* **base64**: standard or URL-safe base64 of 32 bytes, padding optional
  (``openssl rand -base64 32 > uav1.key``).

In the text forms, surrounding whitespace (a trailing newline) is ignored. An all-zero key
is refused: MAVLink's SETUP_SIGNING uses it to mean "signing off". MAVProxy's
``signing setup <passphrase>`` uses ``SHA-256(passphrase)`` as the key:
``printf %s "$PASSPHRASE" | sha256sum | cut -c1-64 > uav1.key`` gives the same key here.
Keep the file readable by its owner only (``chmod 600``); :func:`key_file_warning` says
when it is not. Logs show :func:`key_fingerprint`, never the key.

Why not pymavlink's own receive-side check
------------------------------------------
pymavlink (2.4.x) records a stream's timestamp *before* comparing the signature, so a
sender with a wrong key can move a stream's timestamp ahead and lock the real sender out
until it catches up. :class:`SignatureVerifier` checks the signature first and touches
the stream table only for frames that are authentic. Outgoing frames are signed by
pymavlink (``MAVLink.signing``), set up with :func:`configure_outgoing`.
"""

from __future__ import annotations

import base64
import binascii
import enum
import hashlib
import hmac
import os
import stat
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = [
    "KEY_LENGTH",
    "SIGNATURE_EPOCH_UNIX",
    "SigningConfig",
    "SigningKeyError",
    "SignatureVerifier",
    "Verdict",
    "configure_outgoing",
    "key_fingerprint",
    "key_file_warning",
    "load_key_file",
    "parse_key",
    "refresh_timestamp",
    "signing_timestamp",
]

KEY_LENGTH = 32
SIGNATURE_EPOCH_UNIX = 1420070400  # 2015-01-01T00:00:00Z
TICKS_PER_SECOND = 100_000  # the timestamp counts 10 us
NEW_STREAM_WINDOW = 60 * TICKS_PER_SECOND  # a new stream may lag our timestamp by one minute
SIGNATURE_BLOCK_LEN = 13
_V2_MARKER = 0xFD
_V2_HEADER_LEN = 10
_IFLAG_SIGNED = 0x01


class SigningKeyError(ValueError):
    """A key (file) is unusable; the message says which file and why."""


def parse_key(data: bytes, source: str = "key") -> bytes:
    """The 32-byte secret from a key file's content (raw, hex or base64; see the module doc)."""
    if len(data) == KEY_LENGTH:
        key = bytes(data)
    else:
        try:
            text = data.decode("ascii").strip()
        except UnicodeDecodeError:
            raise SigningKeyError(
                f"{source}: {len(data)} bytes of binary data; a raw key is exactly {KEY_LENGTH} bytes"
            ) from None
        key = _decode_text_key(text, source)
    if not any(key):
        raise SigningKeyError(f"{source}: the all-zero key means 'signing disabled' in MAVLink; use a random key")
    return key


def _decode_text_key(text: str, source: str) -> bytes:
    if len(text) == 2 * KEY_LENGTH:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass  # maybe base64 of another length; fall through
    compact = "".join(text.split()).replace("-", "+").replace("_", "/")  # URL-safe alphabet too
    try:
        key = base64.b64decode(compact + "=" * (-len(compact) % 4), validate=True)
    except (binascii.Error, ValueError):
        key = b""
    if len(key) == KEY_LENGTH:
        return key
    raise SigningKeyError(
        f"{source}: not a MAVLink signing key: expected {KEY_LENGTH} raw bytes, {2 * KEY_LENGTH} hex digits "
        f"or base64 of {KEY_LENGTH} bytes (got {len(text)} characters of text)"
    )


def load_key_file(path: str | os.PathLike[str]) -> bytes:
    """Read and parse a key file; :class:`SigningKeyError` naming the file if it is unusable."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise SigningKeyError(f"{p}: cannot read the signing key file ({exc.strerror or exc})") from None
    return parse_key(data, str(p))


def key_file_warning(path: str | os.PathLike[str]) -> str:
    """A warning if group or others may read the key file, else ''."""
    try:
        mode = Path(path).stat().st_mode
    except OSError:
        return ""
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        return f"{path}: the signing key is readable by others (mode {stat.S_IMODE(mode):o}); chmod 600 it"
    return ""


def key_fingerprint(key: bytes) -> str:
    """A short, non-secret name of a key for logs: the first 4 bytes of SHA-256(SHA-256(key)), hex."""
    return hashlib.sha256(hashlib.sha256(key).digest()).hexdigest()[:8]


def signing_timestamp(unix_time: float) -> int:
    """MAVLink signing timestamp (10 us since 2015-01-01 UTC) of a Unix time (s)."""
    return max(0, int((unix_time - SIGNATURE_EPOCH_UNIX) * TICKS_PER_SECOND))


@dataclass(frozen=True)
class SigningConfig:
    """Signing settings of one link.

    Attributes:
        key: The 32-byte secret.
        link_id: Link id carried in this end's signatures, 0..255 (one per link; the
            stream a receiver tracks is ``(link_id, system id, component id)``).
        sign_outgoing: Sign what this end sends.
        allow_unsigned: Message ids accepted without a valid signature (e.g. 109
            RADIO_STATUS, which SiK radios inject unsigned; ArduPilot accepts it too).
            Empty by default: every unsigned or badly signed message is dropped.
    """

    key: bytes
    link_id: int = 0
    sign_outgoing: bool = True
    allow_unsigned: frozenset[int] = field(default_factory=frozenset)

    def __post_init__(self) -> None:
        if len(self.key) != KEY_LENGTH:
            raise SigningKeyError(f"signing key must be {KEY_LENGTH} bytes, got {len(self.key)}")
        if not 0 <= int(self.link_id) <= 255:
            raise ValueError(f"signing link_id must be in 0..255, got {self.link_id}")
        object.__setattr__(self, "key", bytes(self.key))
        object.__setattr__(self, "allow_unsigned", frozenset(int(i) for i in self.allow_unsigned))

    def __repr__(self) -> str:  # never print the secret
        return (
            f"SigningConfig(key={key_fingerprint(self.key)}, link_id={self.link_id}, "
            f"sign_outgoing={self.sign_outgoing}, allow_unsigned={sorted(self.allow_unsigned)})"
        )


def configure_outgoing(mav: Any, cfg: SigningConfig, unix_time: float | None = None) -> None:
    """Make a pymavlink ``MAVLink`` object sign what it sends (and nothing else).

    Only the sending side of pymavlink's signing state is set; incoming frames are
    checked with :class:`SignatureVerifier`, so ``mav`` must not be used for parsing
    (pymavlink would verify there with its own rules).
    """
    mav.signing.secret_key = cfg.key
    mav.signing.link_id = int(cfg.link_id)
    mav.signing.sign_outgoing = bool(cfg.sign_outgoing)
    refresh_timestamp(mav, time.time() if unix_time is None else unix_time)


def refresh_timestamp(mav: Any, unix_time: float, floor: int = 0) -> None:
    """Keep the outgoing timestamp at least at the wall clock (and ``floor``): call before sending.

    pymavlink only adds 1 (10 us) per frame, which falls behind real time; a receiver
    that restarts would then refuse our stream as more than a minute old.
    """
    mav.signing.timestamp = max(int(mav.signing.timestamp), signing_timestamp(unix_time), int(floor))


class Verdict(enum.Enum):
    """Outcome of checking one incoming frame."""

    ACCEPTED = "accepted"  # signed with our key, fresh timestamp
    ALLOWED_UNSIGNED = "allowed_unsigned"  # no valid signature, but its message id is allowed unsigned
    UNSIGNED = "unsigned"  # MAVLink 1 or an unsigned MAVLink 2 frame
    BAD_SIGNATURE = "bad_signature"  # signed, but not with our key (or altered)
    REPLAY = "replay"  # authentic signature, but an old timestamp (replayed or a stale new stream)
    MALFORMED = "malformed"  # too short to be a frame

    @property
    def accepted(self) -> bool:
        return self in (Verdict.ACCEPTED, Verdict.ALLOWED_UNSIGNED)


class SignatureVerifier:
    """Checks incoming frames against one key; keeps the stream table and counters.

    Args:
        cfg: The link's signing settings (key, allowed unsigned message ids).
        clock: Unix time source (s) for this end's own timestamp.
        max_streams: Bound on the stream table (the least recently used stream is
            forgotten first; a forgotten stream must then pass the one-minute rule).
    """

    def __init__(self, cfg: SigningConfig, clock: Callable[[], float] = time.time, max_streams: int = 256) -> None:
        self._cfg = cfg
        self._clock = clock
        self._max_streams = int(max_streams)
        self._streams: dict[tuple[int, int, int], int] = {}
        self._timestamp = 0
        self.counts: dict[Verdict, int] = dict.fromkeys(Verdict, 0)

    @property
    def config(self) -> SigningConfig:
        return self._cfg

    @property
    def timestamp(self) -> int:
        """Largest timestamp of this end: its clock and every accepted frame's."""
        self._timestamp = max(self._timestamp, signing_timestamp(self._clock()))
        return self._timestamp

    def check(self, frame: bytes | bytearray) -> Verdict:
        """Verdict on one complete frame (as received: header to signature)."""
        verdict = self._check(bytes(frame))
        self.counts[verdict] += 1
        return verdict

    def check_many(self, frames: Iterable[bytes | bytearray]) -> list[Verdict]:
        return [self.check(f) for f in frames]

    def _check(self, frame: bytes) -> Verdict:
        if len(frame) < 8:
            return Verdict.MALFORMED
        signed = frame[0] == _V2_MARKER and bool(frame[2] & _IFLAG_SIGNED)
        if frame[0] == _V2_MARKER:
            if len(frame) < _V2_HEADER_LEN + 2:
                return Verdict.MALFORMED
            msg_id = frame[7] | (frame[8] << 8) | (frame[9] << 16)
        else:
            msg_id = frame[5]
        if not signed:
            return Verdict.ALLOWED_UNSIGNED if msg_id in self._cfg.allow_unsigned else Verdict.UNSIGNED
        if len(frame) < _V2_HEADER_LEN + 2 + SIGNATURE_BLOCK_LEN:
            return Verdict.MALFORMED
        expected = hashlib.sha256(self._cfg.key + frame[:-6]).digest()[:6]
        if not hmac.compare_digest(expected, frame[-6:]):
            return Verdict.ALLOWED_UNSIGNED if msg_id in self._cfg.allow_unsigned else Verdict.BAD_SIGNATURE
        link_id = frame[-13]
        ts = int.from_bytes(frame[-12:-6], "little")
        stream = (link_id, frame[5], frame[6])
        last = self._streams.get(stream)
        if last is not None:
            if ts <= last:
                return Verdict.REPLAY
        elif ts + NEW_STREAM_WINDOW < self.timestamp:
            return Verdict.REPLAY
        self._streams.pop(stream, None)
        self._streams[stream] = ts
        if len(self._streams) > self._max_streams:
            del self._streams[next(iter(self._streams))]
        self._timestamp = max(self._timestamp, ts)
        return Verdict.ACCEPTED
