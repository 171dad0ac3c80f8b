"""How the launcher's two children outlive it (docs/robustness.md "Exit statuses"): each is told
its launcher's pid (``--parent-pid``), notices when it is no longer its parent (the launcher was
killed: the child was re-parented), and writes to the launcher's closed pipes go nowhere instead
of raising, so the child can still stop cleanly — the simulator closes its log, the autopilot
disarms and tells its ground station — and exit with its stated status.
"""

from __future__ import annotations

import atexit
import gc
import json
import os
import sys
from collections.abc import Callable, Sequence
from typing import TextIO


class ParentWatch:
    """Is the process that started us (pid `parent_pid`) still our parent? None: not watched."""

    def __init__(self, parent_pid: int | None) -> None:
        self.parent_pid = parent_pid

    def gone(self) -> bool:
        return self.parent_pid is not None and os.getppid() != self.parent_pid


class _Forgiving:
    """A text stream whose writes to a closed pipe are dropped: on the first EPIPE the stream's
    file descriptor is pointed at /dev/null (so its buffer, too, flushes into nothing at exit)."""

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._to_devnull()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._to_devnull()
            self._stream.flush()

    def _to_devnull(self) -> None:
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, self._stream.fileno())
        finally:
            os.close(devnull)

    def __getattr__(self, name: str) -> object:
        return getattr(self._stream, name)


def survive_closed_output() -> None:
    """Make ``sys.stdout`` and ``sys.stderr`` drop what a dead reader cannot take."""
    sys.stdout = _Forgiving(sys.stdout)
    sys.stderr = _Forgiving(sys.stderr)


def skip_exit_collections() -> None:
    """For a process that ends when its command returns: `gc.freeze` at exit, before the
    interpreter's final garbage collections, which would walk every object still alive — ≈ 0.3–0.7 s
    of CPU in the simulator after a run with numba's kernels, ≈ 0.15 s in the autopilot, between
    its last line and its end (the launcher waits for both). atexit handlers, thread joins and the
    standard streams' flush still run; objects left in reference cycles go with the process."""
    atexit.register(gc.freeze)


#: The one argument with which ``auv-sitl run`` starts both processes before its checks of the
#: mission are done: each loads its modules meanwhile, then reads its arguments from stdin.
ARGS_ON_STDIN = "--args-on-stdin"


def command_line(argv: Sequence[str], prepare: Callable[[], None]) -> list[str] | None:
    """``argv``; or, when it is ``[ARGS_ON_STDIN]``, ``prepare()`` (the process's start-up work:
    imports, nothing a user would see) and then the arguments read as one JSON list from a line of
    stdin. None when stdin gives none: the launcher found a problem (or is gone), so the process
    ends having done nothing else."""
    if list(argv) != [ARGS_ON_STDIN]:
        return list(argv)
    prepare()
    line = sys.stdin.readline()
    return [str(a) for a in json.loads(line)] if line.strip() else None
