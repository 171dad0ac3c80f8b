"""The MAVLink 2 frames of the HIL link, packed and parsed by field name (docs/hil.md).

One :class:`Message` per message kind the link carries, described from pymavlink's own generated
class (its public metadata: ``fieldnames``, ``ordered_fieldnames``, ``array_lengths``,
``native_format``, ``unpacker``, ``crc_extra``, ``id``, ``msgname``, and the defaults of its
``MAVLink.<name>_encode`` method). Packing and parsing use one ``struct`` per frame instead of
pymavlink message objects; at import every kind is packed and parsed both ways on sample values
and compared with pymavlink byte for byte and field for field. Should anything differ (another
pymavlink), one warning says so and every frame goes through pymavlink's codec instead.

Signed frames (MAVLink 2 signing, docs/hil.md "Signing") take the fast path too: incompat flag
0x01 and the 13-byte signature (link id, 48-bit timestamp, the first 6 bytes of SHA-256 over the
key, the frame and those 7 bytes), from and into pymavlink's public signing state
(``mav.signing``), with pymavlink's rules for timestamps (a stream's timestamps increase; a new
stream may lag ours by at most a minute); tests compare both ways with pymavlink's own signing.
pymavlink handles whatever the fast path does not: MAVLink 1, bad CRCs, bad signatures and
other diagnostics (:func:`parse_with_pymavlink`). Pure: no sockets, no clocks.
"""

from __future__ import annotations

import copy
import hashlib
import inspect
import math
import struct
import warnings
from operator import itemgetter
from typing import Any, Callable, Mapping, NamedTuple, Sequence

from pymavlink.dialects.v20 import common as mavlink2
from pymavlink.generator.mavcrc import x25crc

try:  # the compiled CRC pymavlink itself uses when present (fastcrc, a dependency)
    from fastcrc.crc16 import mcrf4xx as _mcrf4xx
    _HAVE_FASTCRC = True
except ImportError:  # pragma: no cover - fastcrc is installed with the package
    _HAVE_FASTCRC = False

MAVLINK_V2_MARKER = 0xFD
_HEADER = struct.Struct("<BBBBBBBHB")   # STX, len, incompat, compat, seq, sysid, compid, msgid (24 bit)
_CRC = struct.Struct("<H")
_MIN_FRAME = 12                         # header 10 + CRC 2 (+ payload ≥ 1 byte in practice)
IFLAG_SIGNED = 0x01                     # MAVLINK_IFLAG_SIGNED
SIGNATURE_LEN = 13                      # link id 1, timestamp 6, signature 6
_LINK_TS = struct.Struct("<BQ")         # link id, timestamp (the first 7 bytes are used)
_NEW_STREAM_WINDOW = 6000 * 1000        # pymavlink: a new stream may lag our timestamp by one minute
#: the start of the reason for a datagram refused for its signature (missing, wrong or replayed)
BAD_SIGNATURE = "bad or missing signature"


def _crc16_fastcrc(data: bytes, crc_extra: bytes) -> int:
    """MAVLink's CRC-16/MCRF4XX of a frame after its STX byte, then the message's crc_extra byte."""
    return _mcrf4xx(crc_extra, _mcrf4xx(data, 0xFFFF))


def _crc16_pymavlink(data: bytes, crc_extra: bytes) -> int:
    """The same CRC through pymavlink's own (slower without fastcrc) implementation."""
    crc = x25crc(data)
    crc.accumulate(crc_extra)
    return crc.crc


crc16 = _crc16_fastcrc if _HAVE_FASTCRC else _crc16_pymavlink


def make_mav(src_system: int, src_component: int) -> mavlink2.MAVLink:
    """A MAVLink 2 object without a file (robust parsing on) for one end of the link."""
    mav = mavlink2.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
    mav.robust_parsing = True
    return mav


def record_type(name: str, wire: Sequence[tuple[str, int]]) -> type[tuple[Any, ...]]:
    """A tuple type holding a payload's values in wire order (arrays flat, as ``struct`` gives
    them) whose fields are read by name: ``rec.lat``, ``rec.attitude_quaternion`` (a tuple).
    Built with ``type()``, no generated code; as cheap to make as the tuple itself."""
    namespace: dict[str, Any] = {}
    i = 0
    for field_name, n in wire:
        if hasattr(tuple, field_name):
            raise ValueError(f"{name}: field name {field_name!r} clashes with a tuple attribute")
        namespace[field_name] = property(itemgetter(slice(i, i + n) if n else i), doc=f"field {field_name}")
        i += n or 1
    fields = tuple(f for f, _ in wire)

    def __repr__(self: tuple[Any, ...]) -> str:
        return f"{name}({', '.join(f'{f}={getattr(self, f)!r}' for f in fields)})"

    namespace.update(__slots__=(), _fields=fields, __repr__=__repr__)
    return type(name, (tuple,), namespace)


