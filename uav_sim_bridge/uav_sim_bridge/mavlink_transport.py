"""Byte transports of ``mavlink_bridge``'s links: UDP server and client, TCP client, serial port (stdlib only, no ROS).

Every transport is non-blocking and driven by the caller's clock: :meth:`Transport.poll`
does the housekeeping (a TCP connect in progress, reconnect attempts, flushing what a
stream socket could not take at once), :meth:`Transport.receive` returns what arrived
(bounded per call, so a flood cannot starve the rest of the node), :meth:`Transport.send`
writes one frame or says it could not. Nothing here retries in a loop: a dead TCP peer
or an unplugged serial adapter is closed and re-opened after a back-off (1 s, doubling to
``max_backoff``), and the link above it reports the loss from the missing heartbeats.

==========  ===================================================================================
udpin       bind ``host:port``; the peer is the source the link first recognised the autopilot in
            (:meth:`UdpServer.learn`); while that autopilot is alive, datagrams from any other
            source are counted and dropped (:meth:`Transport.accepts`) - a sender that copies
            the autopilot's system id cannot take the link over; after a link loss the next
            source with the autopilot's heartbeat is adopted (an autopilot that restarted on a
            new port). Signing is what authenticates; this keeps a live link where it is.
udpout      send to ``host:port`` from a free port on the local address that routes there
            (127.0.0.1 for a loopback peer: nothing listens on other interfaces); datagrams from
            any source but ``host:port`` are counted and dropped
tcp         connect to ``host:port``; keep-alive probes after 5 s idle; on EOF, reset or an
            explicit :meth:`Transport.reset` (the link lost its heartbeat): close, back off, reconnect
serial      ``device`` at ``baud``, raw 8N1, no flow control; re-opened after an I/O error
==========  ===================================================================================
"""

from __future__ import annotations

import errno
import os
import select
import socket
import termios
import tty
from abc import ABC, abstractmethod

from uav_sim_bridge.mavlink_link import SERIAL, TCP, UDPIN, UDPOUT, LinkUrl

__all__ = ["SerialPort", "TcpClient", "Transport", "UdpClient", "UdpServer", "open_transport"]

MAX_DATAGRAM = 65535
MAX_OUTBUF = 64 * 1024  # bytes a stream transport queues before it drops frames


class Transport(ABC):
    """One link's byte transport (see the module doc)."""

    def __init__(self, url: LinkUrl, max_chunks: int = 256, max_backoff: float = 8.0) -> None:
        self.url = url
        self.max_chunks = int(max_chunks)
        self.max_backoff = float(max_backoff)
        self.errors = 0  # socket / device errors seen
        self.reconnects = 0
        self.foreign_dropped = 0  # datagrams from sources other than the link's peer (dropped)
        self._log: list[str] = []

    def drain_log(self) -> list[str]:
        """Messages about the transport's state (connected, lost, retrying) since the last call."""
        out, self._log = self._log, []
        return out

    @property
    @abstractmethod
    def connected(self) -> bool:
        """True if a frame sent now could reach the peer."""

    @abstractmethod
    def open(self, now: float) -> None:
        """Bind / connect / open; OSError (with the URL in the message) if that is impossible at start."""

    @abstractmethod
    def receive(self) -> list[tuple[bytes, tuple[str, int] | None]]:
        """Pending (data, source address or None) chunks, at most ``max_chunks``."""

    @abstractmethod
    def send(self, data: bytes) -> bool:
        """Queue one frame; False if it cannot be sent (no peer, disconnected, buffer full, error)."""

    def poll(self, now: float) -> None:  # noqa: B027 - optional housekeeping
        """Timed housekeeping (connects, reconnects, flushing)."""

    def accepts(self, source: tuple[str, int] | None, peer_alive: bool) -> bool:
        """False (counted) if data from ``source`` must be dropped: not the link's peer. Streams: always True."""
        return True

    def _drop_foreign(self, source: tuple[str, int] | None) -> bool:
        self.foreign_dropped += 1
        n = self.foreign_dropped
        if n in (1, 10, 100) or n % 1000 == 0:
            where = f"{source[0]}:{source[1]}" if source else "?"
            peer = getattr(self, "_peer", None)
            self._log.append(
                f"{self.url}: dropping datagrams from {where}, not the autopilot's address "
                f"{peer[0]}:{peer[1] if peer else ''} ({n} so far)"
                if peer
                else f"{self.url}: dropping datagrams from {where} ({n} so far)"
            )
        return False

    def learn(self, source: tuple[str, int] | None) -> None:  # noqa: B027 - UDP server only
        """The link recognised the autopilot in data from ``source``."""

    def reset(self, reason: str, now: float) -> None:  # noqa: B027 - stream transports only
        """Drop the connection and reconnect (after the back-off)."""

    @abstractmethod
    def close(self) -> None: ...


