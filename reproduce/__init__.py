"""``puppy reproduce``: collect what the paper's figures need, run the registered studies, write one report.

This package sits above both ``collect`` and ``analyses``: it runs the
collection steps (:mod:`reproduce.collection`) through the collector's
Python API and the studies of :data:`analyses.studies.STUDIES`, in one
process, at a scale of ``reproduce/data/scales.toml`` or of a user's file of
the same form (:mod:`reproduce.scales`). Runs already in the dataset with the
same parameters are reused.
"""

from .scales import ReproduceError, load_scales

__all__ = ["ReproduceError", "load_scales", "reproduce"]


def __getattr__(name: str):
    # The pipeline imports every study and the collector: loaded when asked for, so that `puppy` starts
    # without them (its subcommands register through this package).
    if name == "reproduce":
        from .pipeline import reproduce
        return reproduce
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
