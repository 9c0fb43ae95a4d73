"""Importers of logged runs from other tools: each ends in the same canonical ``Run``.

- ``pupy`` -- PuPy's HDF5 logs (:func:`~.pupy.read_pupy`);
- ``csv`` -- CSV files, through a mapping file (:func:`~.tabular.read_csv_log`);
- ``ros2`` -- ROS 2 bags (MCAP or SQLite), through a mapping file (:func:`~.ros2.read_ros2_bag`).

Each module names its format in an :class:`~.common.Importer` (``IMPORTER``):
one signature for every reader, and :data:`IMPORTERS` builds ``puppy import``
from them. A new format is a module with its ``IMPORTER`` and one line below;
``tests/test_import.py`` checks every registered importer against the same
contract. ``docs/importing.md`` walks through importing a robot's own logs.
"""

from . import pupy, ros2, tabular
from .common import Importer, ImportLogError, LabelOptions, add_runs
from .pupy import read_pupy
from .ros2 import read_ros2_bag
from .tabular import read_csv_log

#: Every format ``puppy import`` reads, by its command-line name.
IMPORTERS: dict[str, Importer] = {i.name: i for i in (pupy.IMPORTER, tabular.IMPORTER, ros2.IMPORTER)}

__all__ = ["IMPORTERS", "ImportLogError", "Importer", "LabelOptions", "add_runs", "read_csv_log", "read_pupy",
           "read_ros2_bag"]
