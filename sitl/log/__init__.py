"""The run log: MCAP writing (`RunLog`), schemas, reading, and the log tools (docs/logging.md).

The names below are imported on first use: importing a submodule (``sitl.log.live`` for the
``--foxglove`` flag, say) does not load the writer and the reader (foxglove-sdk, protobuf, mcap
and, through the vehicle model, numba: ≈ 0.3 s).
"""

from __future__ import annotations

import importlib
from typing import Any

# name -> the module that defines it
_API = {"LogReadError": "sitl.log.reader", "LoggedMessage": "sitl.log.reader", "read_messages": "sitl.log.reader",
        "scan": "sitl.log.reader", "LogWriteError": "sitl.log.writer", "RunLog": "sitl.log.writer",
        "sim_time_ns": "sitl.log.writer", "versions_metadata": "sitl.log.writer"}

__all__ = sorted(_API)


def __getattr__(name: str) -> Any:
    if name not in _API:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(_API[name]), name)
