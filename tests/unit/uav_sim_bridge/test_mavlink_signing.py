"""MAVLink 2 signing: key files, the receive-side rules, interoperation with pymavlink, the simulator endpoint."""

from __future__ import annotations

import base64
import hashlib
import os
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav

from uav_sim_bridge.mavlink_endpoint import MavlinkVehicleEndpoint
from uav_sim_bridge.mavlink_signing import (
    NEW_STREAM_WINDOW,
    SignatureVerifier,
    SigningConfig,
    SigningKeyError,
    Verdict,
    configure_outgoing,
    key_file_warning,
    key_fingerprint,
    load_key_file,
    signing_timestamp,
)

KEY = bytes(range(1, 33))
OTHER = bytes(range(101, 133))
ORIGIN = (47.397742, 8.545594, 488.0)


# --------------------------------------------------------------------------- key files
@pytest.mark.parametrize(
    "content",
    [
        KEY,  # raw
        KEY.hex().encode(),
        KEY.hex().upper().encode() + b"\n",
        base64.b64encode(KEY) + b"\n",
        base64.b64encode(KEY).rstrip(b"="),  # padding optional
        base64.urlsafe_b64encode(KEY),
        b"  " + KEY.hex().encode() + b"  \r\n",
    ],
)
def test_key_file_forms_raw_hex_and_base64_give_the_same_key(tmp_path, content):
    f = tmp_path / "k.key"
    f.write_bytes(content)
    assert load_key_file(f) == KEY


def test_a_passphrase_key_like_mavproxy_and_qgc_is_its_sha256_in_hex(tmp_path):
    f = tmp_path / "k.key"
    f.write_text(hashlib.sha256(b"correct horse").hexdigest() + "\n")
    assert load_key_file(f) == hashlib.sha256(b"correct horse").digest()


@pytest.mark.parametrize(
    ("content", "reason"),
    [
        (b"\x00" * 32, "all-zero key"),
        (b"00" * 32, "all-zero key"),
        (KEY[:31], "not a MAVLink signing key"),
        (bytes(range(200, 233)), "binary data"),
        (KEY.hex()[:-2].encode(), "not a MAVLink signing key"),
        (b"secret", "got 6 characters"),
        (base64.b64encode(KEY[:24]) + b"\n", "not a MAVLink signing key"),  # 32 bytes alone would be a raw key
        (b"", "not a MAVLink signing key"),
    ],
)
def test_unusable_keys_are_refused_naming_the_file(tmp_path, content, reason):
    f = tmp_path / "bad.key"
    f.write_bytes(content)
    with pytest.raises(SigningKeyError, match=reason) as err:
        load_key_file(f)
    assert str(f) in str(err.value)


def test_missing_key_file_and_loose_permissions_are_explained(tmp_path):
    with pytest.raises(SigningKeyError, match=r"nope.key: cannot read the signing key file"):
        load_key_file(tmp_path / "nope.key")
    f = tmp_path / "k.key"
    f.write_bytes(KEY)
    os.chmod(f, 0o600)
    assert key_file_warning(f) == ""
    os.chmod(f, 0o644)
    assert "readable by others (mode 644); chmod 600" in key_file_warning(f)


def test_the_key_never_appears_in_logs_only_its_fingerprint():
    cfg = SigningConfig(KEY, link_id=3)
    assert KEY.hex() not in repr(cfg) and key_fingerprint(KEY) in repr(cfg)
    assert key_fingerprint(KEY) != key_fingerprint(OTHER) and len(key_fingerprint(KEY)) == 8
    with pytest.raises(SigningKeyError):
        SigningConfig(KEY[:16])
    with pytest.raises(ValueError, match="link_id"):
        SigningConfig(KEY, link_id=256)


def test_signing_timestamp_counts_10_us_since_2015():
    assert signing_timestamp(1420070400.0) == 0
    assert signing_timestamp(1420070401.5) == 150_000
    assert signing_timestamp(0.0) == 0


