"""Bounded GCS work per poll (autopilot/gcs/transport.py, docs/robustness.md "Floods"): a flooding
source has its excess dropped unparsed, another source's datagrams all get through, and no poll
hands over more than its bound."""

from __future__ import annotations

import socket

import pytest

from auvlink.endpoints import parse_endpoint
from autopilot.gcs import transport as tr

pytestmark = pytest.mark.udp


def drain(t: tr.UdpTransport, now_s: float) -> list:
    out, polls = [], 0
    while True:
        got = t.receive(now_s)
        assert len(got) <= tr.MAX_PARSED_PER_POLL
        polls += 1
        out += got
        if not got and not t.backlog:
            return out


def test_a_flooding_source_is_shed_beyond_its_burst_and_a_quiet_one_is_served():
    t = tr.UdpTransport([parse_endpoint("udpin:127.0.0.1:0")])
    port = t.local_address()[1]
    flood, quiet = socket.socket(socket.AF_INET, socket.SOCK_DGRAM), socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        got = []
        for round_ in range(4):                      # 4 × 150 from the flood, 1 from the quiet source
            for i in range(150):
                flood.sendto(b"flood %d" % i, ("127.0.0.1", port))
            quiet.sendto(b"quiet %d" % round_, ("127.0.0.1", port))
            got += drain(t, now_s=0.0)                 # no time passes: no refill
        from_quiet = [d for (_, addr), d in got if addr[1] == quiet.getsockname()[1]]
        from_flood = [d for (_, addr), d in got if addr[1] == flood.getsockname()[1]]
        assert from_quiet == [b"quiet 0", b"quiet 1", b"quiet 2", b"quiet 3"]
        assert len(from_flood) == int(tr.SOURCE_BURST)
        assert t.shed == 600 - int(tr.SOURCE_BURST)
        # a second later the flood has SOURCE_RATE_HZ tokens again
        for i in range(300):
            flood.sendto(b"again", ("127.0.0.1", port))
        assert len(drain(t, now_s=1.0)) == int(tr.SOURCE_RATE_HZ)
    finally:
        flood.close()
        quiet.close()
        t.close()


def test_a_poll_reads_a_bounded_number_of_datagrams():
    t = tr.UdpTransport([parse_endpoint("udpin:127.0.0.1:0")])
    port = t.local_address()[1]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for i in range(tr.MAX_READS_PER_POLL + 8):   # (about what the kernel's default buffer holds)
            s.sendto(b"x", ("127.0.0.1", port))
        first = t.receive(0.0)
        assert len(first) == tr.MAX_PARSED_PER_POLL
        assert t.backlog == tr.MAX_READS_PER_POLL - tr.MAX_PARSED_PER_POLL   # the rest stays in the kernel
        assert t.unread                              # the poll stopped at its read bound
        rest = len(drain(t, 0.0))                    # the backlog, then what the kernel kept
        assert not t.unread
        assert tr.MAX_READS_PER_POLL - tr.MAX_PARSED_PER_POLL <= rest <= tr.MAX_READS_PER_POLL + 8 - tr.MAX_PARSED_PER_POLL
    t.close()


def test_a_link_whose_poll_stopped_at_its_read_bound_is_due_at_once():
    """The autopilot's loop polls a GCS link only at its deadline (autopilot/app.py): a flood keeps
    the link due, even when all of it is shed (nothing kept for the next poll), so the kernel's
    queue keeps draining (docs/robustness.md "Floods")."""
    from autopilot.app import Vehicle
    from autopilot.gcs import GcsLink

    link = GcsLink(Vehicle(log=lambda line: None), ["udpin:127.0.0.1:0"])
    port = link.local_address()[1]

    def flood_and_poll(s: socket.socket) -> None:
        for _ in range(tr.MAX_READS_PER_POLL + 8):
            s.sendto(b"junk", ("127.0.0.1", port))
        link.poll(0.0)

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for _ in range(2):                           # the source's burst used up (no time passes)
            flood_and_poll(s)
            while link.next_deadline_s() == float("-inf"):
                link.poll(0.0)
        assert link.next_deadline_s() > 0.0          # idle: its telemetry and event cadence
        shed = link.shed
        flood_and_poll(s)
        assert link.shed - shed == tr.MAX_READS_PER_POLL   # all of this poll's reads shed: no backlog
        assert link.next_deadline_s() == float("-inf")     # but more waits in the kernel
        link.poll(0.0)
        assert link.next_deadline_s() > 0.0          # drained: due again at its cadence
    link.close()
