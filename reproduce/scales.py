"""The scales of the reproduction: how much is collected and how it is studied (``data/scales.toml``)."""

from __future__ import annotations

import os
import tomllib
from importlib.resources import files
from pathlib import Path

from puppy_data.errors import PuppyError

SCALES_FILE = "scales.toml"
SCALE_KEYS = ("random_epochs", "esmc_epochs", "calibration_epochs", "seed", "jobs", "folds", "block_epochs",
              "span_epochs", "window_epochs")
#: The mixed-arena keys of a scale (beyond the paper), optional: 0, or a scale without them, skips that part.
ARENA_KEYS = ("arena_random_epochs", "arena_esmc_epochs", "arena_seeds")


class ReproduceError(PuppyError):
    """The reproduction cannot run (unknown scale, a bad scales file)."""


def load_scales(path: str | os.PathLike[str] | None = None) -> dict[str, dict[str, int]]:
    """The scales of the built-in file, or of a user's file of the same form; each scale's values are
    non-negative integers (epochs per ground, seeds, folds)."""
    where = path or f"reproduce/data/{SCALES_FILE}"
    try:
        text = Path(path).read_text(encoding="utf-8") if path else \
            files("reproduce").joinpath("data", SCALES_FILE).read_text(encoding="utf-8")
        scales = tomllib.loads(text)
    except (OSError, tomllib.TOMLDecodeError) as err:
        raise ReproduceError(where, f"cannot read the scales: {err}") from None
    for name, scale in scales.items():
        missing = [k for k in SCALE_KEYS if k not in scale]
        bad = [k for k in SCALE_KEYS + ARENA_KEYS if k in scale and (not isinstance(scale[k], int) or scale[k] < 0)]
        if missing or bad:
            raise ReproduceError(where, f"scale {name!r}: missing {missing} or not non-negative integers {bad}")
    return scales


def scale(name: str, path: str | os.PathLike[str] | None = None) -> dict[str, int]:
    """One scale by name; :class:`ReproduceError` naming the known ones for another."""
    scales = load_scales(path)
    if name not in scales:
        raise ReproduceError(None, f"unknown scale {name!r}; choose from {', '.join(scales)}")
    return scales[name]


def has_arena(s: dict[str, int]) -> bool:
    """Whether the scale collects and studies the mixed arena."""
    return all(s.get(k, 0) for k in ARENA_KEYS)
