"""Learners' hyper-parameters: their defaults from the constructor, and a name for the values that differ."""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from typing import Any, Sequence


def keyword_defaults(cls: type, exclude: Sequence[str] = ()) -> dict[str, Any]:
    """The keyword-only parameters of ``cls``'s constructor with their defaults, less ``exclude``."""
    return {p.name: p.default for p in inspect.signature(cls.__init__).parameters.values()
            if p.kind is p.KEYWORD_ONLY and p.name not in exclude}


def parameter_suffix(values: Mapping[str, Any], defaults: Mapping[str, Any], always: Sequence[str] = ()) -> str:
    """The parameters of ``defaults`` (in its order) that ``values`` sets to something else, and those of
    ``always`` whatever their value, as ``name<value>`` joined by ``-`` (``alpha0.3-epsilon0.02``; "" for
    none): safe in run ids and arm names."""
    values = {**defaults, **values}
    parts = [f"{name}{format(values[name], 'g')}".replace("+", "") for name in defaults
             if name in always or values[name] != defaults[name]]
    return "-".join(parts)


__all__ = ["keyword_defaults", "parameter_suffix"]
