"""The models' benchmark for ``puppy bench`` (entry point ``puppy.benchmarks``)."""

from __future__ import annotations

import gc
import statistics
import time

import numpy as np

from puppy_data.bench import bench_repeats

from .esmc.learner import EsmcLearner
from .features import FEATURE_NAMES

#: History the eSMC step is timed after: one paper-scale closed-loop run.
ESMC_HISTORY_EPOCHS = 30_000
ESMC_TIMED_STEPS = 2_000


class _FullCollections:
    """While entered: the total time of the garbage collector's full collections, in s."""

    def __init__(self) -> None:
        self.total_s = 0.0
        self._start = 0.0

    def __call__(self, phase: str, info: dict) -> None:
        if info["generation"] == 2:  # CPython's oldest generation: a full collection
            if phase == "start":
                self._start = time.perf_counter()
            else:
                self.total_s += time.perf_counter() - self._start

    def __enter__(self) -> _FullCollections:
        gc.callbacks.append(self)
        return self

    def __exit__(self, *exc: object) -> None:
        gc.callbacks.remove(self)


def bench_models(share: float) -> dict[str, float]:
    """``esmc_step_us``: one eSMC model update plus one action selection, after 30,000 epochs, in us;
    ``esmc_full_gc_us_per_epoch``: Python's full garbage collections over those 30,000 epochs, in us per epoch.

    The learner is fed epochs of nine gaits whose features scatter about a
    mean of their own, so that the model meets new and familiar contexts as
    on a real run; the step is the agent's per-epoch work apart from
    computing the features and the value.

    The timed steps start right after a full collection. Python collects
    every generation when the objects that survived since the last full
    collection outnumber a quarter of the rest; over a paper-scale model's
    hundreds of thousands of tracked objects that takes about 0.1 s, every
    few thousand epochs. Timed from wherever the history left the collector,
    the 2,000 steps held one such collection or none, and the step read
    twice as much with one as without, by that chance alone. The
    collections' share is the second figure, measured over the history.
    """
    rng = np.random.default_rng(0)
    gaits = [f"gait{i}" for i in range(9)]
    centres = rng.normal(size=(len(gaits), len(FEATURE_NAMES)))
    n = ESMC_HISTORY_EPOCHS + ESMC_TIMED_STEPS
    which = rng.integers(len(gaits), size=n)
    features = centres[which] + rng.normal(scale=0.8, size=(n, len(FEATURE_NAMES)))
    values = rng.uniform(-0.6, 0.0, size=n)
    names = [gaits[i] for i in which]
    steps, full_gc = [], []
    for _ in range(bench_repeats(share)):
        learner = EsmcLearner(gaits, seed=0)
        with _FullCollections() as collections:
            for i in range(ESMC_HISTORY_EPOCHS):
                learner.observe(names[i], features[i], values[i])
        full_gc.append(collections.total_s / ESMC_HISTORY_EPOCHS * 1e6)
        gc.collect()
        start = time.perf_counter()
        for i in range(ESMC_HISTORY_EPOCHS, n):
            learner.observe(names[i], features[i], values[i])
            learner.decide()
        steps.append((time.perf_counter() - start) / ESMC_TIMED_STEPS * 1e6)
    return {"esmc_step_us": statistics.median(steps), "esmc_full_gc_us_per_epoch": statistics.median(full_gc),
            "esmc_contexts": learner.model_.n_contexts()}
