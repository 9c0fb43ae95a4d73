"""The eSMC agent: learning from epochs, the paper's action selection (Section 3.4), and the closed loop."""

import numpy as np
import orjson
import pytest

from collect.agents import ESMC_MODEL_ATTACHMENT
from collect.collector import SimRunSpec, collect_run
from conftest import puppy
from puppy_data.dataset import Dataset
from puppy_data.schema import EventKind
from puppy_models.esmc import EsmcModel
from puppy_models.esmc.learner import EsmcLearner, replay_epochs
from puppy_models.features import EPOCH_FEATURES
from puppy_models.value import EPOCH_VALUES

LOW = np.zeros(10)
HIGH = np.ones(10)
GAITS = ("a", "b", "c")


def calibrated(seed=0, gaits=GAITS):
    """A learner whose thresholds are 0.5 (calibrated on one LOW and one HIGH epoch) and whose
    history is [a, b] (values -0.3, -0.2), both with observation bits 0."""
    learner = EsmcLearner(gaits, seed=seed, calibration_epochs=2)
    learner.observe("a", LOW, -0.3)
    learner.observe("b", HIGH - 1, -0.2)
    assert learner.calibrated and np.allclose(learner.quantizer_.thresholds_, 0.0)
    return learner


def test_calibration_walks_random_gaits_then_learns_every_usable_epoch_it_saw():
    learner = EsmcLearner(GAITS, seed=0, calibration_epochs=3)
    assert learner.decide().source == dict.fromkeys(GAITS, "calibrating")
    learner.observe("a", LOW, -0.3)
    learner.observe("b", HIGH, None, discarded=True)  # not usable: not counted
    learner.observe("c", HIGH, -0.1)
    assert not learner.calibrated and learner.model_.n_contexts() == 0  # nothing learned yet
    learner.observe("a", 0.5 * HIGH, -0.2)
    assert learner.calibrated
    assert np.allclose(learner.quantizer_.thresholds_, 0.5)  # the median of 0, 1 and 0.5
    assert learner.model_.n_updates_ == 3
    # the discarded epoch broke the history: only "a" (epoch 3) and "c" follow each other
    assert [ao.gait for ao in learner.model_.history_] == ["c", "a"]
    assert all(s != "calibrating" for s in learner.decide().source.values())


@pytest.mark.parametrize("max_history", [-1, 101, 2.0])
def test_a_bad_history_length_is_refused_at_once_not_when_calibration_ends(max_history):
    with pytest.raises(ValueError, match="max_history must be"):
        EsmcLearner(GAITS, max_history=max_history)


def test_discarded_epochs_are_not_learned_and_break_the_history_and_a_reset_starts_a_new_one():
    learner = calibrated()
    n = learner.model_.n_updates_
    learner.observe("c", LOW, -1.2, discarded=True)
    assert learner.model_.n_updates_ == n
    learner.observe("a", LOW, -0.1)
    assert [ao.gait for ao in learner.model_.history_] == ["a"]
    learner.observe("b", LOW, -0.1, reset=True)
    assert [ao.gait for ao in learner.model_.history_] == ["b"]


def test_after_a_tumble_the_decisions_at_the_ends_of_the_discarded_epochs_have_no_context():
    learner = calibrated()
    learner.observe("a", LOW, -1.3)  # tumbles: learned after (a, b), and decided on in its context
    assert learner.decide().source == {"a": "last", "b": "h0", "c": "random"}
    for flags in ({"reset": True, "discarded": True}, {"discarded": True}):
        learner.observe("c", LOW, -0.2, **flags)
        # the history still ends with the tumbled epoch, before the break: it is no context now
        assert [ao.gait for ao in learner.model_.history_] == ["a", "b", "a"]
        assert learner.decide().source == dict.fromkeys(GAITS, "random")
    learner.observe("b", LOW, -0.2)  # usable again: it starts the new history
    assert learner.decide().source == {"a": "h0", "b": "last", "c": "random"}


def test_expected_values_recorded_last_and_random():
    learner = calibrated()
    learner.observe("a", LOW, -0.4)  # history a, b, a: after (a) came b with -0.2
    d = learner.decide()
    assert d.expected["b"] == pytest.approx(-0.2) and d.source["b"] == "h0"
    assert d.expected["a"] == pytest.approx(-0.4) and d.source["a"] == "last"  # untried after (a)
    assert d.source["c"] == "random" and -1.5 <= d.expected["c"] <= 0.0


def test_the_longest_matching_history_is_preferred():
    learner = calibrated()  # after (a) came b: -0.2
    learner.observe("c", LOW, -0.5, reset=True)
    learner.observe("a", LOW, -0.5)
    learner.observe("b", LOW, -0.1)  # after (c, a) b gave -0.1; after (a) b now averages -0.15
    learner.observe("a", LOW, -0.5, reset=True)
    learner.observe("b", LOW, -0.9)  # after (a) b now averages -0.4
    learner.observe("c", LOW, -0.5, reset=True)
    learner.observe("a", LOW, -0.5)  # context (c, a) again
    d = learner.decide()
    assert d.source["b"] == "h1" and d.expected["b"] == pytest.approx(-0.1)
    assert learner.model_.expected_values(actions=["b"])["b"].h == 1
    learner.observe("c", LOW, -0.5, reset=True)
    learner.observe("a", LOW, -0.5, reset=True)  # only (a) now
    assert learner.decide().expected["b"] == pytest.approx(-0.4)


