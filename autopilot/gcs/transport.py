"""UDP sockets for the GCS link: endpoint parsing, several endpoints, peer tracking.

Endpoints come parsed by the contract (`auvlink.endpoints`). `udpout:HOST:PORT` — send to a
fixed address (a GCS listening there) from one shared local socket, and answer it when it talks
back. `udpin:HOST:PORT` — listen on that address and answer whoever sends to it. Peers learned from incoming traffic are dropped quietly after `peer_timeout_s` of
silence; fixed udpout targets are never dropped. Every call is non-blocking.
"""

from __future__ import annotations

import errno
import ipaddress
import logging
import socket
from collections import deque
from dataclasses import dataclass
from typing import Hashable, Iterable, Sequence

from auvlink.endpoints import Direction, Endpoint, EndpointError

log = logging.getLogger(__name__)

PeerKey = tuple[int, tuple[str, int]]    # (socket index, (host, port))

# Bounded work per poll (docs/robustness.md "Floods"). Reading a datagram is cheap, parsing one
# is not: a poll reads at most MAX_READS_PER_POLL datagrams (so the kernel's queue drains and a
# ground station's requests are not lost behind a flood), lets each source address have
# SOURCE_RATE_HZ of them parsed (a token bucket of SOURCE_BURST), queues those (at most BACKLOG)
# and hands over at most MAX_PARSED_PER_POLL. A flooding source costs its own excess, dropped
# unparsed and counted in `shed`; a ground station at a normal rate is never touched.
MAX_READS_PER_POLL = 256
MAX_PARSED_PER_POLL = 32
SOURCE_RATE_HZ = 200.0
SOURCE_BURST = 400.0
BACKLOG = 512
MAX_SOURCES = 1024                 # buckets kept; beyond, new sources share one
_IDLE_SOURCE_S = 10.0
_RECV_SIZE = 65535


def _is_loopback(host: str) -> bool:
    return ipaddress.IPv4Address(host).is_loopback


@dataclass
class _Peer:
    sock_index: int
    addr: tuple[str, int]
    last_seen_s: float
    fixed: bool


