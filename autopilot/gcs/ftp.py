"""MAVLink FTP: refuse every request at once (NAK FileNotFound), so MAVProxy falls back to the
parameter protocol immediately instead of after ~11 s (reference/mavlink.md §4.8)."""

from __future__ import annotations

import struct
from types import ModuleType
from typing import Any

from autopilot.gcs.codec import Out, Requester

FTP_OPCODE_NAK = 129
FTP_ERR_FILE_NOT_FOUND = 10
_HEADER = struct.Struct("<HBBBBBBI")     # seq, session, opcode, size, req_opcode, burst_complete, pad, offset
PAYLOAD_LEN = 251


def nak_payload(request_payload: bytes | list[int]) -> list[int]:
    """The 251-byte NAK answering an FTP request payload."""
    raw = bytes(bytearray(request_payload))[:PAYLOAD_LEN].ljust(_HEADER.size, b"\0")
    seq, session, opcode, _size, _req, _burst, _pad, _offset = _HEADER.unpack_from(raw)
    body = _HEADER.pack((seq + 1) & 0xFFFF, session, FTP_OPCODE_NAK, 1, opcode, 0, 0, 0) + bytes([FTP_ERR_FILE_NOT_FOUND])
    return list(body.ljust(PAYLOAD_LEN, b"\0"))


def handle_ftp(dialect: ModuleType, msg: Any, who: Requester) -> list[Out]:
    if msg.get_type() != "FILE_TRANSFER_PROTOCOL":
        return []
    reply = dialect.MAVLink_file_transfer_protocol_message(0, who.system_id, who.component_id,
                                                           nak_payload(msg.payload))
    return [Out(reply, who.peer)]
