"""The deep-RL baseline: stable-baselines3's DQN as a learner, as the collector's agent, and driving GaitSelection."""

import importlib.util
import io
import re
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

from collect.collector import SimRunSpec, collect_run
from puppy_data.dataset import Dataset
from puppy_data.schema import EventKind
from puppy_models.dqn import DqnLearner
from puppy_models.esmc import EsmcError

# found, not imported: importing torch at collection cost every worker seconds before any test ran
pytestmark = pytest.mark.skipif(importlib.util.find_spec("stable_baselines3") is None,
                                reason="the rl extra (scripts/setup test installs it)")

GAITS = ("a", "b", "c")
MEANS = {"a": -0.5, "b": -0.1, "c": -0.9}  # a bandit: b is best


def bandit(learner: DqnLearner, n: int, seed: int = 0) -> list[str]:
    """Feed ``n`` epochs of the bandit to ``learner``; return the gaits it chose."""
    rng = np.random.default_rng(seed)
    chosen, gait = [], learner.decide().gait
    for _ in range(n):
        chosen.append(gait)
        learner.observe(gait, rng.normal(size=10), MEANS[gait] + 0.02 * rng.normal())
        gait = learner.decide().gait
    return chosen


def small(seed: int) -> DqnLearner:
    return DqnLearner(GAITS, seed=seed, learning_starts=50, target_update_interval=100, horizon_epochs=1000,
                      learning_rate=1e-3)


@pytest.mark.parametrize("seed", [1, 2])
def test_the_dqn_learns_to_prefer_the_better_gait_of_a_bandit(seed):
    chosen = bandit(small(seed), 700, seed)
    assert len(set(chosen[:50])) == 3  # random while learning has not started
    assert np.mean([g == "b" for g in chosen[-200:]]) > 0.8  # epsilon is 0.05 by then


def test_the_same_seed_and_epochs_give_the_same_choices_whatever_else_draws_in_the_process():
    alone = bandit(small(3), 200)
    np.random.seed(11)
    expected_draw = np.random.RandomState(11).rand()
    streams = [(small(3), np.random.default_rng(0)), (small(4), np.random.default_rng(1))]
    gaits = [learner.decide().gait for learner, _ in streams]
    interleaved = []
    for _ in range(200):  # two learners stepped in turn share the process's global generators
        for k, (learner, rng) in enumerate(streams):
            if k == 0:
                interleaved.append(gaits[k])
            learner.observe(gaits[k], rng.normal(size=10), MEANS[gaits[k]] + 0.02 * rng.normal())
            gaits[k] = learner.decide().gait
    assert interleaved == alone
    assert np.random.rand() == expected_draw  # the caller's global generator is untouched


def test_learning_writes_no_log_directory(tmp_path, monkeypatch):
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # where stable-baselines3's default logger writes
    bandit(small(1), 60)  # past learning_starts, so it trains and records
    assert list(tmp_path.iterdir()) == []


def test_bad_parameters_and_a_missing_extra_are_one_clear_error(monkeypatch):
    with pytest.raises(EsmcError, match="gamma < 1"):
        DqnLearner(GAITS, gamma=1.0)
    with pytest.raises(ValueError, match="takes a whole number"):
        SimRunSpec("foil", 3, seed=0, agent="dqn", options={"hidden_units": 6.5})
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "torch" else real(name, *a))
    with pytest.raises(ValueError, match=r"optional extra rl \(pip install 'puppy-smc\[rl\]'\); torch cannot"):
        SimRunSpec("foil", 3, seed=0, agent="dqn")


def test_the_dqn_agent_collects_a_run_with_its_decisions_and_its_network(tmp_path, monkeypatch):
    from importlib.metadata import version

    import collect.collector
    from collect.agents import DQN_POLICY_ATTACHMENT
    from puppy_data.errors import DatasetError

    spec = SimRunSpec("foil", 24, seed=1, agent="dqn", options={"learning_starts": 8, "target_update_interval": 4})
    run_id, added = collect_run(spec, Dataset(tmp_path / "ds", create=True).path)
    assert added
    assert run_id == "sim-foil-dqn-s1-e24-learning_rate0.0001-gamma0.9-target_update_interval4-learning_starts8"
    dataset = Dataset(tmp_path / "ds")
    learner = dataset.run_meta(run_id).parameters["learner"]
    assert learner["kind"] == "dqn" and learner["learning_starts"] == 8 and learner["gamma"] == 0.9
    run = dataset.read_run(run_id)
    decisions = [e.info for e in run.events if e.kind is EventKind.DECISION]
    assert len(decisions) == 24
    assert [set(d["source"].values()) for d in decisions[:7]] == [{"calibrating"}] * 7
    assert {v for d in decisions[8:] for v in d["source"].values()} == {"dqn"}
    # epsilon decays over a tenth of the 30,000-epoch horizon, whatever the run's length: still near 1
    assert all(0 <= d["p_best"] < 0.01 for d in decisions[8:])
    import stable_baselines3 as sb3

    model = sb3.DQN.load(io.BytesIO(dataset.attachments(run_id)[DQN_POLICY_ATTACHMENT]), device="cpu")
    observation = {"features": np.zeros((1, 10)), "gait": np.array([0])}
    assert 0 <= int(model.predict(observation, deterministic=True)[0][0]) < len(learner["gaits"])
    # the releases that chose its gaits are recorded beside the simulator's, and held to as theirs are
    versions = dataset.run_meta(run_id).parameters["versions"]
    assert versions["torch"] == version("torch") and versions["stable-baselines3"] == version("stable-baselines3")
    assert collect_run(spec, dataset.path) == (run_id, False)
    real = collect.collector._versions
    monkeypatch.setattr(collect.collector, "_versions", lambda packages=(): {**real(packages), "torch": "1.0"})
    with pytest.raises(DatasetError, match=f"run {run_id} already in the dataset was simulated under torch "
                                           f"{re.escape(version('torch'))}, this environment has torch 1.0"):
        collect_run(spec, dataset.path)


def test_stable_baselines3_drives_gait_selection_and_its_run_is_recorded(tmp_path, monkeypatch):
    import stable_baselines3 as sb3

    from collect.envs import GAIT_SELECTION_ID
    from collect.envs.recording import RecordRuns

    env = RecordRuns(gym.make(GAIT_SELECTION_ID, ground="cardboard", max_episode_steps=12), tmp_path / "ds",
                     agent="sb3-dqn")
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path / "sb3"))  # its default logger's directory, not the system's
    model = sb3.DQN("MultiInputPolicy", env, learning_starts=4, train_freq=2, seed=0, device="cpu")
    model.learn(12)
    env.close()
    runs = Dataset(tmp_path / "ds").runs()
    assert list(runs["agent"]) == ["sb3-dqn"] and list(runs["n_epochs"]) == [12]


def test_the_registry_loads_no_pytorch_until_a_dqn_is_built():
    code = ("import sys, collect.agents, collect.collector; assert 'torch' not in sys.modules; "
            "collect.collector.SimRunSpec('foil', 3, seed=0, agent='dqn'); assert 'torch' not in sys.modules")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).returncode == 0