# --------------------------------------------------------------------------
# UDP
# --------------------------------------------------------------------------
class _Udp(Transport):
    def __init__(self, url: LinkUrl, **kw: float) -> None:
        super().__init__(url, **kw)
        self._sock: socket.socket | None = None
        self._peer: tuple[str, int] | None = None

    @property
    def connected(self) -> bool:
        return self._sock is not None and self._peer is not None

    @property
    def peer(self) -> tuple[str, int] | None:
        return self._peer

    @property
    def local_address(self) -> tuple[str, int]:
        assert self._sock is not None
        host, port = self._sock.getsockname()[:2]
        return str(host), int(port)

    def _make_socket(self, bind: tuple[str, int]) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.setblocking(False)
            try:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            except OSError:
                pass
            sock.bind(bind)
        except OSError as exc:
            sock.close()
            raise OSError(exc.errno, f"{self.url}: cannot bind {bind[0]}:{bind[1]} ({exc.strerror})") from None
        self._sock = sock

    def receive(self) -> list[tuple[bytes, tuple[str, int] | None]]:
        out: list[tuple[bytes, tuple[str, int] | None]] = []
        if self._sock is None:
            return out
        for _ in range(self.max_chunks):
            try:
                data, addr = self._sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ICMP port unreachable reported on the socket: count, go on (bounded)
                self.errors += 1
                continue
            out.append((data, (str(addr[0]), int(addr[1]))))
        return out

    def send(self, data: bytes) -> bool:
        if self._sock is None or self._peer is None:
            return False
        try:
            self._sock.sendto(data, self._peer)
        except OSError:
            self.errors += 1
            return False
        return True

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None


class UdpServer(_Udp):
    """``udpin://host:port``: bound locally; answers the address the autopilot's frames come from."""

    def open(self, now: float) -> None:
        self._make_socket((self.url.host, self.url.port))

    def accepts(self, source: tuple[str, int] | None, peer_alive: bool) -> bool:
        if self._peer is None or source == self._peer or not peer_alive:
            return True
        return self._drop_foreign(source)

    def learn(self, source: tuple[str, int] | None) -> None:
        if source is not None and source != self._peer:
            if self._peer is not None:
                self._log.append(
                    f"{self.url}: autopilot now at {source[0]}:{source[1]} (was {self._peer[0]}:{self._peer[1]})"
                )
            else:
                self._log.append(f"{self.url}: autopilot heard from {source[0]}:{source[1]}")
            self._peer = source


class UdpClient(_Udp):
    """``udpout://host:port``: sends to a fixed address from a free local port."""

    def open(self, now: float) -> None:
        try:
            host = socket.gethostbyname(self.url.host)
        except OSError as exc:
            raise OSError(errno.EINVAL, f"{self.url}: cannot resolve {self.url.host!r} ({exc})") from None
        self._make_socket((local_address_for(host, self.url.port), 0))
        self._peer = (host, self.url.port)

    def accepts(self, source: tuple[str, int] | None, peer_alive: bool) -> bool:
        return True if source == self._peer else self._drop_foreign(source)


def local_address_for(host: str, port: int) -> str:
    """The local IPv4 address the kernel would send to ``host`` from (127.0.0.1 for a loopback host)."""
    if host.startswith("127."):
        return "127.0.0.1"
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.connect((host, port))  # UDP: no packet is sent, only a route looked up
        return str(probe.getsockname()[0])
    except OSError:
        return "0.0.0.0"  # no route now (an interface not up yet): any, sources still filtered
    finally:
        probe.close()


