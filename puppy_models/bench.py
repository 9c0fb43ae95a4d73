"""The models' benchmark for ``puppy bench`` (entry point ``puppy.benchmarks``)."""

from __future__ import annotations

import statistics
import time

import numpy as np

from puppy_data.bench import bench_repeats

from .esmc.learner import EsmcLearner
from .features import FEATURE_NAMES

#: History the eSMC step is timed after: one paper-scale closed-loop run.
ESMC_HISTORY_EPOCHS = 30_000
ESMC_TIMED_STEPS = 2_000


def bench_models(quick: bool) -> dict[str, float]:
    """``esmc_step_us``: one eSMC model update plus one action selection, after 30,000 epochs, in us.

    The learner is fed epochs of nine gaits whose features scatter about a
    mean of their own, so that the model meets new and familiar contexts as
    on a real run; the step is the agent's per-epoch work apart from
    computing the features and the value.
    """
    rng = np.random.default_rng(0)
    gaits = [f"gait{i}" for i in range(9)]
    centres = rng.normal(size=(len(gaits), len(FEATURE_NAMES)))
    n = ESMC_HISTORY_EPOCHS + ESMC_TIMED_STEPS
    which = rng.integers(len(gaits), size=n)
    features = centres[which] + rng.normal(scale=0.8, size=(n, len(FEATURE_NAMES)))
    values = rng.uniform(-0.6, 0.0, size=n)
    names = [gaits[i] for i in which]
    steps = []
    for _ in range(bench_repeats(quick)):
        learner = EsmcLearner(gaits, seed=0)
        for i in range(ESMC_HISTORY_EPOCHS):
            learner.observe(names[i], features[i], values[i])
        start = time.perf_counter()
        for i in range(ESMC_HISTORY_EPOCHS, n):
            learner.observe(names[i], features[i], values[i])
            learner.decide()
        steps.append((time.perf_counter() - start) / ESMC_TIMED_STEPS * 1e6)
    return {"esmc_step_us": statistics.median(steps), "esmc_contexts": learner.model_.n_contexts()}
