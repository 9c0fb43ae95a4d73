"""Encoding of sample blocks as ROS 2 CDR messages.

A sample block is a ROS 2 message whose fields are all sequences of 8-byte
numbers (``int64[]`` or ``float64[]``) of one common length ``n``. In
little-endian CDR each such field is laid out as ``uint32 n``, 4 bytes of
alignment padding, then ``8 * n`` bytes of data, after the 4-byte
encapsulation header. This fixed layout lets numpy encode and decode a block
with plain memory copies (bit-exact, NaN payloads included), while any ROS 2
CDR decoder (Foxglove, ``mcap-ros2-support``) reads the same bytes from the
``ros2msg`` schema text stored in the file.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

#: CDR encapsulation header: plain CDR, little endian.
CDR_LE_HEADER = b"\x00\x01\x00\x00"


def ros2msg_schema(fields: Sequence[tuple[str, str]], comment: str = "") -> bytes:
    """The ``ros2msg`` schema text of a block: ``(name, 'int64'|'float64')`` per field."""
    lines = [f"# {line}" for line in comment.splitlines()]
    lines += [f"{kind}[] {name}" for name, kind in fields]
    return ("\n".join(lines) + "\n").encode()


def encode_block(fields: Sequence[tuple[str, str]], columns: Mapping[str, np.ndarray]) -> bytes:
    """Encode equal-length columns in the order of ``fields`` as one CDR message."""
    n = len(columns[fields[0][0]])
    prefix = np.array([n, 0], dtype="<u4").tobytes()
    parts = [CDR_LE_HEADER]
    for name, kind in fields:
        values = np.ascontiguousarray(columns[name], dtype="<i8" if kind == "int64" else "<f8")
        if values.shape != (n,):
            raise ValueError(f"field {name!r} has shape {values.shape}, expected ({n},)")
        parts.append(prefix)
        parts.append(values.tobytes())
    return b"".join(parts)


def decode_block(fields: Sequence[tuple[str, str]], data: bytes) -> np.ndarray:
    """Decode a message written by :func:`encode_block`; raise ValueError if malformed.

    Returns
    -------
    array of float64, shape (len(fields), n)
        Row i holds field i; rows of ``int64`` fields hold the integers' bits,
        to be read with ``.view(np.int64)`` (see :func:`block_columns`).
        Blocks are decoded as one array so that many can be joined with a
        single ``np.concatenate(..., axis=1)``.
    """
    if len(data) < 12 or data[:4] != CDR_LE_HEADER:
        raise ValueError("sample block is not little-endian CDR")
    n = int.from_bytes(data[4:8], "little")
    if len(data) != 4 + len(fields) * (8 + 8 * n):
        raise ValueError(
            f"sample block has {len(data)} bytes, expected {4 + len(fields) * (8 + 8 * n)} "
            f"for {len(fields)} fields of {n} values"
        )
    # Row i is field i: its length word and padding (8 bytes), then n values.
    lengths = np.frombuffer(data, "<u4", offset=4).reshape(len(fields), 2 * (n + 1))[:, 0]
    if (lengths != n).any():
        raise ValueError("sample block fields have different lengths")
    return np.frombuffer(data, "<f8", offset=4).reshape(len(fields), n + 1)[:, 1:]


def block_columns(fields: Sequence[tuple[str, str]], rows: np.ndarray) -> dict[str, np.ndarray]:
    """Name the rows of a decoded block (or of blocks joined along axis 1)."""
    return {name: rows[i].view(np.int64) if kind == "int64" else rows[i] for i, (name, kind) in enumerate(fields)}
