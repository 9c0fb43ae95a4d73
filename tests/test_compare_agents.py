"""Every agent against the others: rankings, time to 90%, the command."""

import json

import numpy as np
import pandas as pd
import pytest

from analyses.compare_agents import compare_agents, epochs_to_fraction
from conftest import puppy
from puppy_data.dataset import Dataset
from test_adaptation import adaptation_run


def test_epochs_to_90_is_the_first_epoch_nine_tenths_of_the_way():
    curve = pd.DataFrame({"epoch": np.arange(11), "value_smooth": np.linspace(-1.0, 0.0, 11)})
    assert epochs_to_fraction(curve, -1.0, 0.0) == 9
    assert epochs_to_fraction(curve.assign(value_smooth=curve["value_smooth"][::-1].to_numpy()), 0.0, -1.0) == 9
    assert epochs_to_fraction(curve, -0.5, -0.5) is None
    assert epochs_to_fraction(curve, -1.0, 0.5) is None  # never that far


@pytest.fixture
def agents(tmp_path):
    """A learner that speeds up, one that stays slow, and random, on foil."""
    n = 400
    dataset = Dataset(tmp_path / "ds", create=True)
    dataset.add_run(adaptation_run("sim-foil-esmc", "esmc", np.linspace(0.0, 0.25, n), ["pace"] * n, learner={}))
    dataset.add_run(adaptation_run("sim-foil-qlearning", "qlearning", np.full(n, 0.02), ["walk"] * n,
                                   learner={"kind": "q-learning"}))
    dataset.add_run(adaptation_run("sim-foil-random", "random", np.full(200, 0.1), ["pace", "walk"] * 100))
    return dataset


def test_agents_are_ranked_by_their_last_window_with_their_intervals(agents, tmp_path):
    summary, curves = compare_agents(agents, span=51, window=50, block=5, n_boot=300)
    entry = summary["grounds"]["foil"]
    assert [r["arm"] for r in entry["ranking"]] == ["esmc:per-action", "random", "qlearning"]
    assert [r["above_next"] for r in entry["ranking"]] == [True, True, None]
    assert entry["learning"] == ["esmc:per-action", "qlearning"]
    assert 300 < entry["esmc:per-action"]["epochs_to_90"] < 400  # a linear ramp smoothed: late
    assert entry["qlearning"]["epochs_to_90"] is None  # flat: nothing to cover
    result = puppy("analyze", "compare-agents", agents.path, "--out", tmp_path / "out", "--span", "51",
                   "--window", "50", "--block", "5", "--bootstrap", "200")
    assert result.returncode == 0, result.stderr
    written = json.loads((tmp_path / "out" / "compare_agents.json").read_text())
    assert [r["arm"] for r in written["grounds"]["foil"]["ranking"]][0] == "esmc:per-action"
    assert (tmp_path / "out" / "compare_agents.png").stat().st_size > 10_000
    assert "qlearning: last-window value" in result.stdout


def test_the_difference_from_the_next_arm_is_read_over_the_seeds_both_ran(tmp_path):
    # Q-learning walks a little faster than the eSMC agent on every seed (by 0.01 in value), the seeds apart.
    n, dataset = 200, Dataset(tmp_path / "ds", create=True)
    for seed, speed in enumerate((0.10, 0.15, 0.12)):
        for agent, extra in (("esmc", 0.0), ("qlearning", 0.025)):
            dataset.add_run(adaptation_run(f"sim-foil-{agent}-s{seed}", agent, np.full(n, speed + extra),
                                           ["walk"] * n, learner={"kind": agent}, seed=seed))
        dataset.add_run(adaptation_run(f"sim-foil-random-s{seed}", "random", np.full(n, 0.05), ["walk"] * n,
                                       seed=seed))
    summary, _ = compare_agents(dataset, span=51, window=50, block=5, n_boot=200)
    first, second, last = summary["grounds"]["foil"]["ranking"]
    assert (first["arm"], second["arm"], last["arm"]) == ("qlearning", "esmc:per-action", "random")
    over = first["to_next_over_seeds"]
    assert over["seeds"] == [0, 1, 2] and np.allclose(over["differences"], 0.01) and over["verdict"] == "above"
    assert last["to_next_over_seeds"] is None
    alone = Dataset(tmp_path / "one-seed", create=True)  # one seed of each: too few runs to decide
    for run_id in ("sim-foil-esmc-s0", "sim-foil-qlearning-s0", "sim-foil-random-s0"):
        alone.add_run(dataset.read_run(run_id))
    one, _ = compare_agents(alone, span=51, window=50, block=5, n_boot=200)
    assert one["grounds"]["foil"]["ranking"][0]["to_next_over_seeds"]["verdict"] == "undecided"


