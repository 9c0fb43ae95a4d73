"""puppy_data: the data layer of puppy-smc.

The canonical run (:class:`Run`), its MCAP file format (:mod:`.runfile`), the
Parquet dataset (:class:`Dataset`) and the data contract (:mod:`.schema`).
Imports no simulator.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("puppy-smc")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

from .errors import DatasetError, PuppyError, RunFileError  # noqa: E402
from .run import Run  # noqa: E402
from .schema import (  # noqa: E402
    EPOCH_SAMPLES,
    SAMPLE_RATE_HZ,
    SCHEMA_VERSION,
    SENSOR_NAMES,
    TRUTH_NAMES,
    Event,
    EventKind,
    RunMeta,
    Source,
)

__all__ = [
    "__version__", "PuppyError", "RunFileError", "DatasetError", "Run", "RunMeta", "Event",
    "EventKind", "Source", "SCHEMA_VERSION", "SAMPLE_RATE_HZ", "EPOCH_SAMPLES", "SENSOR_NAMES",
    "TRUTH_NAMES",
]