# --------------------------------------------------------------------------
# Stream transports (TCP, serial): an output buffer and reconnects with back-off
# --------------------------------------------------------------------------
class _Stream(Transport):
    def __init__(self, url: LinkUrl, **kw: float) -> None:
        super().__init__(url, **kw)
        self._out = bytearray()
        self._backoff = 1.0
        self._next_attempt = 0.0
        self._now = 0.0
        self.dropped_bytes = 0

    def _schedule_retry(self, now: float, why: str) -> None:
        self._next_attempt = now + self._backoff
        self._log.append(f"{self.url}: {why}; retrying in {self._backoff:g} s")
        self._backoff = min(self._backoff * 2.0, self.max_backoff)

    def send(self, data: bytes) -> bool:
        if not self.connected:
            return False
        if len(self._out) + len(data) > MAX_OUTBUF:
            self.dropped_bytes += len(data)
            return False
        self._out += data
        self._flush()
        return True

    @abstractmethod
    def _flush(self) -> None: ...


class TcpClient(_Stream):
    """``tcp://host:port``: a TCP client that reconnects (see the module doc)."""

    CONNECT_TIMEOUT = 5.0

    def __init__(self, url: LinkUrl, **kw: float) -> None:
        super().__init__(url, **kw)
        self._sock: socket.socket | None = None
        self._state = "idle"  # idle, connecting, connected
        self._connect_started = 0.0
        self._addr: tuple[str, int] | None = None

    @property
    def connected(self) -> bool:
        return self._state == "connected"

    def open(self, now: float) -> None:
        try:
            self._addr = (socket.gethostbyname(self.url.host), self.url.port)
        except OSError as exc:
            raise OSError(errno.EINVAL, f"{self.url}: cannot resolve {self.url.host!r} ({exc})") from None
        self._start_connect(now)

    def _start_connect(self, now: float) -> None:
        assert self._addr is not None
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_KEEPALIVE, 1)
        for opt, value in (("TCP_KEEPIDLE", 5), ("TCP_KEEPINTVL", 2), ("TCP_KEEPCNT", 3)):
            if hasattr(socket, opt):
                sock.setsockopt(socket.IPPROTO_TCP, getattr(socket, opt), value)
        rc = sock.connect_ex(self._addr)
        self._sock = sock
        self._connect_started = now
        if rc == 0:
            self._on_connected()
        elif rc in (errno.EINPROGRESS, errno.EWOULDBLOCK, errno.EALREADY):
            self._state = "connecting"
        else:
            self._drop(now, f"connect failed ({os.strerror(rc)})")

    def _on_connected(self) -> None:
        self._state = "connected"
        self._backoff = 1.0
        self._out.clear()
        self._log.append(f"{self.url}: connected")

    def _drop(self, now: float, why: str) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
        was = self._state
        self._state = "idle"
        self._out.clear()
        if was == "connected":
            self.reconnects += 1
        self.errors += 1
        self._schedule_retry(now, why)

    def reset(self, reason: str, now: float) -> None:
        if self._state != "idle":
            self._drop(now, f"closing the connection: {reason}")

    def poll(self, now: float) -> None:
        self._now = now
        if self._state == "idle" and self._addr is not None and now >= self._next_attempt:
            self._start_connect(now)
        if self._state == "connecting" and self._sock is not None:
            _, writable, _ = select.select([], [self._sock], [], 0)
            if writable:
                err = self._sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
                if err == 0:
                    self._on_connected()
                else:
                    self._drop(now, f"connect failed ({os.strerror(err)})")
            elif now - self._connect_started > self.CONNECT_TIMEOUT:
                self._drop(now, f"connect timed out after {self.CONNECT_TIMEOUT:g} s")
        if self._state == "connected" and self._out:
            self._flush()

    def receive(self) -> list[tuple[bytes, tuple[str, int] | None]]:
        out: list[tuple[bytes, tuple[str, int] | None]] = []
        if self._state != "connected" or self._sock is None:
            return out
        for _ in range(self.max_chunks):
            try:
                data = self._sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:
                self._drop(self._now, f"connection error ({exc.strerror or exc})")
                break
            if not data:
                self._drop(self._now, "the peer closed the connection")
                break
            out.append((data, None))
        return out

    def _flush(self) -> None:
        if self._sock is None or not self._out:
            return
        try:
            n = self._sock.send(self._out)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as exc:
            self._drop(self._now, f"send failed ({exc.strerror or exc})")
            return
        del self._out[:n]

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
        self._state = "idle"
        self._addr = None


