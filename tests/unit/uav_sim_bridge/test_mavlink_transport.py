"""mavlink_bridge transports on loopback: UDP server peer learning, TCP reconnects after a dead peer, serial on a pty."""

from __future__ import annotations

import os
import re
import socket
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from uav_sim_bridge.mavlink_link import FaultEvent, LinkConfig, LinkUrl, MavlinkLink
from uav_sim_bridge.mavlink_transport import SerialPort, TcpClient, UdpClient, UdpServer, open_transport

ORIGIN = (47.397742, 8.545594, 488.0)


def heartbeat_frame(sysid: int = 1) -> bytes:
    src = mav.MAVLink(None, srcSystem=sysid, srcComponent=1)
    return mav.MAVLink_heartbeat_message(2, 3, 0, 0, 3, 3).pack(src)


def free_port(kind=socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(pred, timeout: float, what: str, poll=lambda: None):
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        poll()
        time.sleep(0.005)


def test_udp_server_answers_only_the_address_the_link_recognised():
    tr = UdpServer(LinkUrl("udpin", "127.0.0.1", free_port()))
    tr.open(0.0)
    autopilot, stranger = (
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM),
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM),
    )
    try:
        for s in (autopilot, stranger):
            s.bind(("127.0.0.1", 0))
            s.settimeout(2.0)
        assert not tr.connected and tr.send(b"x") is False  # nobody to talk to yet
        stranger.sendto(b"\xfe garbage", tr.local_address)
        autopilot.sendto(heartbeat_frame(), tr.local_address)
        got: list = []
        wait_for(lambda: len(got) >= 2, 2.0, "two datagrams", lambda: got.extend(tr.receive()))
        by_source = {src: data for data, src in got}
        tr.learn(autopilot.getsockname())  # what the link does for the autopilot's datagram only
        assert tr.peer == autopilot.getsockname() and tr.send(b"hello")
        assert autopilot.recvfrom(100)[0] == b"hello"
        assert by_source[stranger.getsockname()] == b"\xfe garbage"
        assert "autopilot heard from 127.0.0.1" in tr.drain_log()[0]
    finally:
        autopilot.close()
        stranger.close()
        tr.close()


def test_udp_bind_failure_is_a_startup_error_naming_the_url():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        with pytest.raises(OSError, match=f"udpin://127.0.0.1:{port}: cannot bind"):
            open_transport(LinkUrl("udpin", "127.0.0.1", port), 0.0)
    with pytest.raises(OSError, match="cannot resolve"):
        open_transport(LinkUrl("udpout", "no-such-host.invalid", 14550), 0.0)


def test_udp_client_sends_to_its_address_and_hears_the_reply():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as peer:
        peer.bind(("127.0.0.1", 0))
        peer.settimeout(2.0)
        tr = UdpClient(LinkUrl("udpout", "127.0.0.1", peer.getsockname()[1]))
        tr.open(0.0)
        try:
            assert tr.connected and tr.send(b"ping")
            data, addr = peer.recvfrom(100)
            peer.sendto(b"pong", addr)
            got: list = []
            wait_for(lambda: got, 2.0, "the reply", lambda: got.extend(tr.receive()))
            assert got[0][0] == b"pong"
        finally:
            tr.close()


class TcpAutopilot:
    """A TCP server that sends a heartbeat every 0.2 s to whoever connects."""

    def __init__(self, port: int = 0) -> None:
        self.srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.srv.bind(("127.0.0.1", port))
        self.srv.listen(4)
        self.srv.setblocking(False)
        self.port = self.srv.getsockname()[1]
        self.conns: list[socket.socket] = []
        self.accepted = 0
        self._next = 0.0

    def serve(self) -> None:
        try:
            c, _ = self.srv.accept()
            c.setblocking(False)
            self.conns.append(c)
            self.accepted += 1
        except BlockingIOError:
            pass
        if time.monotonic() >= self._next:
            self._next = time.monotonic() + 0.2
            for c in self.conns:
                try:
                    c.send(heartbeat_frame())
                except OSError:
                    pass
            for c in self.conns:
                try:
                    c.recv(65536)
                except (BlockingIOError, OSError):
                    pass

    def die(self) -> None:
        for c in self.conns:
            c.close()
        self.conns.clear()
        self.srv.close()


