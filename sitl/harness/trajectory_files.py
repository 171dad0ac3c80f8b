"""The open loop's files drawn from plain arrays: the trajectory CSV and the Fig. 8 PNG.

They depend on the trajectory alone, not on the MCAP log, so `auv-sitl openloop` writes them in a
child process (`write_in_background`) while it writes the log itself: on a machine with two or
more CPUs the three files overlap instead of following one another (docs/performance.md, "Open
loop"). The child imports only numpy and matplotlib, never the force model.
"""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sitl.errors import user_path

CSV_COLUMNS = ("t_s", "north_m", "east_m", "down_m", "depth_m", "roll_deg", "pitch_deg", "yaw_deg",
               "u_m_s", "v_m_s", "w_m_s", "p_deg_s", "q_deg_s", "r_deg_s",
               "rpm", "upper_rudder_deg", "lower_rudder_deg", "port_elevator_deg", "starboard_elevator_deg")


@dataclass(frozen=True)
class TrajectoryArrays:
    """What the files are drawn from: t_s (n,), x (n, 13) [state.py layout], euler_deg (n, 3)
    roll, pitch, yaw in degrees, u_applied (n, 5) RPM and four fins in rad."""

    t_s: np.ndarray
    x: np.ndarray
    euler_deg: np.ndarray
    u_applied: np.ndarray


def csv_columns(a: TrajectoryArrays) -> np.ndarray:
    """(n, 18): every CSV column after t_s, in `CSV_COLUMNS` order (angles and rates in degrees)."""
    x, u = a.x, a.u_applied
    return np.column_stack((x[:, 0:3], x[:, 2], a.euler_deg, x[:, 7:10], np.degrees(x[:, 10:13]),
                            u[:, 0], np.degrees(u[:, 1:5])))


def write_csv(a: TrajectoryArrays, path: Path) -> None:
    """The trajectory CSV: t_s to the millisecond, every other value as Python's ``repr`` (the
    shortest text that reads back to the same float)."""
    with open(path, "w", newline="") as f:
        f.write(",".join(CSV_COLUMNS) + "\r\n")
        f.writelines(f"{t:.3f},{','.join(map(repr, row))}\r\n"
                     for t, row in zip(a.t_s.tolist(), csv_columns(a).tolist()))


def write_files(a: TrajectoryArrays, csv_path: Path, png_path: Path | None, title: str) -> None:
    """The CSV, then (``png_path``) the figure; an unwritable path is a one-line `PathError`."""
    with user_path(csv_path, "write the trajectory"):
        write_csv(a, csv_path)
    if png_path is not None:
        from sitl.harness.figures import trajectory_figure

        with user_path(png_path, "write the figure"):
            trajectory_figure(a.t_s, a.x[:, 0:3], a.euler_deg, png_path, title)


def _ignore_interrupt() -> None:
    """The child's initializer: Ctrl-C goes to the whole process group; the parent handles it
    (closes its log) and the child finishes the files it is writing instead of printing a
    traceback of its own."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextmanager
def write_in_background(a: TrajectoryArrays, csv_path: Path, png_path: Path | None,
                        title: str) -> Iterator[Future[None]]:
    """`write_files` in a child process (``spawn``: a fresh interpreter, nothing of the parent's
    threads or open log inherited) while the block runs; on leaving, waits for it and raises the
    child's error, if any, in the parent (a `PathError` stays one line)."""
    with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                             initializer=_ignore_interrupt) as pool:
        pending = pool.submit(write_files, a, csv_path, png_path, title)
        try:
            yield pending
        except BaseException:
            pending.cancel()
            raise
        pending.result()