# --------------------------------------------------------------------------- the verifier
class Sender:
    """A pymavlink sender with optional signing (the frames as bytes)."""

    def __init__(self, key: bytes | None, link_id: int = 0, sysid: int = 1, compid: int = 1, t: float | None = None):
        self.frames: list[bytes] = []
        self.mav = mav.MAVLink(self, srcSystem=sysid, srcComponent=compid)
        if key is not None:
            configure_outgoing(self.mav, SigningConfig(key, link_id), time.time() if t is None else t)

    def write(self, buf: bytes) -> None:
        self.frames.append(bytes(buf))

    def heartbeat(self) -> bytes:
        self.mav.heartbeat_send(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 0)
        return self.frames[-1]

    def command(self, cmd: int = mav.MAV_CMD_COMPONENT_ARM_DISARM) -> bytes:
        self.mav.command_long_send(1, 1, cmd, 0, 1, 0, 0, 0, 0, 0, 0)
        return self.frames[-1]


def test_frames_signed_by_pymavlink_with_our_key_are_accepted_and_others_dropped():
    v = SignatureVerifier(SigningConfig(KEY))
    good = Sender(KEY)
    assert v.check(good.heartbeat()) is Verdict.ACCEPTED
    assert v.check(good.command()) is Verdict.ACCEPTED
    assert v.check(Sender(None).command()) is Verdict.UNSIGNED
    assert v.check(Sender(OTHER).command()) is Verdict.BAD_SIGNATURE
    # MAVLink 1 cannot be signed
    v1 = mav.MAVLink(Sender(None), srcSystem=1, srcComponent=1)
    frame = mav.MAVLink_heartbeat_message(2, 3, 0, 0, 0, 3).pack(v1, force_mavlink1=True)
    assert v.check(frame) is Verdict.UNSIGNED
    # a signed frame altered in transit (payload byte flipped, CRC and signature kept)
    altered = bytearray(good.command())
    altered[12] ^= 0x01
    assert v.check(bytes(altered)) is Verdict.BAD_SIGNATURE
    assert v.counts[Verdict.ACCEPTED] == 2 and v.counts[Verdict.BAD_SIGNATURE] == 2 and v.counts[Verdict.UNSIGNED] == 2


def test_a_replayed_frame_is_dropped_and_a_stale_new_stream_too():
    v = SignatureVerifier(SigningConfig(KEY))
    s = Sender(KEY)
    f1, f2 = s.command(), s.command()
    assert v.check(f1) is Verdict.ACCEPTED
    assert v.check(f1) is Verdict.REPLAY  # the same timestamp again
    assert v.check(f2) is Verdict.ACCEPTED
    assert v.check(f1) is Verdict.REPLAY  # older than the stream's last
    # a new stream (other link id) more than a minute behind our clock: refused; within a minute: accepted
    old = Sender(KEY, link_id=7, t=time.time() - 2 * NEW_STREAM_WINDOW / 100_000)
    assert v.check(old.command()) is Verdict.REPLAY
    recent = Sender(KEY, link_id=8, t=time.time() - 30.0)
    assert v.check(recent.command()) is Verdict.ACCEPTED


def test_a_wrong_key_cannot_lock_the_real_sender_out_unlike_pymavlinks_own_check():
    """A forger who pushes a stream's timestamp far ahead must not make the real frames 'old'."""
    v = SignatureVerifier(SigningConfig(KEY))
    real = Sender(KEY, link_id=0)
    forger = Sender(OTHER, link_id=0, t=time.time() + 3600.0)  # same stream, one hour ahead
    assert v.check(real.command()) is Verdict.ACCEPTED
    assert v.check(forger.command()) is Verdict.BAD_SIGNATURE
    assert v.check(real.command()) is Verdict.ACCEPTED


def test_allowed_unsigned_message_ids_pass_and_are_counted_apart():
    radio_status = mav.MAVLINK_MSG_ID_RADIO_STATUS
    v = SignatureVerifier(SigningConfig(KEY, allow_unsigned={radio_status}))
    s = Sender(None, sysid=51, compid=68)
    s.mav.radio_status_send(200, 190, 100, 0, 0, 0, 0)
    assert v.check(s.frames[-1]) is Verdict.ALLOWED_UNSIGNED and Verdict.ALLOWED_UNSIGNED.accepted
    assert v.check(s.command()) is Verdict.UNSIGNED
    assert v.check(b"\xfd\x01") is Verdict.MALFORMED