def decisions(learner, n):
    state = learner.rng_state
    out = [learner.decide() for _ in range(n)]
    learner.rng_state = state
    return out


def test_the_best_action_runs_with_probability_v_plus_one_else_another_one():
    learner = calibrated(gaits=("a", "b", "c", "d", "e"))
    learner.observe("a", LOW, -0.4)  # b: -0.2 recorded, a: -0.4 last, c, d, e random
    many = decisions(learner, 4000)
    for d in many:
        assert d.best == max(d.expected, key=d.expected.get)
        assert d.p_best == pytest.approx(min(max(d.expected[d.best] + 1, 0), 1))
        assert d.explored == (d.gait != d.best)
    with_b = [d for d in many if d.best == "b"]
    share = np.mean([d.gait == "b" for d in with_b])
    assert len(with_b) > 1500 and abs(share - 0.8) < 0.04
    # explored choices spread over the other actions
    others = [d.gait for d in with_b if d.explored]
    assert set(others) == {"a", "c", "d", "e"}


@pytest.mark.parametrize("value, always", [(0.0, True), (-1.0, False), (-1.4, False)])
def test_a_perfect_action_is_always_kept_and_one_of_value_minus_one_never(value, always):
    learner = EsmcLearner(("a", "b"), seed=0, calibration_epochs=2)
    learner.observe("a", LOW, -0.3)
    learner.observe("b", HIGH - 1, -1.5)  # after (a) came b, with -1.5
    learner.observe("a", LOW, value, reset=True)  # a alone in the history; a is untried after (a)
    for d in decisions(learner, 200):
        assert d.source == {"a": "last", "b": "h0"} and d.best == "a"
        assert (d.gait == "a") == always


def test_the_same_seed_gives_the_same_choices():
    a, b = calibrated(seed=4), calibrated(seed=4)
    assert [d.gait for d in decisions(a, 50)] == [d.gait for d in decisions(b, 50)]
    assert [d.gait for d in decisions(a, 50)] != [d.gait for d in decisions(calibrated(seed=5), 50)]


@pytest.mark.parametrize("selection, source_c", [("per-context", "random"), ("per-action", "h0")])
def test_the_two_readings_differ_in_what_a_longer_context_leaves_untried(selection, source_c):
    learner = EsmcLearner(GAITS, seed=0, calibration_epochs=2, selection=selection)
    learner.observe("a", LOW, -0.3)
    learner.observe("c", HIGH - 1, -0.2)  # after (a) came c
    learner.observe("b", LOW, -0.5, reset=True)
    learner.observe("a", LOW, -0.5)
    learner.observe("b", LOW, -0.1)  # after (b, a) came b
    learner.observe("b", LOW, -0.5, reset=True)
    learner.observe("a", LOW, -0.5)  # context (b, a) again: it knows b; (a) alone also knows c
    d = learner.decide()
    assert d.source["b"] == "h1" and d.source["a"] == "last"
    assert d.source["c"] == source_c
    assert learner.get_params()["selection"] == selection


@pytest.fixture(scope="module")
def closed_loop(tmp_path_factory):
    dataset = Dataset(tmp_path_factory.mktemp("esmc") / "ds", create=True)
    spec = SimRunSpec("foil", 70, seed=2, agent="esmc", options={"calibration_epochs": 25})
    run_id, added = collect_run(spec, dataset.path)
    assert added
    dataset.reload()
    return dataset, run_id


def test_replaying_the_logged_run_rebuilds_exactly_the_model_the_agent_held(closed_loop):
    dataset, run_id = closed_loop
    held = EsmcModel.from_dict(orjson.loads(dataset.attachments(run_id)[ESMC_MODEL_ATTACHMENT]))
    params = dataset.run_meta(run_id).parameters["learner"]
    learner = EsmcLearner(params["gaits"], seed=params["seed"], max_history=params["max_history"],
                          calibration_epochs=params["calibration_epochs"], value_range=tuple(params["value_range"]),
                          selection=params["selection"])
    replayed = replay_epochs(learner, dataset.epochs(run=run_id, derived=[EPOCH_VALUES, EPOCH_FEATURES])).model_
    # enough learning for the replay to mean something: 70 epochs less the
    # tumbles and the epochs discarded after them, which teach nothing
    assert held.n_updates_ >= 40
    assert replayed.state_equal(held) and replayed.to_dict() == held.to_dict()


