"""UDP endpoints: the one parser for every address flag of both processes (docs/hil.md,
docs/ground_control.md).

Accepted forms (mavutil's, plus the bare ``HOST:PORT`` the HIL flags have always taken):

    udp:HOST:PORT      the end's own direction (the simulator's --hil listens, the autopilot's sends)
    udpin:HOST:PORT    listen on HOST:PORT (answer whoever sends)
    udpout:HOST:PORT   send to HOST:PORT
    HOST:PORT          as udp:
    udpin:PORT         (or udpout:PORT) on the loopback address

HOST is an IPv4 address or a host name (``localhost``, ``host.docker.internal``), resolved once,
here, to an IPv4 address; a name that does not resolve is a one-line error naming the endpoint.
Port 0 means "any free port" and is accepted only where the end listens (the OS picks one; the
program reports it); an end that sends needs a real port, 1..65535.
"""

from __future__ import annotations

import enum
import ipaddress
import socket
import struct
from dataclasses import dataclass

from auvlink.errors import ContractError
from auvlink.ids import LOOPBACK


class EndpointError(ContractError, ValueError):
    """A bad endpoint string, or a host name that does not resolve; one line naming it. (A
    ValueError too, as the address errors it replaces were.)"""


class Direction(enum.Enum):
    """Which way an end of a UDP link works: it listens (binds) or it sends (to a fixed address)."""

    LISTEN = "udpin"
    SEND = "udpout"


@dataclass(frozen=True)
class Endpoint:
    """A parsed endpoint: direction, IPv4 address (resolved) and port."""

    direction: Direction
    host: str          # dotted IPv4, resolved from `name`
    port: int
    name: str = ""     # the host as written

    @property
    def address(self) -> tuple[str, int]:
        """(host, port) for `bind`, `connect` or `sendto`."""
        return self.host, self.port

    def __str__(self) -> str:
        return f"{self.direction.value}:{self.host}:{self.port}"


_KINDS = {"udpin": Direction.LISTEN, "udpout": Direction.SEND}


def _forms(direction: Direction | None) -> str:
    if direction is None:
        return "udpin:HOST:PORT or udpout:HOST:PORT"
    return f"udp:HOST:PORT or {direction.value}:HOST:PORT"


def parse_endpoint(text: str, direction: Direction | None = None, *, flag: str = "endpoint") -> Endpoint:
    """Parse one endpoint for an end that works in `direction` (None: the text must say,
    ``udpin:`` or ``udpout:``, as for the GCS links). Errors name `flag` and the text."""
    where = f"{flag} {text!r}"
    parts = text.strip().split(":")
    if len(parts) == 3 and parts[0] in ("udp", *_KINDS):
        kind, name, port_text = parts
    elif len(parts) == 2 and parts[0] in _KINDS:
        kind, name, port_text = parts[0], LOOPBACK, parts[1]
    elif len(parts) == 2 and parts[0] != "udp" and direction is not None:
        kind, name, port_text = "udp", parts[0], parts[1]      # bare HOST:PORT
    else:
        raise EndpointError(f"{where}: expected {_forms(direction)}")
    if kind == "udp" and direction is None:
        raise EndpointError(f"{where}: expected {_forms(direction)}")
    wanted = direction if kind == "udp" else _KINDS[kind]
    assert wanted is not None
    if direction is not None and wanted is not direction:
        raise EndpointError(f"{where}: this end {'listens' if direction is Direction.LISTEN else 'sends'}; "
                            f"expected {_forms(direction)}")
    try:
        port = int(port_text)
    except ValueError:
        raise EndpointError(f"{where}: port {port_text!r} is not a number") from None
    lowest = 0 if wanted is Direction.LISTEN else 1
    if not lowest <= port <= 65535:
        raise EndpointError(f"{where}: port {port} outside {lowest}..65535")
    if not name:
        raise EndpointError(f"{where}: expected {_forms(direction)}")
    host = resolve_ipv4(name, where)
    if wanted is Direction.SEND and host == "0.0.0.0":
        raise EndpointError(f"{where}: cannot send to 0.0.0.0")
    return Endpoint(wanted, host, port, name)


def resolve_ipv4(name: str, where: str) -> str:
    """`name` as a dotted IPv4 address: literals as they are, host names looked up once."""
    try:
        return str(ipaddress.IPv4Address(name))
    except ValueError:
        pass
    try:
        infos = socket.getaddrinfo(name, None, family=socket.AF_INET, type=socket.SOCK_DGRAM)
    except (socket.gaierror, UnicodeError) as exc:
        reason = getattr(exc, "strerror", None) or exc
        raise EndpointError(f"{where}: cannot resolve host {name!r} to an IPv4 address ({reason})") from None
    return str(infos[0][4][0])


def set_receive_timeout(sock: socket.socket, timeout_s: float) -> None:
    """``SO_RCVTIMEO`` of a blocking socket (> 0 s): a wait for a datagram is then one system
    call, where a Python socket timeout adds a mode switch and a ``poll`` before each receive."""
    usec = max(1, round(timeout_s * 1e6))   # a zero timeval would mean "wait forever"
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, struct.pack("@ll", usec // 1_000_000, usec % 1_000_000))
