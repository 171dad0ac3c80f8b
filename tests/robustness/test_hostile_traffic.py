"""Fuzzed bytes and valid-but-hostile MAVLink on both ports of a live lockstep run: the
simulator's HIL port (from a third address, and from a rogue autopilot that is the peer) and the
autopilot's GCS endpoint. No crash, warnings rate-limited, and where the protocol says the traffic
must not change anything, the logged state equals the clean run's."""

from __future__ import annotations

import math
import os

os.environ["MAVLINK20"] = "1"

import socket

import numpy as np
import pytest
from pymavlink.dialects.v10 import common as mavlink1
from pymavlink.dialects.v20 import common as mavlink2

from sitl import clock
from sitl.sim.hil import codec

from .conftest import (RUN_S, RUN_SEED, ap_argv, free_udp_port, result_meta, sim_argv, states, topic_data)

pytestmark = [pytest.mark.udp, pytest.mark.slow]

HOSTILE_CONTROLS = ([math.nan] * 5, [math.inf, -math.inf, math.inf, -math.inf, math.nan], [1e30, -1e30, 1e30, -1e30, 1e30])


# the occurrences printed: the first five, then a 1-2-5 series (docs/robustness.md)
REPORTED = (1, 2, 3, 4, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10_000, 20_000, 50_000)


def reported_of(n: int) -> int:
    """How many warning lines n occurrences of one kind give."""
    return sum(1 for k in REPORTED if k <= n)


def mav2(sysid: int, compid: int) -> mavlink2.MAVLink:
    m = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    return m


def hil_barrage(rng: np.random.Generator, n_steps: int) -> list[bytes]:
    """Everything a hostile third party might send to the simulator's HIL port."""
    out: list[bytes] = []
    out += [rng.bytes(int(rng.integers(1, 300))) for _ in range(50)]                     # random bytes
    for ids in ((1, 1), (42, 7), (255, 190), (1, 51)):                                  # right, wrong, GCS, its own
        m = mav2(*ids)
        for k in range(0, n_steps + 5):
            for ctl in HOSTILE_CONTROLS:
                out.append(m.hil_actuator_controls_encode(k * 100_000, ctl + [0.0] * 11, 129, 1).pack(m))
        out.append(m.heartbeat_encode(6, 8, 0, 0, 4).pack(m))
    good = mav2(1, 1).hil_actuator_controls_encode(500_000, [1.0] * 16, 129, 1).pack(mav2(1, 1))
    out += [good[:int(rng.integers(1, len(good) - 1))] for _ in range(50)]               # truncated
    out += [good[:-1] + bytes([good[-1] ^ 0xFF]) for _ in range(20)]                      # bad CRC
    m1 = mavlink1.MAVLink(None, srcSystem=255, srcComponent=190)
    out += [m1.heartbeat_encode(6, 8, 0, 0, 4).pack(m1) for _ in range(20)]             # MAVLink 1
    flood = mav2(1, 1).hil_actuator_controls_encode(1_000_000, [math.nan] * 16, 129, 1).pack(mav2(1, 1))
    out += [flood] * 10_000                                                               # a burst
    return out


def send_all(port: int, datagrams: list[bytes]) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for d in datagrams:
            s.sendto(d, ("127.0.0.1", port))


def progressed(at_least_s: float):
    return lambda line: line.startswith("progress ") and float(line.split()[1]) >= at_least_s