def test_the_arms_are_ranked_over_their_seeds_not_by_the_first(tmp_path):
    # the eSMC agent is faster on seed 0 only; Q-learning on seeds 1 and 2, and over the three
    n, dataset = 120, Dataset(tmp_path / "ds", create=True)
    for seed, (esmc, qlearning) in enumerate(((0.15, 0.10), (0.10, 0.15), (0.10, 0.15))):
        for agent, speed in (("esmc", esmc), ("qlearning", qlearning)):
            dataset.add_run(adaptation_run(f"sim-foil-{agent}-s{seed}", agent, np.full(n, speed), ["walk"] * n,
                                           learner={"kind": agent}, seed=seed))
    summary, _ = compare_agents(dataset, span=31, window=30, block=5, n_boot=100)
    first, second = summary["grounds"]["foil"]["ranking"]
    assert (first["arm"], second["arm"]) == ("qlearning", "esmc:per-action")
    assert first["last_mean_over_seeds"] == pytest.approx(0.1 * (0.40 / 3) / 0.25 - 0.5)
    assert first["last_mean_value"] < second["last_mean_value"]  # the first seed alone says otherwise


def test_the_figure_takes_more_arms_than_a_palette_has_colours(tmp_path):
    # a hyper-parameter search puts a dozen arms on one ground
    from analyses.figures import plot_agents

    arms = [f"qlearning:alpha{k}" for k in range(12)]
    curve = pd.DataFrame({"epoch": np.arange(5), "value_smooth": np.linspace(-0.4, -0.2, 5)})
    summary = {"grounds": {"foil": {arm: {"last_mean_value": -0.2, "last_ci95": [-0.21, -0.19]} for arm in arms}}}
    plot_agents(summary, {"foil": dict.fromkeys(arms, curve)}, tmp_path / "many.png")
    assert (tmp_path / "many.png").stat().st_size > 10_000


def test_the_command_takes_some_agents_and_grounds_and_names_what_is_not_there(agents, tmp_path):
    common = ("--span", "51", "--window", "50", "--block", "5", "--bootstrap", "100")
    result = puppy("analyze", "compare-agents", agents.path, "--out", tmp_path / "out", "--agents", "esmc,random",
                   "--grounds", "foil", *common)
    assert result.returncode == 0, result.stderr
    written = json.loads((tmp_path / "out" / "compare_agents.json").read_text())
    assert [r["arm"] for r in written["grounds"]["foil"]["ranking"]] == ["esmc:per-action", "random"]
    # an arm, not only an agent: one reading of the eSMC agent
    result = puppy("analyze", "compare-agents", agents.path, "--out", tmp_path / "arm", "--agents",
                   "esmc:per-action,qlearning", *common)
    assert result.returncode == 0, result.stderr
    written = json.loads((tmp_path / "arm" / "compare_agents.json").read_text())
    assert [r["arm"] for r in written["grounds"]["foil"]["ranking"]] == ["esmc:per-action", "qlearning"]
    present = "its agents: esmc, qlearning, random (arms: esmc:per-action, qlearning, random)"
    for option, names, message in (("--agents", "esmc,dqn", f"no run of agent or arm dqn; {present}"),
                                   ("--agents", "esmc:per-context",
                                    f"no run of agent or arm esmc:per-context; {present}"),
                                   ("--grounds", "rubber", "no run on rubber; its grounds: foil")):
        for study in ("compare-agents", "adaptation"):
            result = puppy("analyze", study, agents.path, "--out", tmp_path / "bad", option, names, *common)
            assert result.returncode != 0
            assert result.stderr.strip() == f"puppy: error: {agents.path}: {message}"
    assert not (tmp_path / "bad").exists()


def test_an_agent_of_ones_own_recorded_through_gymnasium_is_compared_with_the_papers(tmp_path):
    """The documented workflow: record an agent with RecordRuns, collect the paper's random runs, compare."""
    import gymnasium as gym

    from collect.collector import SimRunSpec, collect_run
    from collect.envs import GAIT_SELECTION_ID
    from collect.envs.recording import RecordRuns

    path, n = tmp_path / "ds", 60
    Dataset(path, create=True)
    collect_run(SimRunSpec("foil", n, seed=0), path)  # the paper's random gait selection
    env = RecordRuns(gym.make(GAIT_SELECTION_ID, ground="foil"), path, agent="always-bound")
    env.reset(seed=0)
    bound = env.unwrapped.gaits.index("bound_forwards")
    for _ in range(n):
        env.step(bound)
    env.close()
    out = tmp_path / "out"
    done = puppy("analyze", "compare-agents", path, "--out", out, "--agents", "always-bound,random",
                 "--span", "20", "--window", "30", "--bootstrap", "200")
    assert done.returncode == 0, done.stderr
    ranking = json.loads((out / "compare_agents.json").read_text())["grounds"]["foil"]["ranking"]
    assert sorted(r["arm"] for r in ranking) == ["always-bound", "random"]
    assert ranking[0]["to_next"] is not None and ranking[1]["to_next"] is None
