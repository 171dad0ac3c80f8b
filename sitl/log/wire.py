"""Protobuf wire encoding of fixed-width messages in one `struct.pack` (docs/logging.md).

The per-step physics messages (`/sim/state`, `/sim/forces`, `/sim/actuators`, `/autopilot/status`)
hold only fixed-width fields (double, fixed32, sfixed32, bool, nested messages of those, packed
repeated doubles of a known count), so their bytes are a constant frame of tags and lengths with
the values in between. `FixedLayout` derives that frame from the message's descriptor — the
same descriptor whose FileDescriptorSet is the channel's MCAP schema — following the protobuf
encoding spec (field tag = varint(number << 3 | wire type); I64 = 8 bytes little-endian, I32 = 4,
LEN = varint length + payload, packed repeated scalars as one LEN field). Every field is written,
zeros included (a parser accepts explicit defaults), in field-number order. Tests decode the
bytes with `google.protobuf` and compare every value.

For `/sim/state` it takes 0.7 µs against 3.6 µs for building the message with `google.protobuf`
from a dict and serialising it (docs/performance.md), per step and per fixed-width topic.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from google.protobuf.descriptor import Descriptor, FieldDescriptor

_I64, _LEN, _I32, _VARINT = 1, 2, 5, 0
# field type -> (struct code, wire type); bool is a one-byte varint (0 or 1)
_SCALARS = {
    FieldDescriptor.TYPE_DOUBLE: ("d", _I64),
    FieldDescriptor.TYPE_FIXED64: ("Q", _I64),
    FieldDescriptor.TYPE_SFIXED64: ("q", _I64),
    FieldDescriptor.TYPE_FLOAT: ("f", _I32),
    FieldDescriptor.TYPE_FIXED32: ("I", _I32),
    FieldDescriptor.TYPE_SFIXED32: ("i", _I32),
    FieldDescriptor.TYPE_BOOL: ("?", _VARINT),
}
# the same little-endian fixed widths as numpy dtypes (encode_rows)
_NUMPY = {"d": "<f8", "Q": "<u8", "q": "<i8", "f": "<f4", "I": "<u4", "i": "<i4", "?": "?"}


def varint(n: int) -> bytes:
    """Protobuf base-128 varint of a non-negative integer."""
    if n < 0x80:
        return _ONE_BYTE[n]
    out = bytearray()
    while True:
        byte = n & 0x7F
        n >>= 7
        if n:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


_ONE_BYTE = [bytes((i,)) for i in range(0x80)]


def tag(number: int, wire_type: int) -> bytes:
    """The key of field `number`: varint(number << 3 | wire type)."""
    return varint(number << 3 | wire_type)


def length_delimited(number: int, payload: bytes) -> bytes:
    """A whole LEN field (string, bytes or sub-message): key, varint length, payload. Encoded
    fields concatenate into a message in any order (protobuf encoding spec)."""
    return tag(number, _LEN) + varint(len(payload)) + payload


class FixedLayout:
    """Encoder of one message type whose leaves are all fixed-width.

    `repeated_counts` gives the element count of each repeated double field (by name, at any
    depth; absent = 0). `only` restricts it to some top-level fields (the others are then
    encoded apart, e.g. with `length_delimited`, and concatenated). `encode(values)` takes the
    leaf values depth-first in field order."""

    def __init__(self, descriptor: Descriptor, repeated_counts: Mapping[str, int] | None = None,
                 only: Sequence[str] | None = None) -> None:
        self.descriptor = descriptor
        counts = dict(repeated_counts or {})
        gaps: list[bytes] = []
        codes: list[str] = []
        self.leaf_names: list[str] = []
        self._only = set(only) if only is not None else None
        self._walk(descriptor, counts, "", b"", gaps, codes)
        self.size = struct.calcsize("<" + "".join(f"{len(g)}s{c}" for g, c in zip(gaps, codes)))
        self._struct = struct.Struct("<" + "".join(f"{len(g)}s{c}" for g, c in zip(gaps, codes)))
        self._args: list[Any] = [None] * (2 * len(codes))
        self._args[0::2] = gaps
        self.n_values = len(codes)
        self.codes = tuple(codes)        # each leaf's struct code ("d", "I", "?", ...)
        self._rows = _row_dtype(gaps, codes)
        self._gaps = [(f"g{j}", g) for j, g in enumerate(gaps) if g]

    def _walk(self, d: Descriptor, counts: dict[str, int], prefix: str, pending: bytes,
              gaps: list[bytes], codes: list[str]) -> bytes:
        """Append this message's leaves; returns the constant bytes not yet attached to a leaf
        (a message's own header goes before its first leaf)."""
        for f in sorted(d.fields, key=lambda f: f.number):
            if prefix == "" and self._only is not None and f.name not in self._only:
                continue
            path = f"{prefix}{f.name}"
            repeated = f.is_repeated
            if f.type == FieldDescriptor.TYPE_MESSAGE and not repeated:
                size = FixedLayout(f.message_type, _sub_counts(counts, f.name)).size
                pending += tag(f.number, _LEN) + varint(size)
                pending = self._walk(f.message_type, _sub_counts(counts, f.name), f"{path}.", pending, gaps, codes)
                continue
            if f.type not in _SCALARS:
                raise TypeError(f"{d.full_name}.{f.name}: not a fixed-width field")
            code, wire = _SCALARS[f.type]
            if repeated:
                n = counts.get(f.name, 0)
                if n == 0:
                    continue
                pending += tag(f.number, _LEN) + varint(n * struct.calcsize("<" + code))
                for i in range(n):
                    gaps.append(pending)
                    codes.append(code)
                    self.leaf_names.append(f"{path}[{i}]")
                    pending = b""
                continue
            gaps.append(pending + tag(f.number, wire))
            codes.append(code)
            self.leaf_names.append(path)
            pending = b""
        if pending and prefix == "":
            raise TypeError(f"{d.full_name}: a trailing empty message is not supported")
        return pending

    def encode(self, values: Sequence[Any]) -> bytes:
        """The message bytes; `values` in `leaf_names` order (floats, ints, bools)."""
        args = self._args
        args[1::2] = values
        return self._struct.pack(*args)

    def encode_rows(self, columns: Sequence[Any]) -> list[bytes]:
        """The messages of many rows at once, the same bytes as `encode` of each row:
        `columns[j]` holds leaf j's values for every row (arrays of one length n; integer and
        bool leaves as integers). One numpy record array of the frame, then one slice per row."""
        if len(columns) != self.n_values:
            raise ValueError(f"{self.descriptor.full_name}: {len(columns)} columns for {self.n_values} leaves")
        n = len(columns[0]) if columns else 0
        rows = np.empty(n, dtype=self._rows)
        for name, gap in self._gaps:
            rows[name] = gap
        for j, column in enumerate(columns):
            rows[f"v{j}"] = column
        data, size = rows.tobytes(), self.size
        return [data[i:i + size] for i in range(0, n * size, size)]


def _row_dtype(gaps: Sequence[bytes], codes: Sequence[str]) -> np.dtype:
    """A packed numpy record of the frame: constant bytes g<j> (when any) before each value v<j>."""
    names: list[str] = []
    formats: list[str] = []
    offsets: list[int] = []
    at = 0
    for j, (gap, code) in enumerate(zip(gaps, codes)):
        if gap:
            names.append(f"g{j}")
            formats.append(f"S{len(gap)}")
            offsets.append(at)
            at += len(gap)
        names.append(f"v{j}")
        formats.append(_NUMPY[code])
        offsets.append(at)
        at += struct.calcsize("<" + code)
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": at})


def _sub_counts(counts: dict[str, int], name: str) -> dict[str, int]:
    return {k.removeprefix(f"{name}."): v for k, v in counts.items() if k.startswith(f"{name}.")}


# --- proto3 messages of many rows whose zero values are left out -----------------------------
# A part of a message: ("const", bytes) written as is; ("double", number, column) and
# ("varint", number, column) a scalar field of an implicit-presence (proto3) double or
# non-negative int32/int64, left out where the value is +0.0 / 0 (a -0.0 is written, as
# google.protobuf does: it compares the bits); ("message", number, parts) a sub-message set on
# every row (written even when empty), its parts in field-number order.
Part = tuple[Any, ...]


def encode_implicit_rows(parts: Sequence[Part], columns: Mapping[str, np.ndarray], n: int) -> list[bytes]:
    """The bytes of n messages at once, as `SerializeToString` writes them: `parts` in field
    order, `columns[name]` (n,) the values of the named fields. Fields of varying length and
    presence, unlike `FixedLayout`: the rows are grouped by the width of every field (few
    groups: a value that is 0, a varint one byte longer), each group's bytes joined as one
    matrix, then one slice per row."""
    pieces: list[tuple[np.ndarray, np.ndarray]] = []      # (widths (n,), bytes (n, max width))
    _pieces(parts, columns, n, pieces)
    if n == 0:
        return []
    merged: list[tuple[np.ndarray, np.ndarray]] = []        # runs of pieces whole on every row, joined
    for w, b in pieces:
        if merged and (w == b.shape[1]).all() and (merged[-1][0] == merged[-1][1].shape[1]).all():
            b = np.concatenate((merged[-1][1], b), axis=1)
            merged[-1] = (np.full(n, b.shape[1], dtype=np.int64), b)
        else:
            merged.append((w, b))
    pieces = merged
    widths = np.stack([w for w, _ in pieces], axis=1)       # (n, pieces)
    key = np.zeros(n, dtype=np.int64)                        # the row's widths in a mixed radix
    radix = 1
    for column in widths.T:
        values, code = np.unique(column, return_inverse=True)
        if len(values) > 1:
            key = key * len(values) + code
            radix *= len(values)
            if radix >= 2 ** 62:
                raise ValueError("too many kinds of rows")
    starts = np.empty(n, dtype=np.int64)
    chunks: list[bytes] = []
    at = 0
    for first in np.unique(key, return_index=True)[1].tolist():
        rows = np.flatnonzero(key == key[first])
        shape = widths[first].tolist()
        size = sum(shape)
        chunks.append(np.concatenate([b[rows, :w] for (_, b), w in zip(pieces, shape) if w], axis=1).tobytes())
        starts[rows] = at + size * np.arange(len(rows))
        at += size * len(rows)
    ends = starts + widths.sum(axis=1)
    data = b"".join(chunks)
    return [data[s:e] for s, e in zip(starts.tolist(), ends.tolist())]


def _pieces(parts: Sequence[Part], columns: Mapping[str, np.ndarray], n: int,
            pieces: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """Append the pieces of `parts`; returns their total width per row."""
    total = np.zeros(n, dtype=np.int64)
    for part in parts:
        kind = part[0]
        if kind == "const":
            pieces.append(_prefixed(part[1], np.zeros(n, dtype=np.int64), np.zeros((n, 0), dtype=np.uint8)))
        elif kind == "double":
            v = np.ascontiguousarray(columns[part[2]], dtype="<f8")
            w, b = _prefixed(tag(part[1], _I64), np.full(n, 8, dtype=np.int64), v.view(np.uint8).reshape(n, 8))
            pieces.append((np.where(v.view(np.uint64) != 0, w, 0), b))
        elif kind == "varint":
            v = np.asarray(columns[part[2]], dtype=np.uint64)
            w, b = _prefixed(tag(part[1], _VARINT), *_varints(v))
            pieces.append((np.where(v != 0, w, 0), b))
        elif kind == "message":
            header = len(pieces)
            pieces.append((np.zeros(n, dtype=np.int64), np.zeros((n, 0), dtype=np.uint8)))   # its length: below
            size = _pieces(part[2], columns, n, pieces)
            pieces[header] = _prefixed(tag(part[1], _LEN), *_varints(size.astype(np.uint64)))
            total += size
        else:
            raise ValueError(f"unknown message part {kind!r}")
        total += pieces[-1][0] if kind != "message" else pieces[header][0]
    return total


def _prefixed(prefix: bytes, widths: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Constant bytes before each row's value bytes."""
    head = np.broadcast_to(np.frombuffer(prefix, dtype=np.uint8), (len(widths), len(prefix)))
    return widths + len(prefix), np.concatenate((head, b), axis=1)


def _varints(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(byte count (n,), bytes (n, the longest count)) of the base-128 varints of non-negative integers."""
    width = np.ones(len(v), dtype=np.int64)
    longest = max(1, (int(v.max()).bit_length() + 6) // 7) if len(v) else 1
    for j in range(1, longest):
        width += v >= np.uint64(1) << np.uint64(7 * j)
    b = np.empty((len(v), longest), dtype=np.uint8)
    for j in range(longest):
        b[:, j] = ((v >> np.uint64(7 * j)) & np.uint64(0x7F)) | np.where(width > j + 1, 0x80, 0).astype(np.uint64)
    return width, b
