"""Checkpoints of a run between epochs: JSON-safe forms of what they hold.

A checkpoint (``EpochResult.checkpoint``, logged in the run file after every
epoch) must survive JSON: numpy's bit generators keep 128-bit integers, which
JSON numbers (and orjson) cannot carry exactly.
"""

from __future__ import annotations

from typing import Any


def encode_rng_state(state: Any) -> Any:
    """A numpy bit generator's state made JSON-safe: its 128-bit integers become hex strings."""
    if isinstance(state, dict):
        return {k: encode_rng_state(v) for k, v in state.items()}
    if isinstance(state, int) and not isinstance(state, bool) and not -2**63 <= state < 2**63:
        return {"int": hex(state)}
    return state


def decode_rng_state(data: Any) -> Any:
    """The inverse of :func:`encode_rng_state`."""
    if isinstance(data, dict):
        if set(data) == {"int"}:
            return int(data["int"], 16)
        return {k: decode_rng_state(v) for k, v in data.items()}
    return data


__all__ = ["decode_rng_state", "encode_rng_state"]