class Message:
    """One MAVLink message kind: its wire layout by field name, from pymavlink's class
    (:func:`describe`)."""

    __slots__ = ("pymavlink_class", "name", "id", "crc_extra", "packer", "wire", "defaults", "record",
                 "_n_fields", "_get", "_arrays", "_index", "_text", "_crc_extra", "_id_lo", "_id_hi")

    def __init__(self, pymavlink_class: type, wire: Sequence[tuple[str, int]], text_fields: Sequence[str],
                 defaults: Mapping[str, Any]) -> None:
        cls: Any = pymavlink_class
        self.pymavlink_class = pymavlink_class
        self.name: str = cls.msgname
        self.id: int = cls.id
        self.crc_extra: int = cls.crc_extra
        self.packer: struct.Struct = cls.unpacker     # the whole payload, wire order
        self.wire = tuple(wire)                        # (field, array length or 0) in wire order
        self.defaults = dict(defaults)                 # the optional (extension) fields' defaults
        names = [f for f, _ in self.wire]
        self.record = record_type(self.name, self.wire)  # what :meth:`unpack` returns
        self._n_fields = len(names)
        self._get = itemgetter(*names)
        self._arrays = tuple(reversed([k for k, (_, n) in enumerate(self.wire) if n]))  # array fields, last first
        self._index: dict[str, int | slice] = {}      # field → its place in the flat values
        text: list[int] = []                           # char[n] fields: bytes on the wire, str decoded
        i = 0
        for f, n in self.wire:
            self._index[f] = slice(i, i + n) if n else i
            if f in text_fields:
                text.append(i)
            i += n or 1
        self._text = tuple(text)
        self._crc_extra = bytes((self.crc_extra,))
        self._id_lo, self._id_hi = self.id & 0xFFFF, self.id >> 16

    def __repr__(self) -> str:
        return f"Message({self.name}, id {self.id})"

    def payload(self, fields: Mapping[str, Any]) -> bytes:
        """The untruncated payload from {field: value}; arrays as sequences of their full length."""
        if len(fields) != self._n_fields:
            fields = {**self.defaults, **fields}
            if len(fields) != self._n_fields:
                names = set(self._index)
                unknown, missing = sorted(set(fields) - names), sorted(names - set(fields))
                raise TypeError(f"{self.name}: " + (f"unknown field(s) {', '.join(unknown)}" if unknown
                                                    else f"missing field(s) {', '.join(missing)}"))
        values = self._get(fields)
        if not self._arrays:
            return self.packer.pack(*values)
        flat = list(values)
        for i in self._arrays:   # from the last array field: the earlier positions stay put
            flat[i:i + 1] = flat[i]
        return self.packer.pack(*flat)

    def pack(self, mav: mavlink2.MAVLink, **fields: Any) -> bytes:
        """One frame from `mav` (its seq, system and component ids), exactly as pymavlink packs it.
        A signing `mav` signs it (and advances its signing timestamp), as pymavlink does; a fast
        path that failed its import check leaves everything to pymavlink."""
        if not FAST_PATH_OK:
            return self.pymavlink_pack(mav, fields)
        signing = mav.signing
        if signing.sign_outgoing:
            return sign_frame(self.frame(self.payload(fields), mav.seq, mav.srcSystem, mav.srcComponent,
                                         IFLAG_SIGNED), signing)
        return self.frame(self.payload(fields), mav.seq, mav.srcSystem, mav.srcComponent)

    def frame(self, payload: bytes, seq: int, sysid: int, compid: int, incompat: int = 0) -> bytes:
        """A MAVLink 2 frame around `payload` up to its CRC: trailing zero bytes dropped (at least
        one kept), CRC with crc_extra; `incompat` IFLAG_SIGNED for a frame :func:`sign_frame` ends."""
        plen = len(payload.rstrip(b"\x00")) or 1
        body = _HEADER.pack(MAVLINK_V2_MARKER, plen, incompat, 0, seq, sysid, compid, self._id_lo, self._id_hi)
        body += payload[:plen]
        return body + _CRC.pack(crc16(body[1:], self._crc_extra))

    def pymavlink_pack(self, mav: mavlink2.MAVLink, fields: Mapping[str, Any]) -> bytes:
        """The same frame through a pymavlink message object (the reference)."""
        return self.pymavlink_class(**{**self.defaults, **fields}).pack(mav)

    def unpack(self, payload: bytes) -> Any:
        """The fields of a (possibly truncated) payload as a :attr:`record` (``rec.lat``); arrays
        as tuples, char[n] as str."""
        size = self.packer.size
        if len(payload) < size:
            payload += bytes(size - len(payload))
        values = self.packer.unpack(payload)
        if not self._text:
            return self.record(values)
        with_text = list(values)
        for i in self._text:
            with_text[i] = _text(with_text[i])
        return self.record(with_text)

    def getter(self, *fields: str) -> Callable[[Any], tuple[Any, ...]]:
        """A function reading the named fields of a record at once, in the order given
        (``t, lat = HIL_GPS.getter("time_usec", "lat")(rec)``)."""
        return itemgetter(*(self._index[f] for f in fields))

    def record_of(self, msg: Any) -> Any:
        """The same record from a pymavlink message object of this kind."""
        flat: list[Any] = []
        for f, n in self.wire:
            if n:
                flat.extend(getattr(msg, f))
            else:
                flat.append(getattr(msg, f))
        return self.record(flat)


