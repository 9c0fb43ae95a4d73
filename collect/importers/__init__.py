"""Importers of logged runs from other tools: each ends in the same canonical ``Run``.

- :func:`read_pupy` -- PuPy's HDF5 logs (and :func:`export_pupy`, the way back);
- :func:`read_csv_log` -- CSV files, through a mapping file;
- :func:`read_ros2_bag` -- ROS 2 bags (MCAP or SQLite), through a mapping file.

``docs/importing.md`` walks through importing a robot's own logs.
"""

from .common import ImportLogError, LabelOptions, add_runs
from .pupy import export_pupy, read_pupy
from .ros2 import read_ros2_bag
from .tabular import read_csv_log

__all__ = ["ImportLogError", "LabelOptions", "add_runs", "export_pupy", "read_csv_log", "read_pupy",
           "read_ros2_bag"]