def test_a_dead_tcp_peer_ends_in_a_reported_link_loss_and_paced_reconnects_not_a_busy_loop():
    ap = TcpAutopilot()
    tr = TcpClient(LinkUrl("tcp", "127.0.0.1", ap.port))
    link = MavlinkLink("uav1", LinkConfig(origin=ORIGIN, datagram=False, link_timeout=3.0), tr.send)
    events: list = []
    attempts = {"n": 0}
    real_start = tr._start_connect

    def counting_start(now):
        attempts["n"] += 1
        real_start(now)

    tr._start_connect = counting_start
    tr.open(time.monotonic())

    def run_once(serve=True):
        now = time.monotonic()
        if serve:
            ap.serve()
        tr.poll(now)
        for data, _ in tr.receive():
            link.feed(data, now)
        was_ok = link.link_ok
        link.tick(now)
        if was_ok and not link.link_ok:
            tr.reset("no autopilot heartbeat", now)
        events.extend(link.drain_events())

    try:
        wait_for(lambda: link.link_ok, 5.0, "the TCP link up", run_once)
        ap.die()  # the autopilot process dies: EOF on the connection, nobody listening any more
        t_dead = time.monotonic()
        cpu0 = time.process_time()
        wait_for(lambda: not link.link_ok, 5.0, "link loss", lambda: run_once(serve=False))
        assert time.monotonic() - t_dead <= 3.0 + 0.2
        loss = [e for e in events if isinstance(e, FaultEvent)]
        assert loss and loss[-1].active
        # keep polling at 200 Hz for 4 s more: reconnect attempts are paced by the back-off (1, 2, 4 s ...)
        end = time.monotonic() + 4.0
        while time.monotonic() < end:
            run_once(serve=False)
            time.sleep(0.005)
        assert 2 <= attempts["n"] <= 5, attempts
        assert time.process_time() - cpu0 < 2.0  # ~7 s of polling must not burn a core
        log = "\n".join(tr.drain_log())
        assert re.search(r"(the peer closed the connection|Connection reset by peer)\)?; retrying in 1 s", log), log
        assert "retrying in 4 s" in log
        # the autopilot comes back on the same port: reconnect and the loss ends
        ap = TcpAutopilot(ap.port)
        wait_for(lambda: link.link_ok, 12.0, "the link back", run_once)
        assert not [e for e in events if isinstance(e, FaultEvent)][-1].active and tr.reconnects >= 1
    finally:
        tr.close()
        ap.die()


def test_serial_port_on_a_pty_reads_writes_and_reopens_after_an_io_error():
    master, slave = os.openpty()
    path = os.ttyname(slave)
    tr = SerialPort(LinkUrl("serial", device=path, baud=57600))
    tr.open(0.0)
    try:
        os.write(master, heartbeat_frame())
        got: list = []
        wait_for(
            lambda: sum(len(d) for d, _ in got) >= len(heartbeat_frame()),
            2.0,
            "bytes",
            lambda: got.extend(tr.receive()),
        )
        assert b"".join(d for d, _ in got) == heartbeat_frame()
        assert tr.send(b"\xfd\x00abc")
        wait_for(lambda: True, 0.1, "")
        assert os.read(master, 100) == b"\xfd\x00abc"
        os.close(master)  # the adapter goes away: the next read fails
        os.close(slave)
        master = slave = -1
        tr.receive()
        assert not tr.connected and "read error" in "\n".join(tr.drain_log())
        tr.poll(0.5)
        assert not tr.connected  # not before the back-off
    finally:
        tr.close()
        for fd in (master, slave):
            if fd >= 0:
                os.close(fd)
    with pytest.raises(OSError, match="cannot open /dev/does-not-exist"):
        open_transport(LinkUrl("serial", device="/dev/does-not-exist", baud=57600), 0.0)
