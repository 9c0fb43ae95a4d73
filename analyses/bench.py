"""Analysis benchmarks for ``puppy bench`` (meant for the ``puppy.benchmarks`` entry-point group).

``features_epochs_per_s``: epochs per second of ``Dataset.epochs(derived=[EPOCH_FEATURES])``
without a cache, on four paper-scale runs (4 x 7,200 epochs, read from the
samples table and reduced; target: 28,800 epochs in under 1 s).
``classify_study_s``: seconds for the whole classification study, both CV
schemes, on a paper-scale feature table (4 grounds x 7,200 epochs, nine
gaits chosen at random; target <= 60 s on 2 cores). ``classify_study_epochs`` says on how many
epochs it was measured (fewer on a share of the work, ``--quick``: a quarter).
"""

from __future__ import annotations

import dataclasses
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from puppy_data.bench import bench_repeats, bench_size, benchmark_run
from puppy_data.dataset import DERIVED_DIR, Dataset
from puppy_models.features import EPOCH_FEATURES, FEATURE_NAMES

from .classification import classification_study

BENCH_GROUNDS = ("foil", "styrofoam", "cardboard", "rubber")
BENCH_EPOCHS = 7200
BENCH_GAITS = ("bound_forwards", "bound_left", "bound_right", "crawl", "pace", "trot_backwards", "turn_left",
               "turn_right", "walk")


def paper_scale_features(seed: int = 0, n_epochs: int = BENCH_EPOCHS) -> pd.DataFrame:
    """A feature table shaped like the paper's simulator data (``n_epochs`` per ground), with a
    ground x gait effect."""
    rng = np.random.default_rng(seed)
    parts = []
    for g, ground in enumerate(BENCH_GROUNDS):
        gait = rng.integers(len(BENCH_GAITS), size=n_epochs)
        values = rng.standard_normal((n_epochs, len(FEATURE_NAMES))) + 0.3 * np.sin(g + gait)[:, None]
        part = pd.DataFrame(values, columns=list(FEATURE_NAMES))
        part.insert(0, "run_id", f"bench-{ground}")
        part.insert(1, "epoch", np.arange(n_epochs, dtype=np.int32))
        part.insert(2, "gait", np.array(BENCH_GAITS)[gait])
        part.insert(3, "ground", ground)
        part.insert(4, "discarded", rng.random(n_epochs) < 0.05)
        parts.append(part)
    return pd.concat(parts, ignore_index=True)


def bench_analyses(share: float) -> dict[str, float]:
    """Feature extraction and the classification study; medians over 1 or 3 repetitions."""
    repeats = bench_repeats(share)
    n_epochs = bench_size(BENCH_EPOCHS, share)
    with tempfile.TemporaryDirectory(prefix="puppy-bench-") as tmp:
        dataset = Dataset(Path(tmp) / "ds", create=True)
        run = benchmark_run(n_epochs)
        for ground in BENCH_GROUNDS:
            meta = dataclasses.replace(run.meta, run_id=f"bench-{ground}", ground=ground)
            dataset.add_run(type(run)(meta, run.t_ns, run.channels, run.events))
        times = []
        for _ in range(repeats):
            shutil.rmtree(dataset.path / DERIVED_DIR / EPOCH_FEATURES.name, ignore_errors=True)
            start = time.perf_counter()
            n_rows = len(dataset.epochs(derived=[EPOCH_FEATURES]))
            times.append(time.perf_counter() - start)
    feats = paper_scale_features(n_epochs=n_epochs)
    study = []
    for _ in range(repeats):
        start = time.perf_counter()
        classification_study(feats, "both")
        study.append(time.perf_counter() - start)
    return {
        "features_epochs_per_s": n_rows / statistics.median(times),
        "classify_study_s": statistics.median(study),
        "classify_study_epochs": len(feats),
    }