def test_our_timestamp_follows_the_clock_and_the_newest_accepted_frame():
    clock = [time.time()]
    v = SignatureVerifier(SigningConfig(KEY), clock=lambda: clock[0])
    assert abs(v.timestamp - signing_timestamp(clock[0])) <= 1
    ahead = Sender(KEY, t=clock[0] + 20.0)
    assert v.check(ahead.command()) is Verdict.ACCEPTED
    assert v.timestamp >= signing_timestamp(clock[0] + 20.0)


# --------------------------------------------------------------------------- the simulator endpoint
def _poll_until(ep, client, pred, t0, timeout=3.0):
    deadline = time.monotonic() + timeout
    t = t0
    got: list = []
    while time.monotonic() < deadline:
        t += 0.05
        ep.poll(t)
        while (m := client.recv_match(blocking=False)) is not None:
            if m.get_type() != "BAD_DATA":
                got.append(m)
        hit = next((m for m in got if pred(m)), None)
        if hit is not None:
            return hit, t
    return None, t


def _client(port: int, key: bytes | None, link_id: int = 0, sysid: int = 255):
    c = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{port}", source_system=sysid, source_component=190, dialect="ardupilotmega"
    )
    if key is not None:
        c.setup_signing(key, sign_outgoing=True, link_id=link_id)
    return c


def test_signed_endpoint_obeys_only_correctly_signed_commands_and_counts_the_rest(monkeypatch):
    from test_mavlink_endpoint import make_state  # the endpoint tests' state helper

    monkeypatch.setenv("MAVLINK20", "1")  # mavutil speaks MAVLink 1 (which cannot be signed) otherwise
    ep = MavlinkVehicleEndpoint(1, 0, "multirotor", ORIGIN, signing=SigningConfig(KEY, link_id=0))
    clients = []
    try:
        ep.update_state(make_state((0.0, 0.0, 0.0)))
        good = _client(ep.port, KEY, link_id=1)
        unsigned = _client(ep.port, None, sysid=254)
        forger = _client(ep.port, OTHER, link_id=2, sysid=253)
        clients = [good, unsigned, forger]
        for c in clients:
            c.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        # only the signed client becomes a peer; its heartbeat answer is signed
        hb, t = _poll_until(ep, good, lambda m: m.get_type() == "HEARTBEAT", 100.0)
        assert hb is not None and hb.get_signed(), "the endpoint's frames must be signed (pymavlink checked it)"
        assert len(ep.peers) == 1
        # arm from the unsigned and the wrongly keyed sender: refused, not acknowledged, counted
        for c in (unsigned, forger):
            c.mav.command_long_send(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        text, t = _poll_until(ep, good, lambda m: m.get_type() == "STATUSTEXT" and "Signing" in m.text, t)
        assert text is not None and "2 unsigned 2 badsig" in text.text  # their heartbeats and arm commands
        st = ep.stats()
        assert (st.unsigned_rejected, st.bad_signature, st.replayed) == (2, 2, 0)
        assert not ep.armed and st.acks == {}
        # the same command, correctly signed: ACCEPTED
        good.mav.command_long_send(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        ack, t = _poll_until(ep, good, lambda m: m.get_type() == "COMMAND_ACK", t)
        assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED and ep.armed
    finally:
        for c in clients:
            c.close()
        ep.close()


def test_a_replayed_signed_command_is_refused_by_the_endpoint():
    from test_mavlink_endpoint import make_state

    ep = MavlinkVehicleEndpoint(1, 0, "multirotor", ORIGIN, signing=SigningConfig(KEY))
    try:
        ep.update_state(make_state((0.0, 0.0, 0.0)))
        s = Sender(KEY, link_id=4, sysid=255, compid=190)
        arm = s.command()
        import socket

        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.sendto(arm, ("127.0.0.1", ep.port))
            sock.sendto(arm, ("127.0.0.1", ep.port))  # a recorded copy sent again
            deadline = time.monotonic() + 3.0
            t = 10.0
            while ep.stats().datagrams_in < 2 and time.monotonic() < deadline:
                t += 0.05
                ep.poll(t)
        st = ep.stats()
        assert st.datagrams_in == 2 and st.replayed == 1 and st.acks == {"ACCEPTED": 1}
    finally:
        ep.close()
