"""Online ground recognition: the forward filter, its files, the ground-aware learner and `puppy analyze recognize`."""

import itertools
import json

import numpy as np
import pandas as pd
import pytest

from analyses.recognition import crossing_latencies
from puppy_models.esmc.aware import GroundAwareEsmcLearner
from puppy_models.esmc.model import EsmcError
from puppy_models.features import FEATURE_NAMES
from puppy_models.recognition import GroundRecognizer

from conftest import assert_one_line_error, puppy, recognizer_epochs


@pytest.fixture(scope="module")
def epochs():
    return recognizer_epochs(("foil", "rubber", "cardboard"), n_epochs=15)


@pytest.fixture(scope="module")
def fitted(epochs):
    return GroundRecognizer(switch_rate=0.2, max_history=2).fit(epochs)


def brute_force_posterior(rec, aos, breaks):
    """P(ground at the last epoch | all pairs), summing over every path of grounds (no filter)."""
    n, grounds = len(aos), rec.grounds_
    stay, move = 1 - rec.switch_rate, rec.switch_rate / (len(grounds) - 1)
    total = np.zeros(len(grounds))
    for path in itertools.product(range(len(grounds)), repeat=n):
        p = 1.0 / len(grounds)
        history = ()
        for t, (ao, g) in enumerate(zip(aos, path)):
            if t:
                p *= stay if g == path[t - 1] else move
            if breaks[t]:
                history = ()
            p *= np.exp(rec.smoothed_[g].log_prob(ao, history))
            history = (*history, ao)[-(rec.max_history + 1):]
        total[path[-1]] += p
    return total / total.sum()


def test_the_filter_gives_the_hidden_markov_models_exact_posterior(epochs, fitted):
    run = epochs[epochs["run_id"] == "rubber-run"].sort_values("epoch").head(6)
    features = run[list(FEATURE_NAMES)].to_numpy()
    aos = fitted._pairs(run["gait"].tolist(), features)
    tracker = fitted.filter()
    for t in range(len(run)):
        got = tracker.observe(run["gait"].iloc[t], features[t], reset=bool(run["reset"].iloc[t]))
        np.testing.assert_allclose(got, brute_force_posterior(fitted, aos[:t + 1], run["reset"].to_numpy()[:t + 1]),
                                   rtol=1e-9)
    # the offline table gives the same, run by run, whatever the row order
    shuffled = epochs.sample(frac=1.0, random_state=0)
    proba = fitted.predict_proba(shuffled)
    again = fitted.predict_proba(shuffled.sort_values(["run_id", "epoch"]))
    np.testing.assert_allclose(proba[np.argsort(shuffled.index)], again[np.argsort(
        shuffled.sort_values(["run_id", "epoch"]).index)])


def test_without_switches_the_posterior_is_the_sequence_likelihood_classifier(epochs):
    rec = GroundRecognizer(switch_rate=0.0).fit(epochs)
    run = epochs[epochs["run_id"] == "foil-run"].sort_values("epoch").head(4)
    run = run.assign(reset=False, discarded=False)
    aos = tuple(rec._pairs(run["gait"].tolist(), run[list(FEATURE_NAMES)].to_numpy()))
    log_lik = np.array([m.log_likelihood(aos) for m in rec.smoothed_])
    expected = np.exp(log_lik - log_lik.max())
    np.testing.assert_allclose(rec.predict_proba(run)[-1], expected / expected.sum(), rtol=1e-9)


def test_a_discarded_epoch_only_moves_the_belief_through_the_prior(fitted, epochs):
    row = epochs.iloc[0]
    tracker = fitted.filter()
    before = tracker.observe(row["gait"], row[list(FEATURE_NAMES)].to_numpy(float))
    after = tracker.observe(row["gait"], row[list(FEATURE_NAMES)].to_numpy(float), discarded=True)
    n = len(fitted.grounds_)
    stay, move = 1 - fitted.switch_rate, fitted.switch_rate / (n - 1)
    np.testing.assert_allclose(after, before * stay + (1 - before) * move)
    assert tracker.history_ == ()


