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


def test_the_forward_filter_over_the_recognisers_emissions_is_its_posterior_and_memoryless_is_argmax(epochs, fitted):
    from puppy_models.recognition import forward_filter

    table = epochs.assign(discarded=epochs["epoch"] % 5 == 3)  # some epochs without evidence
    proba, log_lik = fitted.filter_epochs(table)
    assert np.isnan(log_lik[table["discarded"].to_numpy()]).all() and np.isfinite(log_lik[~table["discarded"]]).all()
    n = len(fitted.grounds_)
    for _, index in table.groupby("run_id").indices.items():
        index = index[np.argsort(table["epoch"].to_numpy()[index])]
        # the baselines' filter is the recogniser's, operation for operation
        np.testing.assert_array_equal(forward_filter(log_lik[index], fitted.switch_rate), proba[index])
        # a switch rate of (G - 1) / G forgets everything at every epoch: the posterior is the emission alone,
        # which is what the memoryless baseline takes the argmax of
        forgetful = forward_filter(log_lik[index], (n - 1) / n)
        evidence = ~np.isnan(log_lik[index]).any(axis=1)
        alone = np.exp(log_lik[index][evidence] - log_lik[index][evidence].max(axis=1, keepdims=True))
        np.testing.assert_allclose(forgetful[evidence], alone / alone.sum(axis=1, keepdims=True), rtol=1e-9)


def test_naive_bayes_is_per_gait_where_every_ground_has_enough_epochs_of_it():
    from sklearn.naive_bayes import GaussianNB

    from analyses.recognition import MIN_NB_EPOCHS_PER_GAIT, GaitNaiveBayes

    rng = np.random.default_rng(0)
    rows = []
    for ground, shift in (("foil", 0.0), ("rubber", 1.0)):
        for gait, n in (("walk", MIN_NB_EPOCHS_PER_GAIT), ("pace", MIN_NB_EPOCHS_PER_GAIT - 1)):
            for _ in range(n):  # walk feels the ground in its features, pace does not
                rows.append({"gait": gait, "ground": ground, "discarded": False,
                             **dict(zip(FEATURE_NAMES, rng.normal(shift if gait == "walk" else 0.0, 0.3, 10)))})
    table = pd.DataFrame(rows)
    nb = GaitNaiveBayes(["foil", "rubber"]).fit(table, table["ground"].to_numpy())
    assert list(nb.models_) == ["walk"] and nb.pooled_gaits_ == ["pace"]
    test = table.assign(discarded=[k % 4 == 0 for k in range(len(table))])
    got = nb.log_likelihood(test)
    assert np.isnan(got[test["discarded"]]).all()
    walk = (table["gait"] == "walk").to_numpy()
    own = GaussianNB(priors=[0.5, 0.5]).fit(table.loc[walk, list(FEATURE_NAMES)], table.loc[walk, "ground"])
    keep = walk & ~test["discarded"].to_numpy()
    np.testing.assert_allclose(got[keep], own.predict_log_proba(test.loc[keep, list(FEATURE_NAMES)]))
    pooled = GaussianNB(priors=[0.5, 0.5]).fit(table[list(FEATURE_NAMES)], table["ground"])
    keep = ~walk & ~test["discarded"].to_numpy()
    np.testing.assert_allclose(got[keep], pooled.predict_log_proba(test.loc[keep, list(FEATURE_NAMES)]))


def test_a_recogniser_at_chance_or_trained_on_little_data_is_flagged():
    from analyses.recognition import MIN_TRAINING_EPOCHS_PER_GROUND as N
    from analyses.recognition import recognition_warnings

    def flags(accuracy, per_ground):
        return recognition_warnings({"accuracy": accuracy, "chance": 0.571, "n_usable": 100,
                                     "recognizer": {"trained_on": {"epochs_per_ground": per_ground}}})

    assert flags(0.571, {"foil": N, "rubber": N})["at_or_below_chance"] is True  # equal to chance is no better
    got = flags(0.572, {"foil": N - 1, "rubber": 6 * N})
    assert got["at_or_below_chance"] is False and got["little_training_data"] is True
    assert got["messages"] == [f"the recogniser learned from little data: {N - 1} usable epochs of foil "
                               f"(fewer than {N} per ground)"]
    assert flags(0.9, {"foil": N, "rubber": N}) == {"at_or_below_chance": False, "little_training_data": False,
                                                    "min_training_epochs_per_ground": N, "messages": []}
    assert flags(0.9, {})["little_training_data"] is None  # a file that does not say: not passed as enough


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


@pytest.fixture(scope="module")
def stripes_dataset(tmp_path_factory):
    """Random runs of 40 epochs on foil and on rubber, and one of 30 on a striped arena of the two."""
    root = tmp_path_factory.mktemp("stripes")
    grounds = root / "stripes.toml"
    grounds.write_text(STRIPES)
    for args in (("--ground", "foil,rubber", "--epochs", "40"),
                 ("--arena", "stripes", "--grounds", grounds, "--epochs", "30")):
        result = puppy("collect", "sim", *args, "--out", root / "ds", "--quiet")
        assert result.returncode == 0, result.stderr
    return root / "ds"


