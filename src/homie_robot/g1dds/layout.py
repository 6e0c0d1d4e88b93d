"""Fixed-size DDS messages as byte offsets: encode and decode with numpy, not field by field.

CycloneDDS's Python binding serializes an IDL struct one field at a time: a unitree_hg
`LowState_` (35 motors, some 500 numbers) costs about 0.4 ms each way, and a 500 Hz
loop that writes one state and reads one command every 2 ms would spend most of a core on
it. Every message the G1 exchanges has a fixed size, so each field sits at a fixed byte
offset of the serialized sample; `Layout` computes those offsets once from the field list,
and a message is then a byte buffer read and written with a handful of vectorized copies.

Two layouts come from one field list: the wire's (plain CDR, XCDR1, little endian: every
primitive aligned to its size from the start of the payload, structs unpadded, a sequence
is a u32 length then its elements) and the C struct's (members aligned, structs padded to
their alignment), over which Unitree's CRC is computed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PRIMITIVES = {"u8": "<u1", "i8": "<i1", "i16": "<i2", "u16": "<u2", "u32": "<u4", "i32": "<i4", "f32": "<f4"}
XCDR1_LE = b"\x00\x01\x00\x00"  # encapsulation header: plain CDR, little endian


@dataclass(frozen=True)
class F:
    """One member: a primitive (a PRIMITIVES key) or a struct (a tuple of F), `count` of
    them; `seq`: a sequence that always holds `count` elements (u32 length first)."""

    name: str
    kind: str | tuple
    count: int = 1
    seq: bool = False


def _align(x: int, a: int) -> int:
    return (x + a - 1) // a * a


def _alignment(fields: tuple) -> int:
    return max(4 if f.seq else np.dtype(PRIMITIVES[f.kind]).itemsize if isinstance(f.kind, str)
               else _alignment(f.kind) for f in fields)


def _walk(fields: tuple, pos: int, c_struct: bool, out: dict[str, list[int]], prefix: str) -> int:
    """Lay `fields` out from byte `pos`; each leaf's offsets are appended to out[path] in
    element order. Returns the position after the last byte."""
    start = pos = _align(pos, _alignment(fields)) if c_struct else pos
    for f in fields:
        if f.seq:
            if c_struct:
                raise ValueError(f"{prefix}{f.name}: a sequence has no C struct layout")
            pos = _align(pos, 4)
            out.setdefault(prefix + f.name + "#len", []).append(pos)
            pos += 4
        for _ in range(f.count):
            if isinstance(f.kind, str):
                size = np.dtype(PRIMITIVES[f.kind]).itemsize
                pos = _align(pos, size)
                out.setdefault(prefix + f.name, []).append(pos)
                pos += size
            else:
                pos = _walk(f.kind, pos, c_struct, out, prefix + f.name + ".")
    if c_struct:
        pos = start + _align(pos - start, _alignment(fields))
    return pos


class Layout:
    """Where each leaf of a fixed-size message lies in its serialized sample."""

    def __init__(self, typename: str, fields: tuple) -> None:
        self.typename = typename
        offsets: dict[str, list[int]] = {}
        self.size = len(XCDR1_LE) + _walk(fields, 0, False, offsets, "")
        self.fields: dict[str, tuple[np.dtype, np.ndarray]] = {}
        for path, offs in offsets.items():
            leaf = path.removesuffix("#len")
            dtype = np.dtype("<u4") if path.endswith("#len") else np.dtype(PRIMITIVES[_kind(fields, leaf)])
            first = np.asarray(offs) + len(XCDR1_LE)
            self.fields[path] = (dtype, (first[:, None] + np.arange(dtype.itemsize)).ravel())
        self._template = np.zeros(self.size, np.uint8)
        self._template[:4] = np.frombuffer(XCDR1_LE, np.uint8)
        for path, (dtype, idx) in self.fields.items():
            if path.endswith("#len"):  # a fixed-size sequence always says how many it holds
                n = next(f for f in _members(fields, path.removesuffix("#len"))).count
                self._template[idx] = np.frombuffer(np.full(idx.size // 4, n, "<u4").tobytes(), np.uint8)
        self.c_gather: np.ndarray | None = None  # C struct byte i = sample byte c_gather[i] (padding: a zero byte)
        try:
            c_offsets: dict[str, list[int]] = {}
            c_size = _walk(fields, 0, True, c_offsets, "")
        except ValueError:
            return
        gather = np.full(c_size, self.size, np.intp)  # index `size`: the zero byte appended when gathering
        for path, offs in c_offsets.items():
            dtype, idx = self.fields[path]
            gather[(np.asarray(offs)[:, None] + np.arange(dtype.itemsize)).ravel()] = idx
        self.c_gather = gather

    def new(self) -> Message:
        return Message(self, self._template.copy())

    def parse(self, data: bytes) -> Message:
        """A received sample, if it is this layout's plain-CDR little-endian form."""
        if len(data) < self.size or data[:4] != XCDR1_LE:
            raise ValueError(f"{self.typename}: not a {self.size}-byte XCDR1 little-endian sample "
                             f"(got {len(data)} bytes, header {bytes(data[:4]).hex()})")
        return Message(self, np.frombuffer(data, np.uint8, self.size).copy())


def _members(fields: tuple, path: str):
    head, _, rest = path.partition(".")
    for f in fields:
        if f.name == head:
            yield f if not rest else next(_members(f.kind, rest))


def _kind(fields: tuple, path: str) -> str:
    return next(_members(fields, path)).kind


class Message:
    """A serialized sample as a byte buffer; fields are read and written as numpy arrays."""

    __slots__ = ("layout", "buf")

    def __init__(self, layout: Layout, buf: np.ndarray) -> None:
        self.layout, self.buf = layout, buf

    def get(self, path: str) -> np.ndarray:
        dtype, idx = self.layout.fields[path]
        return self.buf[idx].view(dtype)

    def set(self, path: str, values) -> None:
        dtype, idx = self.layout.fields[path]
        n = idx.size // dtype.itemsize
        self.buf[idx] = np.ascontiguousarray(np.broadcast_to(np.asarray(values, dtype), (n,))).view(np.uint8)

    def set_at(self, path: str, elements: np.ndarray, values) -> None:
        """Some elements of an array field (element numbers `elements`)."""
        dtype, idx = self.layout.fields[path]
        k = dtype.itemsize
        rows = idx.reshape(-1, k)[np.asarray(elements)]
        self.buf[rows.ravel()] = np.ascontiguousarray(
            np.broadcast_to(np.asarray(values, dtype), (len(rows),))).view(np.uint8)

    def c_struct(self) -> np.ndarray:
        """The bytes of the same message as the C struct (what Unitree's CRC covers)."""
        return np.append(self.buf, np.uint8(0))[self.layout.c_gather]

    def tobytes(self) -> bytes:
        return self.buf.tobytes()