def test_the_recognizer_file_round_trips_and_a_bad_one_is_one_line(tmp_path, fitted, epochs):
    path = fitted.save(tmp_path / "rec.json.gz")
    loaded = GroundRecognizer.load(path)
    np.testing.assert_array_equal(loaded.predict_proba(epochs), fitted.predict_proba(epochs))
    assert loaded.get_params() == fitted.get_params() and loaded.trained_on_ == fitted.trained_on_
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "puppy-ground-recognizer", "format_version": 1, "params": {}}))
    with pytest.raises(EsmcError, match="broken recognizer file"):
        GroundRecognizer.load(bad)
    from puppy_data.dataset import Dataset

    Dataset(tmp_path / "ds", create=True)
    assert_one_line_error(puppy("analyze", "recognize", tmp_path / "ds", "--models", bad, "--out", tmp_path / "o"),
                          bad, "broken recognizer file")
    assert not (tmp_path / "o").exists()


def test_fitting_needs_two_grounds_and_a_valid_switch_rate(epochs):
    with pytest.raises(EsmcError, match="recognition needs at least two"):
        GroundRecognizer().fit(epochs[epochs["ground"] == "foil"])
    with pytest.raises(EsmcError, match="switch_rate must lie in"):
        GroundRecognizer(switch_rate=1.0).fit(epochs)


def test_the_aware_learner_learns_each_epoch_into_the_model_of_the_ground_it_believes(fitted, epochs):
    from puppy_models.esmc.model import AO, EsmcModel

    # cardboard, then foil, then rubber, 15 epochs each: the belief moves during the calibration (20 epochs,
    # whose pairs are learned when it ends) and after it
    stream = epochs.sort_values(["ground", "epoch"])
    learner = GroundAwareEsmcLearner(("bound_forwards", "crawl", "pace", "walk"), fitted, seed=1,
                                     calibration_epochs=20)
    tracker = fitted.filter()
    log = []  # per usable epoch: the belief after it, its gait, features and value
    for k, row in enumerate(stream.itertuples()):
        x = np.array([getattr(row, f) for f in FEATURE_NAMES])
        value = -0.1 * (k % 7)
        tracker.observe(row.gait, x, reset=row.reset, discarded=row.discarded)
        learner.observe(row.gait, x, value, reset=row.reset, discarded=row.discarded)
        assert learner.model_ is learner.models_[tracker.ground]  # decisions come from the believed ground
        log.append((tracker.ground, row.gait, x, value))
        learner.decide()
    beliefs = [b for b, *_ in log]
    assert len(set(beliefs[:20])) > 1 and len(set(beliefs[20:])) > 1
    # each ground's model is an eSMC model fed the pairs believed there, a new history at each change of belief
    expected = {g: EsmcModel(max_history=4) for g in fitted.grounds_}
    last = None
    for belief, gait, x, value in log:
        bits = int((x > learner.quantizer_.thresholds_).astype(np.int64) @ (1 << np.arange(len(x))))
        if belief != last:
            expected[belief].reset_history()
        expected[belief].update(AO(gait, bits), value)
        last = belief
    for g in fitted.grounds_:
        assert learner.models_[g].to_dict() == expected[g].to_dict(), g


def test_crossings_are_caught_when_the_recognised_ground_first_matches():
    table = pd.DataFrame({"run_id": "r", "epoch": range(9),
                          "ground_under": ["a", "a", "b", "b", "b", "a", "a", "c", "c"],
                          "recognised":   ["a", "a", "a", "a", "b", "b", "b", "a", "a"]})
    got = crossing_latencies(table)
    assert got[["epoch", "from", "to"]].values.tolist() == [[2, "a", "b"], [5, "b", "a"], [7, "a", "c"]]
    np.testing.assert_array_equal(got["latency_epochs"], [2.0, np.nan, np.nan])
    assert got["stay_epochs"].tolist() == [3, 2, 2]


STRIPES = """
[arena]
size_m = 4.0
wall_height_m = 0.3
wall_thickness_m = 0.1
wall_friction = 1.0

[arenas.stripes]
tile_m = 1.0
tiles = [
    ["foil", "rubber", "foil", "rubber"],
    ["foil", "rubber", "foil", "rubber"],
    ["foil", "rubber", "foil", "rubber"],
    ["foil", "rubber", "foil", "rubber"],
]
"""