def test_hostile_traffic_on_the_hil_port_from_a_third_address_does_not_steer_the_vehicle(procs, tmp_path, clean_run):
    port = free_udp_port()
    log = tmp_path / "hostile_hil.mcap"
    sim = procs.start("sim", sim_argv(port, log, duration_s=RUN_S, seed=RUN_SEED, extra=["--progress"]))
    ap = procs.start("autopilot", ap_argv(port))
    sim.wait_line(progressed(0.1), 60.0)                       # the autopilot is the peer
    barrage = hil_barrage(np.random.default_rng(3), round(RUN_S / 0.1))
    send_all(port, barrage)
    rc = sim.wait(120.0)
    ap.stop()
    assert rc == 0, sim.err[-5:]
    assert "Traceback" not in "\n".join(sim.err)
    assert states(log) == states(clean_run)
    meta = result_meta(log)
    assert meta["status"] == "duration_reached"
    assert int(meta["link_nan_controls"]) == 0 and int(meta["link_clipped_controls"]) == 0
    # throttled by count: a few warning lines for thousands of hostile datagrams, however many
    # of them the kernel dropped
    foreign = [e for e in sim.err if e.startswith("auv-sitl: ignored datagram from")]
    assert 5 <= len(foreign) <= reported_of(len(barrage)), foreign
    # the resend and stale-reply warnings a loaded machine adds (wall-clock timing) are not counted
    timing = ("progress ", "auv-sitl: resent step", "auv-sitl: ignored stale reply")
    assert len([e for e in sim.err if not e.startswith(timing)]) <= 25, sim.err[:25]


def rogue_autopilot(port: int, n_steps: int, deadline_s: float) -> list[int]:
    """A peer that answers every step datagram (resends too: the resend timeout follows the round
    trip, so a slow machine may resend in vain) with NaN / ±inf / ±1e30 controls; returns the
    steps seen, each once."""
    m = mav2(1, 1)
    rx = codec.make_mav(1, 1)
    seen: list[int] = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.settimeout(0.05)
        deadline = clock.Deadline(deadline_s)
        while not deadline.expired() and len(set(seen)) < n_steps:
            if not seen:
                s.sendto(m.heartbeat_encode(12, 0, 0, 0, 4).pack(m), ("127.0.0.1", port))
            try:
                data = s.recv(65535)
            except socket.timeout:
                continue
            frame, _ = codec.decode_step(data, rx)
            if frame is None:
                continue
            k = frame.time_usec // 100_000
            if k not in seen:
                seen.append(k)
            ctl = HOSTILE_CONTROLS[k % 3] + [0.0] * 11
            s.sendto(m.hil_actuator_controls_encode(frame.time_usec, ctl, 129, 1).pack(m), ("127.0.0.1", port))
    return seen


def test_nan_inf_and_huge_controls_from_the_peer_are_zeroed_or_clipped_with_rate_limited_warnings(procs, tmp_path):
    port = free_udp_port()
    log = tmp_path / "rogue.mcap"
    n = 150
    sim = procs.start("sim", sim_argv(port, log, duration_s=n * 0.1, extra=["--reply-timeout", "0.2"]))
    seen = rogue_autopilot(port, n, 60.0)
    rc = sim.wait(30.0)
    assert rc == 0 and len(seen) == n, sim.err[-5:]
    meta = result_meta(log)
    assert int(meta["link_nan_controls"]) == n // 3 * 2      # two of the three patterns hold NaN
    assert int(meta["link_clipped_controls"]) == n // 3
    fin_max = math.radians(15.0)   # sitl/plant/vehicles/etv.toml
    for a in topic_data(log, "/sim/actuators"):
        rpm, *fins = a["applied"].values()
        assert abs(rpm) <= 2200.0 + 1e-9 and all(abs(f) <= fin_max + 1e-12 for f in fins)
    for s in states(log):
        assert all(math.isfinite(v) for v in s["pos_ned_m"].values())
    events = [e["message"] for e in topic_data(log, "/log")]
    nan_warnings = [e for e in events if e.startswith("NaN in HIL controls")]
    clip_warnings = [e for e in events if e.startswith("HIL controls outside")]
    n_nan, n_clip = n // 3 * 2, n // 3
    assert len(nan_warnings) == reported_of(n_nan)
    assert len(clip_warnings) == reported_of(n_clip)


# ---------------------------------------------------------------------------------------------
# the autopilot's GCS endpoint


