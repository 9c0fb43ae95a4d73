"""The Gymnasium environments: Gymnasium's own checks, and GaitSelection as the collector runs a run."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from collect.collector import SimRunSpec, simulate_run
from collect.envs import GAIT_SELECTION_ID, LOCOMOTION_ID
from collect.envs.puppy import GaitSelection
from puppy_data.runfile import read_run
from puppy_data.schema import SENSOR_NAMES, TRUTH_NAMES, EventKind
from puppy_models.value import epoch_values


@pytest.mark.parametrize("env_id", [GAIT_SELECTION_ID, LOCOMOTION_ID])
def test_both_environments_pass_gymnasiums_checks_and_step(env_id):
    env = gym.make(env_id, ground="foil")
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*Box observation space m(ax|in)imum value is .?infinity.*")
        check_env(env.unwrapped)
    first, _ = env.reset(seed=3)
    rewards = []
    for _ in range(5):
        observation, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(observation) and np.isfinite(reward)
        rewards.append(reward)
        if terminated:
            break
    again, _ = env.reset(seed=3)
    np.testing.assert_equal(again, first)  # a seed gives the same start


def small_arena(tmp_path):
    """A 1.6-m arena: the wall reflex takes over within a few epochs."""
    path = tmp_path / "grounds.toml"
    path.write_text("[arena]\nsize_m = 1.6\n")
    return str(path)


def test_gait_selection_reproduces_the_collectors_run_for_its_seed_and_choices(tmp_path):
    grounds = small_arena(tmp_path)
    kinds = (EventKind.TUMBLE, EventKind.REFLEX, EventKind.DISCARDED, EventKind.RESET)
    seen = set()
    for seed in range(8):  # at least three seeds, until one has tumbled (the robot seldom tumbles on foil)
        if seed >= 3 and seen == set(kinds):
            break
        spec = SimRunSpec("foil", 24, seed=seed, grounds_file=grounds)
        simulate_run(spec, tmp_path / f"run{seed}.mcap")
        run = read_run(tmp_path / f"run{seed}.mcap")
        overridden = {e.epoch: e.info["agent_gait"] for e in run.events if e.kind is EventKind.REFLEX}
        chosen = [overridden.get(e.epoch, e.gait) for e in run.epoch_starts()]
        arrays = run.epoch_arrays(SENSOR_NAMES + TRUTH_NAMES)
        values = epoch_values(run)["value"].to_numpy()
        flags = {kind: {e.epoch for e in run.events if e.kind is kind} for kind in kinds}
        seen |= {kind for kind in kinds if flags[kind]}

        env = GaitSelection("foil", grounds_file=grounds)
        env.reset(seed=seed)
        for k, gait in enumerate(chosen):
            observation, reward, _, _, info = env.step(env.gaits.index(gait))
            result = info["result"]
            for name in SENSOR_NAMES + TRUTH_NAMES:
                channel = result.sensors.get(name, result.truth.get(name))
                assert np.array_equal(channel, arrays[name][k]), (seed, k, name)
            assert reward == values[k] and info["gait"] == run.epoch_starts()[k].gait
            assert (info["tumbled"], info["reflex"], info["discarded"], info["reset"]) == \
                tuple(k in flags[kind] for kind in kinds)
    assert seen == set(kinds)  # the comparison went through the reflex and the tumble handling


def test_the_one_bit_observation_is_the_features_against_the_thresholds():
    thresholds = np.linspace(0.0, 5.0, 10)
    raw, bits = GaitSelection("rubber"), GaitSelection("rubber", observation="bits", thresholds=thresholds)
    raw.reset(seed=5)
    bits.reset(seed=5)
    for action in (3, 8, 0):
        a, *_ = raw.step(action)
        b, *_ = bits.step(action)
        assert bits.observation_space.contains(b)
        np.testing.assert_array_equal(b["features"], (a["features"] > thresholds).astype(np.int8))
    with pytest.raises(ValueError, match="thresholds"):
        GaitSelection("rubber", observation="bits")


def test_locomotion_rewards_moving_forward_and_ends_at_a_tumble():
    env = gym.make(LOCOMOTION_ID, ground="foil").unwrapped
    env.reset(seed=0)
    still = [env.step(np.zeros(4, np.float32))[1] for _ in range(50)]
    assert abs(np.mean(still)) < 0.01  # standing still earns nothing
    env.reset(seed=0)
    env.sim.put_down(0.0, 0.0, 0.0, roll=np.pi)  # on its back
    _, reward, terminated, _, info = env.step(np.zeros(4, np.float32))
    assert terminated and reward < -0.9 and info["up_z"] < 0


def test_recorded_episodes_are_runs_of_the_dataset_under_the_agents_name(tmp_path):
    from collect.envs.recording import RecordRuns
    from puppy_data.dataset import Dataset
    from puppy_models.value import EPOCH_VALUES

    env = RecordRuns(gym.make(GAIT_SELECTION_ID, ground="rubber"), tmp_path / "ds", agent="coin",
                     parameters={"p": 0.5})
    rewards = []
    for seed in (7, 7):
        env.reset(seed=seed)
        rewards.append([env.step(k % 3)[1] for k in range(6)])
    env.step(0)  # a seventh epoch in the second episode
    env.close()
    dataset = Dataset(tmp_path / "ds")
    assert env.run_ids == dataset.run_ids == ["sim-rubber-coin-s7-ep0", "sim-rubber-coin-s7-ep1"]
    runs = dataset.runs()
    assert set(runs["agent"]) == {"coin"} and runs["n_epochs"].tolist() == [6, 7]
    meta = dataset.run_meta("sim-rubber-coin-s7-ep0")
    assert meta.parameters["agent_parameters"] == {"p": 0.5} and meta.parameters["versions"]
    values = dataset.epochs(run="sim-rubber-coin-s7-ep0", derived=[EPOCH_VALUES])["value"].tolist()
    assert values == rewards[0]
    first, second = (dataset.samples(run=r).drop(columns=["run_id"]) for r in dataset.run_ids)
    assert first.equals(second.iloc[:len(first)].reset_index(drop=True))  # the same seed and actions
    assert dataset.problems() == []