_BAUD = {int(name[1:]): getattr(termios, name) for name in dir(termios) if name[:1] == "B" and name[1:].isdigit()}


class SerialPort(_Stream):
    """``/dev/ttyX:baud``: raw 8N1 serial port, re-opened after an I/O error (USB adapters come and go)."""

    def __init__(self, url: LinkUrl, **kw: float) -> None:
        super().__init__(url, **kw)
        self._fd: int | None = None

    @property
    def connected(self) -> bool:
        return self._fd is not None

    def open(self, now: float) -> None:
        if self.url.baud not in _BAUD:
            raise OSError(errno.EINVAL, f"{self.url}: baud rate {self.url.baud} is not supported by this system")
        try:
            self._open_device()
        except OSError as exc:
            raise OSError(exc.errno, f"{self.url}: cannot open {self.url.device} ({exc.strerror})") from None

    def _open_device(self) -> None:
        fd = os.open(self.url.device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        try:
            tty.setraw(fd)
            attrs = termios.tcgetattr(fd)
            speed = _BAUD[self.url.baud]
            attrs[2] = (attrs[2] & ~(termios.CSIZE | termios.PARENB | termios.CSTOPB)) | termios.CS8
            attrs[2] |= termios.CLOCAL | termios.CREAD
            if hasattr(termios, "CRTSCTS"):
                attrs[2] &= ~termios.CRTSCTS
            attrs[0] &= ~(termios.IXON | termios.IXOFF | termios.IXANY)
            attrs[4] = attrs[5] = speed
            termios.tcsetattr(fd, termios.TCSANOW, attrs)
        except (OSError, termios.error):
            os.close(fd)
            raise
        self._fd = fd
        self._backoff = 1.0
        self._out.clear()

    def _fail(self, why: str) -> None:
        if self._fd is not None:
            try:
                os.close(self._fd)
            except OSError:
                pass
            self._fd = None
            self.reconnects += 1
        self.errors += 1
        self._out.clear()
        self._schedule_retry(self._now, why)

    def reset(self, reason: str, now: float) -> None:
        self._now = now  # a serial line has no connection to drop: the loss is the radio's, keep the port

    def poll(self, now: float) -> None:
        self._now = now
        if self._fd is None and now >= self._next_attempt:
            try:
                self._open_device()
                self._log.append(f"{self.url}: re-opened")
            except (OSError, termios.error) as exc:
                self._fail(f"cannot open ({getattr(exc, 'strerror', None) or exc})")
        if self._fd is not None and self._out:
            self._flush()

    def receive(self) -> list[tuple[bytes, tuple[str, int] | None]]:
        out: list[tuple[bytes, tuple[str, int] | None]] = []
        for _ in range(self.max_chunks):
            if self._fd is None:
                break
            try:
                data = os.read(self._fd, 4096)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:
                self._fail(f"read error ({exc.strerror or exc})")
                break
            if not data:  # raw mode with O_NONBLOCK: no data is EAGAIN, so 0 bytes is a hang-up
                self._fail("read error (the device hung up)")
                break
            out.append((data, None))
        return out

    def _flush(self) -> None:
        if self._fd is None or not self._out:
            return
        try:
            n = os.write(self._fd, self._out)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as exc:
            self._fail(f"write error ({exc.strerror or exc})")
            return
        del self._out[:n]

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def open_transport(url: LinkUrl, now: float) -> Transport:
    """The transport of a URL, opened; OSError naming the URL if it cannot be (a startup error)."""
    kinds: dict[str, type[Transport]] = {UDPIN: UdpServer, UDPOUT: UdpClient, TCP: TcpClient, SERIAL: SerialPort}
    t = kinds[url.scheme](url)
    t.open(now)
    return t
