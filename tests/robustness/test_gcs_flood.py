"""A flood on the autopilot's ground-control port during an `auv-sitl run`, lockstep and ×20
(docs/robustness.md "Floods"): it is shed, a legitimate ground station's parameter requests are
all answered (as a ground station asks: one at a time, again after a second without an answer),
and in lockstep the flight and the verdict are exactly the clean run's."""

from __future__ import annotations

import threading
from collections.abc import Callable

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from sitl import clock

from .conftest import SHORT_DIVE, free_udp_port, states

pytestmark = [pytest.mark.udp, pytest.mark.slow]

PARAMS = ("DEPTH_KP", "DEPTH_KI", "DEPTH_KD", "HDG_KP", "HDG_KI", "HDG_KD", "CRUISE_RPM", "LINK_TIMEOUT_S",
          "MAX_RPM", "FIN_MAX_DEG", "WP_RADIUS_M", "CTRL_RATE_HZ")
FLOOD_DATAGRAMS = 100_000
FLOOD_BURST = 200             # datagrams every 10 ms: 20 000 a second, 100 times a ground station's rate
LOCKSTEP_DURATION_S = 1200.0  # the lockstep runs' length: 12,000 steps, so the run outlives several rounds
                              # of requests however fast the loop is (240 s ended within the first round)


def flood(port: int, stop: threading.Event) -> int:
    """HEARTBEATs and PARAM_REQUEST_LISTs from one hostile socket, FLOOD_BURST every 10 ms of wall
    time (a flood the autopilot must shed, not a sender that takes the machine's cores from both
    processes) until FLOOD_DATAGRAMS or `stop`; returns the count sent."""
    import socket

    m = mavlink2.MAVLink(None, srcSystem=77, srcComponent=190)
    junk = [m.heartbeat_encode(6, 8, 0, 0, 4).pack(m), m.param_request_list_encode(1, 1).pack(m)]
    sent = 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        while sent < FLOOD_DATAGRAMS and not stop.wait(0.01):
            for _ in range(FLOOD_BURST):
                s.sendto(junk[sent & 1], ("127.0.0.1", port))
                sent += 1
    return sent


def ask_parameters(port: int, names: tuple[str, ...], deadline_s: float,
                   running: Callable[[], bool] = lambda: True) -> dict[str, float]:
    """A legitimate GCS (system 255): PARAM_REQUEST_READ for each name, resent after 1 s without an
    answer, until each is answered, the deadline, or `running()` is false (the run has ended)."""
    import socket

    m = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True
    answered: dict[str, float] = {}
    deadline = clock.Deadline(deadline_s)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for name in names:
            while name not in answered and not deadline.expired() and running():
                s.sendto(m.param_request_read_encode(1, 1, name.encode(), -1).pack(m), ("127.0.0.1", port))
                retry = clock.Deadline(1.0)
                while name not in answered and not retry.expired():
                    s.settimeout(max(0.01, retry.remaining_s()))
                    try:
                        data = s.recv(65535)
                    except TimeoutError:
                        break
                    for msg in parser.parse_buffer(data) or []:
                        if msg.get_type() == "PARAM_VALUE":
                            answered[msg.param_id] = msg.param_value
    return answered


@pytest.fixture(scope="module")
def clean_lockstep(tmp_path_factory):
    from sitl.harness.launcher import run_mission

    log = tmp_path_factory.mktemp("clean") / "clean.mcap"
    out = run_mission(SHORT_DIVE, log=log, gcs=("none",), duration_s=LOCKSTEP_DURATION_S)
    assert out.passed, out.summary()
    return log


@pytest.mark.parametrize("speed", [None, 20.0])
def test_a_gcs_flood_changes_nothing_and_a_real_gcs_is_answered(tmp_path, capfd, clean_lockstep, speed):
    from sitl.harness.launcher import run_mission

    gcs_port = free_udp_port()
    outcome = []
    log = tmp_path / "flood.mcap"
    duration = {"duration_s": LOCKSTEP_DURATION_S} if speed is None else {}
    run = threading.Thread(target=lambda: outcome.append(run_mission(
        SHORT_DIVE, speed=speed, log=log, gcs=(f"udpin:127.0.0.1:{gcs_port}",), verbose=True, **duration)))
    run.start()
    stop = threading.Event()
    sent = []
    flooder = threading.Thread(target=lambda: sent.append(flood(gcs_port, stop)))
    try:
        # the autopilot answers once it is up; once the simulation runs, the flood starts and the
        # GCS asks under it, every parameter, again and again while the flood lasts
        assert "CRUISE_RPM" in ask_parameters(gcs_port, ("CRUISE_RPM",), 60.0)
        assert stepping(gcs_port, 60.0)
        flooder.start()
        rounds = []
        while flooder.is_alive() and run.is_alive():
            answered = ask_parameters(gcs_port, PARAMS, 60.0, run.is_alive)
            if run.is_alive():                       # a round the run outlived (then the autopilot stops)
                rounds.append(answered)
        stop.set()
        flooder.join()
    finally:
        stop.set()
        if flooder.is_alive():
            flooder.join()
        run.join(timeout=300)
    assert sent and sent[0] >= 10 * FLOOD_BURST
    assert rounds
    for answered in rounds:
        assert set(answered) == set(PARAMS), sorted(set(PARAMS) - set(answered))
    assert "beyond their sources' rate" in capfd.readouterr().err      # the flood was shed, and said so
    out = outcome[0]
    if speed is None:
        # lockstep: the flight is exactly the clean one, and so is the verdict
        assert out.passed, out.summary()
        assert states(log) == states(clean_lockstep)
    else:
        # real time ×20: the run ends with a result; whether every step got a fresh answer depends
        # on how this machine schedules both processes, flood or not (not asserted)
        assert out.status in ("completed", "autopilot_lost"), out.summary()


def stepping(port: int, deadline_s: float) -> bool:
    """True once the GCS hears an ATTITUDE from a running simulation (time_boot_ms > 0)."""
    import socket

    m = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True
    deadline = clock.Deadline(deadline_s)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(m.heartbeat_encode(6, 8, 0, 0, 4).pack(m), ("127.0.0.1", port))   # a peer now
        while not deadline.expired():
            s.settimeout(max(0.01, deadline.remaining_s()))
            try:
                data = s.recv(65535)
            except TimeoutError:
                return False
            if any(msg.get_type() == "ATTITUDE" and msg.time_boot_ms > 0 for msg in parser.parse_buffer(data) or []):
                return True
    return False

