"""Collection benchmarks for ``puppy bench`` (entry point ``puppy.benchmarks``).

``collect_vs_rollout_ratio``: the collector's physics-step throughput
(simulation, tumble and reflex handling, MCAP writing and ingest of a whole
run) divided by the raw ``mujoco.rollout`` step rate of the same model under
the same sequence of gaits in one call from the same settled start, both
measured here. The two trajectories part after the first tumble or reflex
(the raw rollout has no resets), so the ratio is approximate. ``collect_realtime_factor``: simulated seconds
per wall-clock second of collection. ``collect_speedup_2_workers``: the
wall time of two equal runs collected one after the other in this process
over that by two local worker processes (whose start-up is counted).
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
#: Long enough that setting the model up (compiling, settling) weighs little.
BENCH_EPOCHS = 300


def _raw_rollout_steps_per_s(spec: SimRunSpec, gaits: list[str]) -> tuple[float, int]:
    """Step rate of one ``mujoco.rollout`` call over the hip commands of
    ``gaits`` epoch after epoch (the collected run's sequence), from the same
    start; and the number of steps. No sampling, events or files: the
    physics alone."""
    sim = PuppySim(spec.ground, seed=spec.seeds()[0])  # put down and settled, as the collector starts
    m = sim.model
    previous = np.zeros(len(sim.puppy.hip_actuators))
    epochs = []
    for gait in gaits:
        epochs.append(sim.hip_targets(gait, previous))
        previous = epochs[-1][-1]
    control = np.zeros((1, sum(len(e) for e in epochs), m.nu))
    control[0][:, sim.puppy.hip_actuators] = np.concatenate(epochs)
    rollout = mujoco.rollout.Rollout(nthread=0)
    start = time.perf_counter()
    rollout.rollout([m], [mujoco.MjData(m)], sim.state[None], control)
    return control.shape[1] / (time.perf_counter() - start), control.shape[1]


#: Epochs per run of the speed-up benchmark, a sixth of a paper-scale run:
#: long enough that starting the worker processes (about 2 s: importing
#: MuJoCo and the analysis stack, building the models) weighs little.
SPEEDUP_EPOCHS = 1200


def bench_speedup(quick: bool) -> dict[str, float]:
    """``collect_speedup_2_workers``: two equal flat-ground runs (two seeds) collected one after the
    other in this process, then by two worker processes. Equal runs, so that the figure measures the
    parallel speed-up and not how unevenly the work splits."""
    from puppy_data.dataset import Dataset

    from collect.collector import collect_sim

    n = SPEEDUP_EPOCHS // 2 if quick else SPEEDUP_EPOCHS
    specs = [SimRunSpec(BENCH_GROUND, n, seed=seed) for seed in (0, 1)]
    elapsed = {}
    for jobs in (1, 2):
        with tempfile.TemporaryDirectory(prefix="puppy-bench-") as tmp:
            Dataset(Path(tmp) / "ds", create=True)
            start = time.perf_counter()
            collect_sim(Path(tmp) / "ds", specs, jobs=jobs, progress=False)
            elapsed[jobs] = time.perf_counter() - start
    return {"collect_speedup_2_workers": elapsed[1] / elapsed[2], "collect_speedup_epochs_per_run": n}


def bench_collect(quick: bool) -> dict[str, float]:
    """Collection against raw rollout on flat ground; medians over 1 or 3 repetitions."""
    from puppy_data.dataset import Dataset

    spec = SimRunSpec(BENCH_GROUND, BENCH_EPOCHS, seed=0)
    ratios, realtime = [], []
    for _ in range(1 if quick else 3):
        with tempfile.TemporaryDirectory(prefix="puppy-bench-") as tmp:
            dataset = Dataset(Path(tmp) / "ds", create=True)
            start = time.perf_counter()
            collect_run(spec, dataset.path)
            elapsed = time.perf_counter() - start
            dataset.reload()
            gaits = dataset.epochs()["gait"].tolist()
        raw_steps_per_s, steps = _raw_rollout_steps_per_s(spec, gaits)
        ratios.append(steps / elapsed / raw_steps_per_s)
        realtime.append(spec.n_epochs * EPOCH_DURATION_NS / 1e9 / elapsed)
    return {
        "collect_vs_rollout_ratio": statistics.median(ratios),
        "collect_realtime_factor": statistics.median(realtime),
        "collect_bench_epochs": spec.n_epochs,
    }