def test_the_run_logs_every_decision_with_the_value_the_dataset_derives(closed_loop):
    dataset, run_id = closed_loop
    run = dataset.read_run(run_id)
    epochs = dataset.epochs(run=run_id, derived=[EPOCH_VALUES]).set_index("epoch")
    decisions_ = {e.epoch: e.info for e in run.events if e.kind is EventKind.DECISION}
    assert sorted(decisions_) == list(range(70))
    assert np.array_equal([decisions_[k]["value"] for k in range(70)], epochs["value"].to_numpy())
    overridden = {e.epoch: e.info["agent_gait"] for e in run.events if e.kind is EventKind.REFLEX}
    for k in range(69):
        assert overridden.get(k + 1, epochs.loc[k + 1, "gait"]) == decisions_[k]["gait"]
    sources = [set(decisions_[k]["source"].values()) for k in range(70)]
    assert sources[0] == {"calibrating"} and sources[-1] <= {"h0", "h1", "h2", "h3", "h4", "last", "random"}
    assert all(-1.5 <= v <= 0 for v in decisions_[69]["expected"].values())


def test_collect_sim_runs_the_esmc_agent_from_the_command_line(tmp_path):
    result = puppy("collect", "sim", "--ground", "foil", "--agent", "esmc", "--epochs", "12",
                   "--calibration-epochs", "5", "--quiet", "--out", tmp_path / "ds")
    assert result.returncode == 0, result.stderr
    assert "sim-foil-esmc-s0-e12-c5-per-context" in result.stdout
    wrong = puppy("collect", "sim", "--ground", "foil", "--epochs", "3", "--calibration-epochs", "5",
                  "--out", tmp_path / "ds2")
    assert wrong.returncode != 0 and len(wrong.stderr.strip().splitlines()) == 1
    assert "--agent esmc" in wrong.stderr
    for flags, message in ((("--selection", "per-action"), "--selection applies to --agent esmc or esmc-aware only"),
                           (("--agent", "esmc", "--random-values=0,-1"), "expected LOW,HIGH"),
                           (("--agent", "esmc", "--random-values=a"), "expected LOW,HIGH"),
                           (("--agent", "ucb", "--option", "c"), "--option 'c': write NAME=VALUE"),
                           (("--agent", "ucb", "--option", "c=1", "--option", "c=2"), "--option c: given twice"),
                           (("--agent", "ucb", "--grid", "c=1,2", "--option", "c=2"), "--grid c: given twice"),
                           (("--agent", "ucb", "--grid", "c=1,-2"), "c must be >= 0, got -2"),
                           (("--agent", "ucb", "--option", "calibration_epochs=2.5"),
                            "option calibration_epochs takes a whole number, got 2.5"),
                           (("--agent", "ucb", "--option", "c=high"), "option c takes a number, got 'high'")):
        wrong = puppy("collect", "sim", "--ground", "foil", "--epochs", "3", *flags, "--out", tmp_path / "ds2")
        assert wrong.returncode != 0 and len(wrong.stderr.strip().splitlines()) == 1 and message in wrong.stderr
    other = puppy("collect", "sim", "--ground", "foil", "--agent", "esmc", "--epochs", "12", "--calibration-epochs",
                  "5", "--selection", "per-action", "--random-values=-1,0", "--quiet", "--out", tmp_path / "ds")
    assert other.returncode == 0, other.stderr
    assert "sim-foil-esmc-s0-e12-c5-per-action-rv-1.0_0.0" in other.stdout
    learner = Dataset(tmp_path / "ds").run_meta("sim-foil-esmc-s0-e12-c5-per-action-rv-1.0_0.0").parameters["learner"]
    assert learner["selection"] == "per-action" and learner["value_range"] == [-1.0, 0.0]
    shorter = puppy("collect", "sim", "--ground", "foil", "--agent", "esmc", "--epochs", "12", "--calibration-epochs",
                    "5", "--option", "max_history=1", "--quiet", "--out", tmp_path / "ds")
    assert shorter.returncode == 0, shorter.stderr
    assert Dataset(tmp_path / "ds").run_meta("sim-foil-esmc-s0-e12-c5-per-context-h1").parameters["learner"][
        "max_history"] == 1
    tuned = puppy("collect", "sim", "--ground", "foil", "--agent", "ucb", "--epochs", "3", "--option", "c=0.5",
                  "--option", "calibration_epochs=2", "--quiet", "--out", tmp_path / "ds")
    assert tuned.returncode == 0, tuned.stderr
    assert Dataset(tmp_path / "ds").run_meta("sim-foil-ucb-s0-e3-c2-c0.5").parameters["learner"]["c"] == 0.5
    grid = puppy("collect", "sim", "--ground", "foil", "--agent", "qlearning", "--epochs", "3", "--grid",
                 "alpha=0.1,0.5", "--grid", "epsilon=0,0.2", "--jobs", "2", "--quiet", "--out", tmp_path / "grid")
    ids = "sim-foil-qlearning-s0-e3-alpha{}-gamma0.05-epsilon{}"
    assert grid.returncode == 0, grid.stderr
    assert sorted(Dataset(tmp_path / "grid").runs()["run_id"]) == [
        ids.format(a, e) for a in ("0.1", "0.5") for e in ("0", "0.2")]
