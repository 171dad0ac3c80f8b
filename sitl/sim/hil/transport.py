"""The HIL UDP socket: the only module on the simulator side that opens a socket.

Whole datagrams only: one `send` is one step's frames; one `recv` returns one datagram.
"""

from __future__ import annotations

import select
import socket
import sys
from dataclasses import dataclass
from typing import Callable

from auvlink.endpoints import EndpointError, set_receive_timeout
from auvlink.ids import HIL_PORT, LOOPBACK
from sitl.sim.throttle import with_count, worth_reporting

MAX_DATAGRAM = 65535

Address = tuple[str, int]


@dataclass
class Datagram:
    data: bytes
    source: Address


class UdpTransport:
    """A bound UDP socket that answers its peer: the first address it is told about. Once the
    peer is known, datagrams from any other address are dropped here (counted in `foreign`, with
    a rate-limited warning), so a third party can neither steer the run nor hijack the link."""

    def __init__(self, host: str = LOOPBACK, port: int = HIL_PORT, *,
                 warn: Callable[[str], None] | None = None) -> None:
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind((host, port))
        except OSError as exc:
            self._sock.close()
            raise EndpointError(f"cannot bind HIL socket udp:{host}:{port}: {exc.strerror or exc}") from None
        self.peer: Address | None = None
        self.foreign = 0
        self._warn = warn if warn is not None else (lambda text: print(f"auv-sitl: {text}", file=sys.stderr))
        self._timeout = 0.0   # SO_RCVTIMEO, s (0: not set, the socket blocks)
        self._poll = select.poll()
        self._poll.register(self._sock, select.POLLIN)

    @property
    def address(self) -> Address:
        """The bound (host, port); the port is the real one when 0 was asked for."""
        host, port = self._sock.getsockname()[:2]
        return host, port

    def set_peer(self, addr: Address) -> None:
        """Remember `addr` (the source of the first valid datagram) as the reply address."""
        if self.peer is None:
            self.peer = addr

    def send(self, data: bytes) -> bool:
        """Send one datagram to the peer; False when no peer is known or the send failed."""
        if self.peer is None:
            return False
        try:
            self._sock.sendto(data, self.peer)
        except OSError:
            return False
        return True

    def has_datagram(self) -> bool:
        """True when a datagram is waiting to be received (one ``poll`` system call that does not
        wait): the simulator writes its log while this is false (`RunLog.write_until`)."""
        return bool(self._poll.poll(0))

    def recv(self, timeout_s: float) -> Datagram | None:
        """One datagram, or None after `timeout_s` wall seconds (≤ 0 = poll) or for a datagram
        from an address other than the peer. The socket stays blocking with the timeout as
        ``SO_RCVTIMEO``, set only when it changes, so a wait is one system call (a Python socket
        timeout costs a mode switch and a ``poll`` before each receive)."""
        try:
            if timeout_s <= 0.0:
                data, source = self._sock.recvfrom(MAX_DATAGRAM, socket.MSG_DONTWAIT)
            else:
                if timeout_s != self._timeout:
                    set_receive_timeout(self._sock, timeout_s)
                    self._timeout = timeout_s
                data, source = self._sock.recvfrom(MAX_DATAGRAM)
        except (BlockingIOError, InterruptedError):
            return None
        except OSError:
            # e.g. ICMP port-unreachable reported on some platforms: not a datagram
            return None
        src = (source[0], source[1])
        if self.peer is not None and src != self.peer:
            self.foreign += 1
            if worth_reporting(self.foreign):
                self._warn(with_count(f"ignored datagram from {src[0]}:{src[1]}: "
                                      f"the HIL peer is {self.peer[0]}:{self.peer[1]}", self.foreign))
            return None
        return Datagram(bytes(data), src)

    def close(self) -> None:
        if self._sock.fileno() >= 0:
            self._poll.unregister(self._sock)
        self._sock.close()

    def __enter__(self) -> "UdpTransport":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