def test_puppy_analyze_recognize_writes_posteriors_scores_and_the_path(tmp_path):
    grounds = tmp_path / "stripes.toml"
    grounds.write_text(STRIPES)
    for args in (("--ground", "foil,rubber", "--epochs", "40"),
                 ("--arena", "stripes", "--grounds", grounds, "--epochs", "30")):
        result = puppy("collect", "sim", *args, "--out", tmp_path / "ds", "--quiet", "--jobs", "2")
        assert result.returncode == 0, result.stderr
    from analyses.studies.classify import study_runs
    from puppy_data.dataset import Dataset

    studied, _ = study_runs(Dataset(tmp_path / "ds"), "random", None)  # classify: an arena is no ground class
    assert set(studied["ground"]) == {"foil", "rubber"}
    out = tmp_path / "out"
    result = puppy("analyze", "recognize", tmp_path / "ds", "--models", tmp_path / "ds", "--out", out)
    assert result.returncode == 0, result.stderr
    assert "accuracy" in result.stdout
    summary = json.loads((out / "recognition.json").read_text())
    posteriors = pd.read_parquet(out / "posteriors.parquet")
    assert set(posteriors["run_id"]) == {"sim-stripes-random-s0-e30"}  # the one-ground runs trained it
    assert summary["recognizer"]["trained_on"]["runs"] == ["sim-foil-random-s0-e40", "sim-rubber-random-s0-e40"]
    np.testing.assert_allclose(posteriors[["p_foil", "p_rubber"]].sum(axis=1), 1.0)
    usable = posteriors[posteriors["usable"]]
    assert summary["n_usable"] == len(usable) == sum(sum(r.values()) for r in summary["confusion"].values())
    assert summary["accuracy"] == pytest.approx((usable["ground_under"] == usable["recognised"]).mean())
    crossings = pd.read_csv(out / "crossings.csv")
    assert len(crossings) == summary["crossings"]["n"] == (posteriors["ground_under"].ne(
        posteriors["ground_under"].shift()).sum() - 1)
    assert (out / "path_sim-stripes-random-s0-e30.png").stat().st_size > 10_000
    # the written recognizer gives the same posteriors again, of the run named (a list as --agents takes one)
    again = puppy("analyze", "recognize", tmp_path / "ds", "--models", out / "recognizer.json.gz", "--out",
                  tmp_path / "again", "--runs", " sim-stripes-random-s0-e30, ")
    assert again.returncode == 0, again.stderr
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "again" / "posteriors.parquet"), posteriors)


def test_the_ground_aware_study_pairs_the_agents_by_seed(tmp_path, recognizer_file):
    from analyses.ground_aware import ground_aware_study
    from puppy_data.dataset import Dataset
    from puppy_models.value import EPOCH_VALUES

    grounds = tmp_path / "stripes.toml"
    grounds.write_text(STRIPES)
    common = ("--arena", "stripes", "--grounds", grounds, "--epochs", "24", "--calibration-epochs", "6",
              "--out", tmp_path / "ds", "--quiet", "--jobs", "2")
    for seed in ("0", "1"):
        for agent in (("--agent", "esmc"), ("--agent", "esmc-aware", "--option", f"recognizer={recognizer_file}")):
            result = puppy("collect", "sim", *common, *agent, "--seed", seed)
            assert result.returncode == 0, result.stderr
    dataset = Dataset(tmp_path / "ds")
    summary, tables = ground_aware_study(dataset, window=8, last=8, n_boot=200)
    entry = summary["arenas"]["stripes"]
    assert [p["seed"] for p in entry["pairs"]] == [0, 1]
    for pair, diff in zip(entry["pairs"], entry["last"]["per_seed"]):
        means = []
        for agent in ("blind", "aware"):
            e = dataset.epochs(run=pair[agent], derived=[EPOCH_VALUES]).sort_values("epoch")
            means.append(e["value"].where(~e["discarded"]).iloc[-8:].mean())  # discarded epochs left out
        assert diff["difference"] == pytest.approx(means[1] - means[0])
        assert diff["ci95"][0] <= diff["difference"] <= diff["ci95"][1]
    assert len(entry["windows"]["aware"]) == 3
    shares = [entry["by_ground"][g]["aware"]["share_of_epochs"] for g in entry["by_ground"]]
    assert sum(shares) == pytest.approx(1.0)
    assert entry["recognition"]["belief_right"] is not None
    # every last-window epoch with a value lies on one tile, of the ground the layout puts there
    for agent in ("blind", "aware"):
        valued = sum(int(t["value"].iloc[-8:].notna().sum()) for t in tables["stripes"][agent])
        assert sum(cell[agent]["n_epochs"] for cell in entry["by_tile"]) == valued
    assert all(cell["ground"] == entry["tiles"][cell["row"]][cell["col"]] for cell in entry["by_tile"])
    out = tmp_path / "out"
    result = puppy("analyze", "ground-aware", tmp_path / "ds", "--out", out, "--window", "8", "--last", "8",
                   "--bootstrap", "200")
    assert result.returncode == 0, result.stderr
    assert "aware - blind" in result.stdout and (out / "ground_aware.png").stat().st_size > 10_000
