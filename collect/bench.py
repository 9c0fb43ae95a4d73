"""Collection benchmarks for ``puppy bench`` (entry point ``puppy.benchmarks``).

``collect_vs_rollout_ratio``: the collector's physics-step throughput
(simulation, MCAP writing and ingest of a whole run) divided by the raw
``mujoco.rollout`` step rate of the same model under the same hip commands,
both measured in this call. ``collect_realtime_factor``: simulated seconds
per wall-clock second of collection.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import mujoco
import mujoco.rollout
import numpy as np

from puppy_data.schema import EPOCH_DURATION_NS

from collect.collector import SimRunSpec, collect_run
from collect.runner import PuppySim

BENCH_GROUND = "foil"


def _raw_rollout_steps_per_s(spec: SimRunSpec) -> tuple[float, int]:
    """Step rate of one ``mujoco.rollout`` call over all the run's physics
    steps, walking the first gait; and the number of those steps."""
    sim = PuppySim(spec.ground, seed=spec.seeds()[0])
    m = sim.model
    per_epoch = sim.hip_targets(next(iter(sim.gaits)))
    control = np.zeros((1, spec.n_epochs * len(per_epoch), m.nu))
    control[0][:, sim.puppy.hip_actuators] = np.tile(per_epoch, (spec.n_epochs, 1))
    data = mujoco.MjData(m)
    state = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(m, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    rollout = mujoco.rollout.Rollout(nthread=0)
    start = time.perf_counter()
    rollout.rollout([m], [data], state[None], control)
    return control.shape[1] / (time.perf_counter() - start), control.shape[1]


def bench_collect(quick: bool) -> dict[str, float]:
    """Collection against raw rollout on flat ground; medians over 1 or 3 repetitions."""
    from puppy_data.dataset import Dataset

    spec = SimRunSpec(BENCH_GROUND, 100 if quick else 300, seed=0)
    ratios, realtime = [], []
    for _ in range(1 if quick else 3):
        raw_steps_per_s, steps = _raw_rollout_steps_per_s(spec)
        with tempfile.TemporaryDirectory(prefix="puppy-bench-") as tmp:
            dataset = Path(tmp) / "ds"
            Dataset(dataset, create=True)
            start = time.perf_counter()
            collect_run(spec, dataset)
            elapsed = time.perf_counter() - start
        ratios.append(steps / elapsed / raw_steps_per_s)
        realtime.append(spec.n_epochs * EPOCH_DURATION_NS / 1e9 / elapsed)
    return {
        "collect_vs_rollout_ratio": statistics.median(ratios),
        "collect_realtime_factor": statistics.median(realtime),
        "collect_bench_epochs": spec.n_epochs,
    }
