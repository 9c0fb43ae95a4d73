"""The registered studies: each module here exposes ``STUDY``, an :class:`analyses.study.Study`.

``puppy analyze`` has a subcommand per study, in this order, and the
reproduction report takes its sections from them. Adding a study is one
module here and one line in :data:`MODULES` (``docs/studies.md``).
"""

from __future__ import annotations

from importlib import import_module

from ..study import Study

#: The study modules, in the order of ``puppy analyze -h``.
MODULES = ("classify", "adaptation", "value_terms", "compare_agents", "sensor_stats", "recognize", "ground_aware")

STUDIES: dict[str, Study] = {}
for _module in MODULES:
    _study = import_module(f".{_module}", __name__).STUDY
    STUDIES[_study.name] = _study

__all__ = ["MODULES", "STUDIES"]