def _text(raw: bytes) -> str:
    """A char[n] field as pymavlink decodes it: up to the first NUL."""
    return raw.split(b"\x00", 1)[0].decode("utf-8", "replace")


def sign_frame(frame: bytes, signing: Any) -> bytes:
    """`frame` (header with IFLAG_SIGNED .. CRC) and its signature from pymavlink's signing state
    `signing` (``mav.signing``: key, link id, timestamp, which advances by one as pymavlink's does)."""
    head = frame + _LINK_TS.pack(signing.link_id, signing.timestamp)[:7]
    signing.timestamp += 1
    return head + hashlib.sha256(signing.secret_key + head).digest()[:6]


def resign(datagram: bytes, signing: Any) -> bytes:
    """The same frames with fresh signatures (new timestamps), so that a datagram sent again (a
    lockstep resend, a cached answer) is not refused as a replay; unsigned frames unchanged."""
    out: list[bytes] = []
    i, n = 0, len(datagram)
    while i < n:
        plen, incompat = datagram[i + 1], datagram[i + 2]
        signed = incompat & IFLAG_SIGNED
        end = i + _MIN_FRAME + plen + (SIGNATURE_LEN if signed else 0)
        out.append(sign_frame(datagram[i:end - SIGNATURE_LEN], signing) if signed else datagram[i:end])
        i = end
    return b"".join(out)


def _signature_ok(frame: bytes, sysid: int, compid: int, signing: Any, seen: dict[tuple[int, int, int], int]) -> bool:
    """pymavlink's ``check_signature`` rules on one signed frame, without its side effects: the
    accepted timestamp goes into `seen` (applied by the caller once the whole datagram is good)."""
    link_id = frame[-13]
    timestamp = int.from_bytes(frame[-12:-6], "little")
    stream = (link_id, sysid, compid)
    last = seen.get(stream, signing.stream_timestamps.get(stream))
    if last is None:
        if timestamp + _NEW_STREAM_WINDOW < signing.timestamp:
            return False
    elif timestamp <= last:
        return False
    if hashlib.sha256(signing.secret_key + frame[:-6]).digest()[:6] != frame[-6:]:
        return False
    seen[stream] = timestamp
    return True


def describe(cls: type) -> Message:
    """The :class:`Message` of a pymavlink message class, from its public metadata."""
    c: Any = cls
    names = list(c.ordered_fieldnames)
    native = c.native_format.decode()[1:]          # one letter a field, wire order ("c": char[n])
    counts = [0 if native[k] == "c" else int(n) for k, n in enumerate(c.array_lengths)]  # char[n] is one bytes value
    encoder = getattr(mavlink2.MAVLink, f"{c.msgname.lower()}_encode")
    params = inspect.signature(encoder).parameters  # its defaults (e.g. mavlink_version=3)
    defaults = {n: p.default for n, p in params.items() if p.default is not inspect.Parameter.empty}
    text = [name for k, name in enumerate(names) if native[k] == "c"]
    return Message(cls, list(zip(names, counts)), text, defaults)


