"""Collection benchmarks for ``puppy bench`` (entry point ``puppy.benchmarks``).

``collect_vs_rollout_ratio``: the collector's physics-step throughput
(simulation, tumble and reflex handling, MCAP writing and ingest of a whole
run) divided by the raw ``mujoco.rollout`` step rate of the same physics: one
batched call over the collected run's epochs, each from the state the
collector started it from (its logged checkpoint) under the same hip
commands, so that both step through the same trajectory (an epoch's end
state equals the next checkpoint bit for bit, but where a tumble reset the
robot). ``collect_realtime_factor``: simulated seconds
per wall-clock second of collection. ``collect_speedup_2_workers``: the
wall time of two equal runs collected one after the other in this process
over that by two local worker processes (whose start-up is counted).
``gym_vs_collect_ratio``: the Gymnasium environment's epoch rate over the
collector's epoch loop on the same trajectory (:func:`bench_gym`).
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import mujoco
import mujoco.rollout
import numpy as np
import orjson
from mcap.reader import make_reader

from puppy_data.bench import bench_repeats, bench_size
from puppy_data.runfile import CHECKPOINT_TOPIC
from puppy_data.schema import EPOCH_DURATION_NS, reflex_overrides

from collect.collector import SimRunSpec, collect_run
from collect.runner import PuppySim

BENCH_GROUND = "foil"
#: Long enough that setting the model up (compiling, settling) weighs little.
BENCH_EPOCHS = 300


def raw_epochs(spec: SimRunSpec, run_file: Path, gaits: list[str]) -> tuple[mujoco.MjModel, np.ndarray, np.ndarray]:
    """The collected run's epochs as raw rollout input: the model, each epoch's start state
    (n_epochs, nstate) and hip commands as controls (n_epochs, steps per epoch, nu).

    Each epoch starts from the state the collector started it from: the
    settled start, then each epoch's logged checkpoint (after any tumble
    reset). ``gaits`` are the epochs' executed gaits, in order.
    """
    sim = PuppySim(spec.ground, seed=spec.seeds()[0])  # put down and settled, as the collector starts
    m = sim.model
    starts = [sim.state]
    with open(run_file, "rb") as f:
        for _, _, message in make_reader(f).iter_messages(topics=[CHECKPOINT_TOPIC]):
            starts.append(np.asarray(orjson.loads(message.data)["sim"]["state"]))
    targets = np.stack([sim.hip_targets(gait) for gait in gaits])
    control = np.zeros((*targets.shape[:2], m.nu))
    control[:, :, sim.puppy.hip_actuators] = targets
    return m, np.stack(starts[:len(gaits)]), control


def _raw_rollout_steps_per_s(m: mujoco.MjModel, starts: np.ndarray, control: np.ndarray) -> float:
    """Step rate of one batched ``mujoco.rollout`` call over :func:`raw_epochs`: the same physics
    as the collector's, without sampling, events, agents or files."""
    n, nstep = control.shape[:2]
    rollout = mujoco.rollout.Rollout(nthread=0)
    start = time.perf_counter()
    # No outputs: the physics alone (a run's worth of every step's state would
    # not stay in cache and make the reference slower than the collector).
    rollout.rollout([m] * n, [mujoco.MjData(m)], starts, control, skip_checks=True, nstep=nstep)
    return n * nstep / (time.perf_counter() - start)


#: Epochs per run of the speed-up benchmark, a sixth of a paper-scale run:
#: long enough that starting the worker processes (under a second: importing
#: MuJoCo and the data layer, building the models) weighs little.
SPEEDUP_EPOCHS = 1200


def bench_speedup(share: float) -> dict[str, float]:
    """``collect_speedup_2_workers``: two equal flat-ground runs (two seeds) collected one after the
    other in this process, then by two worker processes. Equal runs, so that the figure measures the
    parallel speed-up and not how unevenly the work splits."""
    from puppy_data.dataset import Dataset

    from collect.collector import collect_sim

    n = bench_size(SPEEDUP_EPOCHS, share)
    specs = [SimRunSpec(BENCH_GROUND, n, seed=seed) for seed in (0, 1)]
    elapsed = {}
    for jobs in (1, 2):
        with tempfile.TemporaryDirectory(prefix="puppy-bench-") as tmp:
            Dataset(Path(tmp) / "ds", create=True)
            start = time.perf_counter()
            collect_sim(Path(tmp) / "ds", specs, jobs=jobs, progress=False)
            elapsed[jobs] = time.perf_counter() - start
    return {"collect_speedup_2_workers": elapsed[1] / elapsed[2], "collect_speedup_epochs_per_run": n}


def bench_collect(share: float) -> dict[str, float]:
    """Collection against raw rollout on flat ground; medians over 1 or 3 repetitions."""
    from puppy_data.dataset import Dataset

    spec = SimRunSpec(BENCH_GROUND, bench_size(BENCH_EPOCHS, share), seed=0)
    ratios, realtime = [], []
    for _ in range(bench_repeats(share)):
        with tempfile.TemporaryDirectory(prefix="puppy-bench-") as tmp:
            dataset = Dataset(Path(tmp) / "ds", create=True)
            start = time.perf_counter()
            collect_run(spec, dataset.path)
            elapsed = time.perf_counter() - start
            dataset.reload()
            gaits = dataset.epochs()["gait"].tolist()
            m, starts, control = raw_epochs(spec, dataset.raw_path(spec.run_id), gaits)
        steps = control.shape[0] * control.shape[1]
        ratios.append(steps / elapsed / _raw_rollout_steps_per_s(m, starts, control))
        realtime.append(spec.n_epochs * EPOCH_DURATION_NS / 1e9 / elapsed)
    return {
        "collect_vs_rollout_ratio": statistics.median(ratios),
        "collect_realtime_factor": statistics.median(realtime),
        "collect_bench_epochs": spec.n_epochs,
    }


def bench_gym(share: float) -> dict[str, float]:
    """``gym_vs_collect_ratio``: epochs per second of ``GaitSelection.step`` over those of the
    collector's own epoch loop (:func:`~collect.runner.run_epochs` with the random agent, no file),
    through the same trajectory: the random agent's gaits of the same seed, one run after the other
    in one process, medians over 1 or 3 repetitions (target >= 0.9)."""
    from collect.agents import RandomAgent
    from collect.envs.puppy import GaitSelection
    from collect.runner import run_epochs

    spec = SimRunSpec(BENCH_GROUND, bench_size(BENCH_EPOCHS, share), seed=0)
    sim_seed, agent_seed = spec.seeds()
    ratios = []
    for _ in range(bench_repeats(share)):
        sim = PuppySim(BENCH_GROUND, seed=sim_seed)
        agent = RandomAgent(list(sim.gaits), seed=agent_seed)
        start = time.perf_counter()
        results = list(run_epochs(sim, agent, spec.n_epochs))
        loop_s = time.perf_counter() - start
        chosen = [reflex_overrides(r.events).get(r.epoch, r.gait) for r in results]
        env = GaitSelection(BENCH_GROUND, reset_noise_scale=0)  # the collector's trajectory
        env.reset(seed=spec.seed)
        actions = [env.gaits.index(g) for g in chosen]
        start = time.perf_counter()
        for action in actions:
            env.step(action)
        ratios.append(loop_s / (time.perf_counter() - start))
    return {"gym_vs_collect_ratio": statistics.median(ratios)}
