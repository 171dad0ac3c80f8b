"""The run log: MCAP writing (`RunLog`), schemas, reading, and the log tools (docs/logging.md)."""

from sitl.log.reader import LoggedMessage, LogReadError, read_messages, scan
from sitl.log.writer import LogWriteError, RunLog, sim_time_ns, versions_metadata

__all__ = [
    "LogReadError",
    "LogWriteError",
    "LoggedMessage",
    "RunLog",
    "read_messages",
    "scan",
    "sim_time_ns",
    "versions_metadata",
]