HEARTBEAT = describe(mavlink2.MAVLink_heartbeat_message)
HIL_SENSOR = describe(mavlink2.MAVLink_hil_sensor_message)
HIL_STATE_QUATERNION = describe(mavlink2.MAVLink_hil_state_quaternion_message)
HIL_GPS = describe(mavlink2.MAVLink_hil_gps_message)
ODOMETRY = describe(mavlink2.MAVLink_odometry_message)
DISTANCE_SENSOR = describe(mavlink2.MAVLink_distance_sensor_message)
HIL_ACTUATOR_CONTROLS = describe(mavlink2.MAVLink_hil_actuator_controls_message)
DEBUG_FLOAT_ARRAY = describe(mavlink2.MAVLink_debug_float_array_message)

#: the simulator's step datagram (docs/hil.md "Simulator → autopilot")
STEP_KINDS: dict[int, Message] = {m.id: m for m in (HEARTBEAT, HIL_STATE_QUATERNION, HIL_GPS, ODOMETRY,
                                                    DISTANCE_SENSOR, HIL_SENSOR)}
#: the autopilot's answer datagram (docs/hil.md "Autopilot → simulator")
REPLY_KINDS: dict[int, Message] = {m.id: m for m in (HEARTBEAT, HIL_ACTUATOR_CONTROLS, DEBUG_FLOAT_ARRAY)}
MESSAGES: tuple[Message, ...] = tuple({**STEP_KINDS, **REPLY_KINDS}.values())
_BY_NAME = {m.name: m for m in MESSAGES}


class Frame(NamedTuple):
    """One decoded frame: its message name, source ids and fields (a :attr:`Message.record`, or
    None for a kind the link does not use)."""

    name: str
    sysid: int
    compid: int
    fields: Any
    mavlink1: bool


_frame = Frame._make   # a Frame from a tuple, without the keyword-argument constructor's cost


def parse_frames(datagram: bytes, kinds: Mapping[int, Message], signing: Any = None) -> list[Frame] | None:
    """The frames of a datagram made only of MAVLink 2 frames of `kinds` with good CRCs and sane
    lengths (the usual datagram): unsigned when `signing` (pymavlink's ``mav.signing``) has no
    key, signed with its key and fresh timestamps when it has one (the accepted timestamps are
    then recorded in it); None for anything else, which then goes through
    :func:`parse_with_pymavlink` and its diagnostics."""
    if not FAST_PATH_OK:
        return None
    keyed = signing is not None and signing.secret_key is not None
    seen: dict[tuple[int, int, int], int] = {}
    out: list[Frame] = []
    i, n = 0, len(datagram)
    while i < n:
        if n - i < _MIN_FRAME:
            return None
        stx, plen, incompat, compat, _seq, sysid, compid, id_lo, id_hi = _HEADER.unpack_from(datagram, i)
        crc_end = i + _MIN_FRAME + plen
        end = crc_end + SIGNATURE_LEN if keyed else crc_end
        message = kinds.get(id_lo | (id_hi << 16))
        if (stx != MAVLINK_V2_MARKER or incompat != (IFLAG_SIGNED if keyed else 0) or compat or message is None
                or end > n or not 0 < plen <= message.packer.size):
            return None
        if crc16(datagram[i + 1:crc_end - 2], message._crc_extra) != _CRC.unpack_from(datagram, crc_end - 2)[0]:
            return None
        if keyed and not _signature_ok(datagram[i:end], sysid, compid, signing, seen):
            return None
        out.append(_frame((message.name, sysid, compid, message.unpack(datagram[i + 10:crc_end - 2]), False)))
        i = end
    if seen:
        signing.stream_timestamps.update(seen)
        signing.timestamp = max(signing.timestamp, *seen.values())
    return out or None


def parse(datagram: bytes, kinds: Mapping[int, Message], mav: mavlink2.MAVLink) -> tuple[list[Frame], str]:
    """All frames of one datagram: the fast path for the usual datagram of `kinds`, pymavlink for
    anything else; ([], a one-line reason) when the datagram is malformed."""
    frames = parse_frames(datagram, kinds, mav.signing)
    if frames is not None:
        return frames, ""
    msgs, reason = parse_with_pymavlink(datagram, mav)
    return [frame_of(m) for m in msgs], reason