def gcs_barrage(rng: np.random.Generator) -> list[bytes]:
    """Fuzz and hostile-but-valid GCS traffic; none of it may change the flight (docs/ground_control.md)."""
    g = mav2(255, 190)
    out: list[bytes] = [rng.bytes(int(rng.integers(1, 300))) for _ in range(50)]
    good = g.param_set_encode(1, 1, b"DEPTH_KP", 5.0, 9).pack(g)
    out += [good[:int(rng.integers(1, len(good) - 1))] for _ in range(30)]
    out += [good[:-1] + bytes([good[-1] ^ 0x55])] * 20                                    # bad CRC
    m1 = mavlink1.MAVLink(None, srcSystem=255, srcComponent=190)
    # MAVLink 1 is legal on the GCS link (MAVProxy starts in v1), so only refused v1 requests here
    out.append(m1.param_set_encode(1, 1, b"DEPTH_KP", math.nan, 9).pack(m1))
    out.append(m1.heartbeat_encode(6, 8, 0, 0, 4).pack(m1))
    for value in (math.nan, math.inf, -math.inf, 1e30, -1e30):                           # refused values
        for name in (b"DEPTH_KP", b"HDG_KP", b"CRUISE_RPM", b"LINK_TIMEOUT_S"):
            out.append(g.param_set_encode(1, 1, name, value, 9).pack(g))
    out.append(g.param_set_encode(1, 1, b"NO_SUCH_PARAM", 1.0, 9).pack(g))
    # valid commands addressed to another system / component: must be ignored
    out.append(g.command_long_encode(2, 1, 400, 0, 0, 21196, 0, 0, 0, 0, 0).pack(g))      # force disarm, sys 2
    out.append(g.command_long_encode(1, 99, 400, 0, 0, 21196, 0, 0, 0, 0, 0).pack(g))     # comp 99
    out.append(g.param_set_encode(2, 1, b"DEPTH_KP", 0.0, 9).pack(g))
    out.append(g.mission_clear_all_encode(1, 42).pack(g))
    # NaN parameters in commands that need them: refused, not acted on
    nan = math.nan
    out.append(g.command_long_encode(1, 1, 400, 0, nan, nan, nan, nan, nan, nan, nan).pack(g))  # arm/disarm NaN
    out.append(g.command_long_encode(1, 1, 176, 0, nan, nan, nan, nan, nan, nan, nan).pack(g))  # set mode NaN
    out.append(g.command_long_encode(1, 1, 224, 0, nan, nan, nan, nan, nan, nan, nan).pack(g))  # set current NaN
    # (MISSION_START with NaN parameters is valid: "NaN = default", it restarts the mission)
    out.append(g.command_long_encode(1, 1, 31337, 0, nan, nan, nan, nan, nan, nan, nan).pack(g))
    out.append(g.mission_count_encode(1, 1, 65535, 0).pack(g))                         # then silence
    hb = g.heartbeat_encode(6, 8, 0, 0, 4).pack(g)
    out += [hb] * 10_000                                                                  # a burst
    return out


def parse_all(data_list: list[bytes]) -> list:
    m = mavlink2.MAVLink(None)
    m.robust_parsing = True
    return [x for d in data_list for x in (m.parse_buffer(d) or []) if x.get_type() != "BAD_DATA"]