def test_puppy_analyze_recognize_writes_posteriors_scores_and_the_path(tmp_path, stripes_dataset):
    from analyses.recognition import MIN_TRAINING_EPOCHS_PER_GROUND
    from analyses.studies.classify import study_runs
    from puppy_data.dataset import Dataset

    studied, _ = study_runs(Dataset(stripes_dataset), "random", None)  # classify: an arena is no ground class
    assert set(studied["ground"]) == {"foil", "rubber"}
    out = tmp_path / "out"
    result = puppy("analyze", "recognize", stripes_dataset, "--models", stripes_dataset, "--out", out)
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
    # every baseline is scored on the same usable epochs as the recogniser, each from its own column
    within = usable[~usable["ground_changed"]]
    for key, column in (("esmc_memoryless", "recognised_memoryless"), ("naive_bayes_hmm", "recognised_naive_bayes"),
                        ("naive_bayes_memoryless", "recognised_naive_bayes_memoryless")):
        b = summary["baselines"][key]
        assert b["accuracy"] == pytest.approx((usable["ground_under"] == usable[column]).mean()), key
        assert b["accuracy_within_tiles"] == pytest.approx((within["ground_under"] == within[column]).mean()), key
        assert posteriors.loc[~posteriors["usable"], column].isna().all()
    majority = summary["baselines"]["majority"]
    assert majority["accuracy"] == summary["chance"] == (usable["ground_under"] == majority["ground"]).mean()
    # 40 epochs a ground is little data: flagged in the JSON, and a warning line on stderr, not stdout
    per_ground = summary["recognizer"]["trained_on"]["epochs_per_ground"]
    assert max(per_ground.values()) < MIN_TRAINING_EPOCHS_PER_GROUND
    assert summary["warnings"]["little_training_data"] is True
    assert "warning: the recogniser learned from little data" in result.stderr and "warning" not in result.stdout
    below = summary["accuracy"] <= summary["chance"]
    assert summary["warnings"]["at_or_below_chance"] is below
    assert ("warning: the recogniser is at or below chance" in result.stderr) is below
    for line in ("eSMC likelihood alone", "naive Bayes per gait through the same HMM"):
        assert line in result.stdout
    crossings = pd.read_csv(out / "crossings.csv")
    assert len(crossings) == summary["crossings"]["n"] == (posteriors["ground_under"].ne(
        posteriors["ground_under"].shift()).sum() - 1)
    assert (out / "path_sim-stripes-random-s0-e30.png").stat().st_size > 10_000
    # the written recognizer gives the same posteriors again, of the run named (a list as --agents takes one);
    # its training runs are in the dataset, so naive Bayes learns from the same epochs again
    again = puppy("analyze", "recognize", stripes_dataset, "--models", out / "recognizer.json.gz", "--out",
                  tmp_path / "again", "--runs", " sim-stripes-random-s0-e30, ")
    assert again.returncode == 0, again.stderr
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "again" / "posteriors.parquet"), posteriors)
    assert json.loads((tmp_path / "again" / "recognition.json").read_text())["baselines"] == summary["baselines"]


def test_the_figure_counts_the_epochs_the_accuracy_counts_and_a_baseline_without_data_says_why(
        tmp_path, stripes_dataset, monkeypatch):
    import analyses.figures
    from analyses.recognition import recognize
    from analyses.studies.recognize import STUDY, RecognizeOptions
    from puppy_data.dataset import Dataset

    dataset = Dataset(stripes_dataset)
    result = STUDY.run(dataset, RecognizeOptions(models=stripes_dataset))
    drawn, plot = {}, analyses.figures.plot_recognition_path

    def recording(epochs, layout, path, title=""):
        drawn[path.name] = (epochs, title)
        plot(epochs, layout, path, title=title)

    monkeypatch.setattr(analyses.figures, "plot_recognition_path", recording)
    STUDY.write(result, tmp_path)
    (run_id,) = result.arenas
    epochs, title = drawn[f"path_{run_id}.png"]
    assert epochs["usable"].all() and len(epochs) == result.summary["n_usable"] < len(result.epochs)
    right = (epochs["ground_under"] == epochs["recognised"]).mean()  # the share the figure prints
    assert right == result.summary["per_run"][run_id] == result.summary["accuracy"]
    assert f"one dot per usable epoch ({len(epochs)} of {len(result.epochs)}" in title
    section = STUDY.report(result, tmp_path)[0].html
    assert "naive Bayes per gait through the same HMM" in section and 'class="fail">Warning' in section
    # a recogniser whose training runs the dataset does not hold: naive Bayes cannot learn what it learned
    elsewhere = GroundRecognizer.load(tmp_path / "recognizer.json.gz")
    elsewhere.trained_on_ = {**elsewhere.trained_on_, "runs": ["sim-elsewhere"]}
    baselines = recognize(dataset, elsewhere)["summary"]["baselines"]
    assert baselines["naive_bayes_hmm"]["accuracy"] is None
    assert "training runs are not in this dataset" in baselines["naive_bayes_hmm"]["unavailable"]
    assert baselines["esmc_memoryless"] == result.summary["baselines"]["esmc_memoryless"]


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