def parse_with_pymavlink(datagram: bytes, mav: mavlink2.MAVLink) -> tuple[list[Any], str]:
    """All frames of one datagram as pymavlink message objects, or ([], a one-line reason) for
    anything malformed. A fresh parser per datagram with a copy of `mav`'s signing state, kept
    only when the whole datagram is good: nothing of a bad datagram carries over to the next (nor
    the timestamp of a forged frame, which pymavlink records before checking its signature)."""
    parser = make_mav(mav.srcSystem, mav.srcComponent)
    parser.signing = copy.copy(mav.signing)
    parser.signing.stream_timestamps = dict(mav.signing.stream_timestamps)
    try:
        msgs = parser.parse_buffer(datagram) or []
        leftover = parser.buf_len()
    except Exception as exc:  # pymavlink raises assorted errors on hostile input
        return [], f"unparsable datagram ({len(datagram)} B): {type(exc).__name__}: {exc}"
    bad = [m for m in msgs if m.get_type() == "BAD_DATA"]
    if bad:
        why = str(getattr(bad[0], "reason", "bad data"))
        if "signature" in why:
            return [], f"{BAD_SIGNATURE} in datagram ({len(datagram)} B): unsigned, wrongly signed or replayed"
        return [], f"malformed MAVLink in datagram ({len(datagram)} B): {why}"
    if leftover:
        return [], f"truncated MAVLink frame in datagram ({leftover} of {len(datagram)} B left over)"
    if not msgs:
        return [], f"no MAVLink frame in datagram ({len(datagram)} B)"
    mav.signing.stream_timestamps.update(parser.signing.stream_timestamps)
    mav.signing.timestamp = max(mav.signing.timestamp, parser.signing.timestamp)
    return msgs, ""


def frame_of(msg: Any) -> Frame:
    """A pymavlink message object as a :class:`Frame`, with the record the fast path gives."""
    message = _BY_NAME.get(msg.get_type())
    fields = None if message is None else message.record_of(msg)
    return Frame(msg.get_type(), msg.get_srcSystem(), msg.get_srcComponent(), fields,
                 msg.get_msgbuf()[0] != MAVLINK_V2_MARKER)


# ------------------------------------------------------------------ the import-time check

def _sample(message: Message, zero: bool) -> dict[str, Any]:
    """Exactly representable sample values, different in every field and array element (or all
    zeros: the one-byte payload)."""
    cls: Any = message.pymavlink_class
    types = dict(zip(cls.fieldnames, cls.fieldtypes))
    out: dict[str, Any] = {}
    k = 0
    for name, count in message.wire:
        kind = types[name]
        if kind == "char":
            out[name] = b"" if zero else b"AP_STATUS"
            continue
        values: list[Any] = []
        for _ in range(count or 1):
            k += 1
            if zero:
                values.append(0.0 if kind in ("float", "double") else 0)
            elif kind in ("float", "double"):
                values.append(-0.5 * k)
            else:
                values.append((k * 37 + 1) % (128 if kind.endswith("8_t") else 32768))
        out[name] = values if count else values[0]
    return out


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return bool(a == b)


def check_against_pymavlink(message: Message) -> str:
    """'' when packing and parsing sample frames of `message` give pymavlink's bytes and fields,
    else a one-line description of the first difference."""
    mav = make_mav(7, 42)
    mav.seq = 99
    for zero in (False, True):
        sample = _sample(message, zero)
        ref = message.pymavlink_pack(mav, sample)
        if message.frame(message.payload(sample), mav.seq, mav.srcSystem, mav.srcComponent) != ref:
            return f"{message.name}: packed bytes differ from pymavlink's"
        ours, theirs = make_mav(7, 42), make_mav(7, 42)
        for m in (ours, theirs):
            m.seq, m.signing.secret_key, m.signing.sign_outgoing = 99, bytes(range(32)), True
            m.signing.link_id, m.signing.timestamp = 3, 0x123456789A
        signed = sign_frame(message.frame(message.payload(sample), 99, 7, 42, IFLAG_SIGNED), ours.signing)
        if signed != message.pymavlink_pack(theirs, sample) or ours.signing.timestamp != theirs.signing.timestamp:
            return f"{message.name}: signed bytes differ from pymavlink's"
        decoded = mav.decode(bytearray(ref))
        fields = message.unpack(ref[10:-2])
        for name in fields._fields:
            ours, theirs = getattr(fields, name), getattr(decoded, name)
            if not _same(ours, theirs):
                return f"{message.name}.{name}: parsed {ours!r}, pymavlink {theirs!r}"
    return ""


def _check_all(messages: Sequence[Message]) -> bool:
    for message in messages:
        try:
            problem = check_against_pymavlink(message)
        except Exception as exc:  # a layout this module does not understand
            problem = f"{message.name}: {type(exc).__name__}: {exc}"
        if problem:
            warnings.warn(f"auvlink.wire: the fast MAVLink path disagrees with this pymavlink ({problem}); "
                          "using pymavlink's codec for every frame", RuntimeWarning, stacklevel=2)
            return False
    return True


#: False when the import-time check found a difference: then pymavlink packs and parses everything
FAST_PATH_OK = _check_all(MESSAGES)