def test_hostile_gcs_traffic_leaves_the_flight_unchanged(procs, tmp_path, clean_run):
    hil, gcs_port = free_udp_port(), free_udp_port()
    log = tmp_path / "hostile_gcs.mcap"
    sim = procs.start("sim", sim_argv(hil, log, duration_s=RUN_S, seed=RUN_SEED, extra=["--progress"]))
    ap = procs.start("autopilot", ap_argv(hil, gcs=[f"udpin:127.0.0.1:{gcs_port}"]))
    sim.wait_line(progressed(0.1), 60.0)
    received: list[bytes] = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for d in gcs_barrage(np.random.default_rng(5)):
            s.sendto(d, ("127.0.0.1", gcs_port))
        s.settimeout(0.5)
        # until the run is over and the telemetry streams (paced on wall time, so a fast run can
        # end before a 5 Hz stream comes round) have been seen
        telemetry, seen = {"ATTITUDE", "GLOBAL_POSITION_INT"}, set()
        deadline = clock.Deadline(30.0)
        while not deadline.expired() and (sim.p.poll() is None or not telemetry <= seen):
            try:
                received.append(s.recv(65535))
            except socket.timeout:
                continue
            seen |= {m.get_type() for m in parse_all(received[-1:])}
    rc = sim.wait(60.0)
    assert ap.p.poll() is None, ap.err[-5:]                   # the autopilot is still up
    ap.stop()
    assert rc == 0, sim.err[-5:]
    err = "\n".join(ap.err)
    assert "Traceback" not in err
    assert states(log) == states(clean_run), ap.err                # nothing hostile took effect

    msgs = parse_all(received)
    kinds = [m.get_type() for m in msgs]
    assert {"ATTITUDE", "GLOBAL_POSITION_INT"} <= set(kinds)    # telemetry kept flowing
    values = [m for m in msgs if m.get_type() == "PARAM_VALUE"]
    refused = {m.param_id: m.param_value for m in values}
    assert refused["DEPTH_KP"] != 5.0 and math.isfinite(refused["DEPTH_KP"])  # unchanged values come back
    assert all(math.isfinite(m.param_value) for m in values)
    acks = {m.command: m.result for m in msgs if m.get_type() == "COMMAND_ACK"}
    assert acks.get(31337) == mavlink2.MAV_RESULT_UNSUPPORTED
    for cmd in (400, 176, 224):                                # NaN arm/disarm, mode, current item
        assert acks.get(cmd) == mavlink2.MAV_RESULT_DENIED, (cmd, acks)
    assert 2 not in [m.target_system for m in msgs if m.get_type() == "COMMAND_ACK"]
    # MISSION_COUNT 65535 then silence: refused at once, or re-requested a bounded number of times
    # and cancelled; either way the event mission flew on (the state check above)
    mission_acks = [m.type for m in msgs if m.get_type() == "MISSION_ACK"]
    requests = [m for m in msgs if m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST")]
    assert (mission_acks and mission_acks[0] != mavlink2.MAV_MISSION_ACCEPTED) or 1 <= len(requests) <= 9, \
        (mission_acks, len(requests))
    assert mavlink2.MAV_MISSION_ACCEPTED not in mission_acks
    # warnings about the junk are rate-limited on stderr
    assert sum("ignored" in line or "bad" in line.lower() for line in ap.err) <= 30, ap.err[:30]


def test_the_hil_transport_keeps_its_first_peer_and_drops_other_addresses_with_rate_limited_warnings():
    from sitl.sim.hil.transport import UdpTransport

    warnings: list[str] = []
    with UdpTransport("127.0.0.1", 0, warn=warnings.append) as t, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as peer, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as rogue:
        peer.sendto(b"hello", t.address)
        dg = t.recv(5.0)
        assert dg is not None and dg.data == b"hello"
        t.set_peer(dg.source)
        rogue.sendto(b"x", t.address)
        assert t.recv(5.0) is None                      # dropped, not returned
        t.set_peer(rogue.getsockname())                 # a later valid datagram cannot move the peer
        assert t.peer == dg.source
        for _ in range(249):
            rogue.sendto(b"x", t.address)
        peer.sendto(b"step", t.address)
        got = None
        deadline = clock.Deadline(5.0)
        while got is None and not deadline.expired():
            got = t.recv(0.5)
        assert got is not None and got.data == b"step"
        assert t.foreign == 250
        assert len(warnings) == reported_of(250) == 10 and warnings[-1].endswith("(×200)")
