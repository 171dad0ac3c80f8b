"""Fixtures: a GcsLink polled in a thread, and real pymavlink clients over loopback."""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

import select
import socket
import threading
import time
from typing import Any, Callable

import pytest
from pymavlink import mavutil

from autopilot.gcs import GcsLink
from .fakes import FakeVehicle


class LinkThread:
    """Polls a GcsLink until stopped, waking on input or every 5 ms (wall clock)."""

    def __init__(self, link: GcsLink) -> None:
        self.link = link
        self._stop = threading.Event()
        self.errors: list[BaseException] = []
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                select.select(self.link.sockets, [], [], 0.005)
                self.link.poll(time.monotonic())
        except BaseException as exc:  # surfaced by the fixture
            self.errors.append(exc)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def recv(conn: Any, kind: str | list[str], cond: Callable[[Any], bool] = lambda m: True,
         timeout_s: float = 2.0) -> Any | None:
    """First message of `kind` satisfying `cond` within the deadline, else None."""
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        msg = conn.recv_match(type=kind, blocking=True, timeout=left)
        if msg is not None and cond(msg):
            return msg
    return None


def collect(conn: Any, kind: str | list[str], duration_s: float) -> list[Any]:
    """Every message of `kind` arriving during `duration_s`."""
    out = []
    deadline = time.monotonic() + duration_s
    while (left := deadline - time.monotonic()) > 0:
        msg = conn.recv_match(type=kind, blocking=True, timeout=left)
        if msg is not None:
            out.append(msg)
    return out


def drain(conn: Any) -> None:
    while conn.recv_match(blocking=False) is not None:
        pass


@pytest.fixture
def vehicle() -> FakeVehicle:
    return FakeVehicle()


@pytest.fixture
def served(vehicle: FakeVehicle):
    """(vehicle, link, client): link listens on an ephemeral loopback port; the client (a
    pymavlink GCS, 255/190) sends to it and has said hello."""
    link = GcsLink(vehicle, ["udpin:127.0.0.1:0"])
    runner = LinkThread(link)
    port = link.local_address(0)[1]
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190,
                                      dialect="ardupilotmega")
    conn.mav.heartbeat_send(6, 8, 0, 0, 0)
    yield vehicle, link, conn
    runner.stop()
    conn.close()
    link.close()
    assert not runner.errors, runner.errors