class UdpTransport:
    """Non-blocking UDP for several endpoints. Peers are keys `(socket index, (host, port))`."""

    def __init__(self, endpoints: Sequence[Endpoint], peer_timeout_s: float = 10.0) -> None:
        if peer_timeout_s <= 0:
            raise ValueError(f"peer_timeout_s must be > 0, got {peer_timeout_s}")
        self._peer_timeout_s = peer_timeout_s
        self._socks: list[socket.socket] = []
        self._peers: dict[Hashable, _Peer] = {}
        self._send_errors = 0
        self.shed = 0                      # datagrams dropped unparsed: beyond their source's rate
        self._buckets: dict[PeerKey, list[float]] = {}          # source → [tokens, last refill s]
        self._backlog: deque[tuple[PeerKey, bytes]] = deque()
        self._read_bound_hit = False
        try:
            outs = [e for e in endpoints if e.direction is Direction.SEND]
            if outs:
                bind_host = "127.0.0.1" if all(_is_loopback(e.host) for e in outs) else "0.0.0.0"
                idx = self._open((bind_host, 0))
                for e in outs:
                    self._peers[(idx, (e.host, e.port))] = _Peer(idx, (e.host, e.port), 0.0, True)
            for e in endpoints:
                if e.direction is Direction.LISTEN:
                    self._open((e.host, e.port), name=str(e))
        except BaseException:
            self.close()
            raise

    def _open(self, addr: tuple[str, int], name: str = "") -> int:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.setblocking(False)
            sock.bind(addr)
        except OSError as exc:
            sock.close()
            raise EndpointError(f"GCS endpoint {name or addr}: cannot bind {addr[0]}:{addr[1]}: {exc.strerror}") from None
        self._socks.append(sock)
        return len(self._socks) - 1

    @property
    def sockets(self) -> list[socket.socket]:
        """For select(): the link has work when any of these is readable."""
        return list(self._socks)

    def local_address(self, sock_index: int = 0) -> tuple[str, int]:
        return self._socks[sock_index].getsockname()

    def peers(self) -> list[Hashable]:
        return list(self._peers)

    def receive(self, now_wall_s: float = 0.0) -> list[tuple[PeerKey, bytes]]:
        """Pending datagrams as (peer key, bytes), within the per-poll bounds above (a source
        beyond its rate at `now_wall_s` has its datagrams dropped and counted in `shed`)."""
        reads = 0
        for idx, sock in enumerate(self._socks):
            while reads < MAX_READS_PER_POLL:
                try:
                    data, addr = sock.recvfrom(_RECV_SIZE)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    reads += 1
                    continue        # ICMP port-unreachable from a GCS that is not running
                reads += 1
                key = (idx, addr[:2])
                if len(self._backlog) < BACKLOG and self._take_token(key, now_wall_s):
                    self._backlog.append((key, data))
                else:
                    self.shed += 1
        self._read_bound_hit = reads >= MAX_READS_PER_POLL
        n = min(MAX_PARSED_PER_POLL, len(self._backlog))
        return [self._backlog.popleft() for _ in range(n)]

    @property
    def backlog(self) -> int:
        """Datagrams read and accepted but not handed over yet (the next poll takes them)."""
        return len(self._backlog)

    @property
    def unread(self) -> bool:
        """The last receive stopped at MAX_READS_PER_POLL: more may wait in the kernel (a flood)."""
        return self._read_bound_hit

    def _take_token(self, key: PeerKey, now_wall_s: float) -> bool:
        """One token of `key`'s bucket (refilled at SOURCE_RATE_HZ up to SOURCE_BURST)."""
        bucket = self._buckets.get(key)
        if bucket is None:
            if len(self._buckets) >= MAX_SOURCES:
                self._forget_idle_sources(now_wall_s)
            if len(self._buckets) >= MAX_SOURCES:
                key = (-1, ("", 0))                          # the shared bucket of the rest
                bucket = self._buckets.setdefault(key, [SOURCE_BURST, now_wall_s])
            else:
                bucket = self._buckets[key] = [SOURCE_BURST, now_wall_s]
        tokens = min(SOURCE_BURST, bucket[0] + (now_wall_s - bucket[1]) * SOURCE_RATE_HZ)
        bucket[1] = now_wall_s
        if tokens < 1.0:
            bucket[0] = tokens
            return False
        bucket[0] = tokens - 1.0
        return True

    def _forget_idle_sources(self, now_wall_s: float) -> None:
        for key in [k for k, b in self._buckets.items() if now_wall_s - b[1] > _IDLE_SOURCE_S]:
            del self._buckets[key]

    def touch(self, peer: PeerKey, now_wall_s: float) -> None:
        """Record a valid message from `peer` (adds it when new)."""
        p = self._peers.get(peer)
        if p is None:
            idx, addr = peer
            self._peers[peer] = _Peer(idx, addr, now_wall_s, False)
            log.info("GCS peer %s:%d joined", addr[0], addr[1])
        else:
            p.last_seen_s = now_wall_s

    def expire(self, now_wall_s: float) -> None:
        """Drop learned peers silent for longer than the timeout."""
        for key in [k for k, p in self._peers.items()
                    if not p.fixed and now_wall_s - p.last_seen_s > self._peer_timeout_s]:
            log.info("GCS peer %s:%d gone", *self._peers[key].addr)
            del self._peers[key]

    def send(self, data: bytes, peer: Hashable | None = None) -> None:
        """Send to one peer, or to every peer when `peer` is None. Never raises on network errors."""
        targets: Iterable[_Peer]
        if peer is None:
            targets = self._peers.values()
        else:
            p = self._peers.get(peer)
            targets = (p,) if p is not None else ()
        for p in targets:
            try:
                self._socks[p.sock_index].sendto(data, p.addr)
            except OSError as exc:
                if exc.errno not in (errno.ECONNREFUSED, errno.EAGAIN):
                    self._send_errors += 1
                    if self._send_errors in (1, 10, 100) or self._send_errors % 1000 == 0:
                        log.warning("GCS send to %s:%d failed: %s (%d errors)", p.addr[0], p.addr[1],
                                    exc.strerror, self._send_errors)

    def close(self) -> None:
        for sock in self._socks:
            sock.close()
        self._socks = []
