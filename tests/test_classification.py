"""The classification study: per-key classifiers, leakage-safe folds, and the paper's comparisons."""

import json

import numpy as np
import pandas as pd
import pytest
from sklearn.base import clone
from sklearn.model_selection import StratifiedKFold, cross_val_predict, cross_val_score
from sklearn.naive_bayes import GaussianNB
from sklearn.utils.estimator_checks import parametrize_with_checks

from analyses.classification import (
    BEST_KEY_COLUMNS,
    CONDITIONS,
    EPOCHWISE,
    CVScheme,
    EpochwiseNB,
    GroupedCV,
    PerKeyClassifier,
    StratifiedCV,
    StudyError,
    _epochwise_block_null,
    _gaussian_nb_null,
    _relabelled_nb_accuracy,
    best_keys_out_of_sample,
    best_keys_over_collections,
    classification_study,
    condition_splits,
    cv_schemes,
    gait_diagnostics,
    key_accuracies,
    mirror_pairs,
    sequence_examples,
)
from analyses.controls import (
    NEGATIVE_BLOCK_EPOCHS,
    ar1_features,
    block_null,
    control_features,
    epochwise_readings,
    literal_reading,
)
from analyses.resampling import block_ids, permuted_block_labels
from conftest import assert_one_line_error, puppy
from puppy_data.dataset import Dataset
from puppy_models.features import EPOCH_FEATURES, FEATURE_NAMES
from signals import make_run

BY_NAME = {c.name: c for c in CONDITIONS}


def synthetic_features(n_epochs: int = 300, *, grounds=("foil", "rubber"), gaits=("crawl", "walk"),
                       gait_p=None, seed: int = 0) -> pd.DataFrame:
    """A feature table, one run per ground, where the ground moves feature 0 one way under
    the first gait and the other way under the others: invisible when gaits are pooled."""
    rng = np.random.default_rng(seed)
    parts = []
    for g, ground in enumerate(grounds):
        gait = rng.choice(gaits, size=n_epochs, p=gait_p)
        values = rng.standard_normal((n_epochs, len(FEATURE_NAMES)))
        sign = np.where((gait == gaits[0]) == (g == 0), 1.0, -1.0)
        values[:, 0] += 1.5 * sign
        values[:, 1] += 3.0 * np.searchsorted(np.array(sorted(gaits)), gait)  # the gait shows plainly
        part = pd.DataFrame(values, columns=list(FEATURE_NAMES))
        part.insert(0, "run_id", f"run-{ground}")
        part.insert(1, "epoch", np.arange(n_epochs, dtype=np.int32))
        part.insert(2, "gait", gait)
        part.insert(3, "ground", ground)
        part.insert(4, "discarded", rng.random(n_epochs) < 0.03)
        parts.append(part)
    return pd.concat(parts, ignore_index=True)


def keyed_data(seed=0):
    rng = np.random.default_rng(seed)
    n = 240
    X = pd.DataFrame(rng.standard_normal((n, 3)), columns=["a", "b", "c"])
    X.insert(1, "gait", rng.choice(["crawl", "pace", "walk"], size=n))
    y = np.where(X["a"] + 0.5 * (X["gait"] == "pace") > 0, "foil", "rubber")
    return X, y


def test_per_key_classifier_equals_one_gaussian_nb_per_key():
    X, y = keyed_data()
    model = PerKeyClassifier(GaussianNB(), key="gait").fit(X, y)
    assert list(model.keys_) == ["crawl", "pace", "walk"] and list(model.classes_) == ["foil", "rubber"]
    pred, proba = model.predict(X), model.predict_proba(X)
    for gait in model.keys_:
        rows = (X["gait"] == gait).to_numpy()
        alone = GaussianNB().fit(X.loc[rows, ["a", "b", "c"]].to_numpy(), y[rows])
        np.testing.assert_allclose(model.estimators_[gait].theta_, alone.theta_)
        np.testing.assert_allclose(model.estimators_[gait].var_, alone.var_)
        np.testing.assert_array_equal(pred[rows], alone.predict(X.loc[rows, ["a", "b", "c"]].to_numpy()))
        np.testing.assert_allclose(proba[rows], alone.predict_proba(X.loc[rows, ["a", "b", "c"]].to_numpy()))
    # an array with the key's position works the same
    arr = PerKeyClassifier(key=1).fit(X.to_numpy(dtype=object), y)
    np.testing.assert_array_equal(arr.predict(X.to_numpy(dtype=object)), pred)


def test_per_key_classifier_works_with_sklearn_cross_validation():
    X, y = keyed_data(1)
    model = PerKeyClassifier(GaussianNB(), key="gait")
    assert clone(model).get_params()["key"] == "gait"
    cv = StratifiedKFold(5, shuffle=True, random_state=0)
    scores = cross_val_score(model, X, y, cv=cv)
    manual = []
    for train, test in cv.split(X, y):
        right = 0
        for gait in X["gait"].unique():
            tr, te = train[X["gait"].to_numpy()[train] == gait], test[X["gait"].to_numpy()[test] == gait]
            nb = GaussianNB().fit(X.iloc[tr][["a", "b", "c"]].to_numpy(), y[tr])
            right += (nb.predict(X.iloc[te][["a", "b", "c"]].to_numpy()) == y[te]).sum()
        manual.append(right / len(test))
    np.testing.assert_allclose(scores, manual)
    assert len(cross_val_predict(model, X, y, cv=cv)) == len(y)


def test_per_key_classifier_refuses_unknown_keys_and_arrays_without_names():
    X, y = keyed_data()
    model = PerKeyClassifier(key="gait").fit(X, y)
    other = X.assign(gait="gallop")
    with pytest.raises(ValueError, match="not seen in fit"):
        model.predict(other)
    with pytest.raises(ValueError, match="names a column"):
        PerKeyClassifier(key="gait").fit(X.to_numpy(), y)
    with pytest.raises(ValueError, match="not among"):
        PerKeyClassifier(key="ground").fit(X, y)


@pytest.mark.parametrize("condition", ["ground|sensors", "ground|sensors+gait2", "ground|sensors+gait3"])
def test_grouped_folds_never_put_a_block_or_an_epoch_in_training_and_test(condition):
    feats = synthetic_features(400, seed=3)
    cond = BY_NAME[condition]
    examples = sequence_examples(feats, cond.n_epochs, block_epochs=20)
    groups = pd.factorize(examples["run_id"] + "/" + examples["block"].astype(str))[0]
    keep, splits = condition_splits(examples, cond, scheme="grouped", groups=groups, n_splits=5, seed=0)
    used = examples[keep].reset_index(drop=True)
    assert len(splits) == 5
    for train, test in splits:
        assert not set(groups[keep][train]) & set(groups[keep][test])
        covered = [{(r, e + j) for r, e in zip(used["run_id"].iloc[idx], used["epoch"].iloc[idx])
                    for j in range(cond.n_epochs)} for idx in (train, test)]
        neighbours = {(r, e + d) for r, e in covered[1] for d in (-1, 0, 1)}
        assert not covered[0] & neighbours


def test_stratified_folds_of_overlapping_sequences_share_epochs():
    # The paper's scheme: why the grouped one exists.
    feats = synthetic_features(200, seed=4)
    examples = sequence_examples(feats, 2)
    _, splits = condition_splits(examples, BY_NAME["ground|sensors+gait2"], scheme="stratified",
                                 groups=np.arange(len(examples)), n_splits=5, seed=0)
    train, test = splits[0]
    first = set(zip(examples["run_id"].iloc[train], examples["epoch"].iloc[train] + 1))
    assert first & set(zip(examples["run_id"].iloc[test], examples["epoch"].iloc[test]))


def test_sequences_are_consecutive_undiscarded_epochs_of_one_run():
    feats = synthetic_features(50, seed=5)
    examples = sequence_examples(feats, 3)
    by_epoch = feats.set_index(["run_id", "epoch"])
    for _, row in examples.iterrows():
        rows = [by_epoch.loc[(row["run_id"], row["epoch"] + j)] for j in range(3)]
        assert not any(r["discarded"] for r in rows)
        assert row["key"] == ">".join(r["gait"] for r in rows)
        assert row["knee_amplitude_sum@2"] == rows[2]["knee_amplitude_sum"]
    n_ok = sum(1 for _, f in feats.groupby("run_id") for i in range(len(f) - 2)
               if not f["discarded"].iloc[i:i + 3].any())
    assert len(examples) == n_ok


@pytest.mark.parametrize("cv", ["stratified", "grouped"])
def test_the_ground_shows_given_the_gait_where_pooled_gaits_hide_it(cv):
    result = classification_study(synthetic_features(600, seed=6), cv, n_splits=5, block_epochs=20,
                                  n_permutations=0)  # the accuracies, not their nulls
    acc = result.set_index("condition")["accuracy_mean"]
    assert acc["ground|sensors"] < 0.62
    assert acc["ground|sensors+gait"] > 0.85
    assert acc["gait|sensors"] > 0.9
    assert acc["ground|sensors+gait2"] > acc["ground|sensors+gait"]
    assert result["chance"].between(0.4, 0.6).all()


def test_sequences_too_few_for_the_folds_are_skipped_and_counted():
    feats = synthetic_features(500, gaits=("crawl", "walk", "pace"), gait_p=(0.6, 0.36, 0.04), seed=7)
    examples = sequence_examples(feats, 3)
    counts = examples.groupby(["key", "ground"]).size().unstack(fill_value=0)
    for cv, needed in (("stratified", 2), ("grouped", 5)):  # grouped: 5 time blocks of 20 on every ground
        result = classification_study(feats, cv, conditions=["ground|sensors+gait3"], n_splits=5, block_epochs=20,
                                      n_permutations=0).iloc[0]
        if cv == "stratified":
            enough = (counts >= needed).all(axis=1)
            assert result["n_groups"] == enough.sum() and result["n_skipped"] == (~enough).sum() > 0
            best = examples[examples["key"] == result["best_group"]]
            assert result["best_n_examples"] == len(best)
        else:
            assert 0 < result["n_groups"] < enough.sum()


def test_each_key_is_folded_at_its_own_sample_size():
    examples = pd.DataFrame({"key": ["a"] * 40 + ["b"] * 6 + ["c"] * 5,
                             "ground": ["foil", "rubber"] * 20 + ["foil", "rubber"] * 3 + ["foil"] * 4 + ["rubber"]})
    condition = BY_NAME["ground|sensors+gait"]
    keep, splits = condition_splits(examples, condition, scheme="stratified", groups=np.arange(len(examples)),
                                    n_splits=10)
    assert keep.tolist() == [True] * 46 + [False] * 5  # c has one rubber example: skipped
    kept = examples[keep].reset_index(drop=True)
    tests = np.concatenate([test for _, test in splits])
    assert sorted(tests) == list(range(46))  # every kept example is tested once
    folds_of = {key: sum(1 for _, test in splits if (kept.loc[test, "key"] == key).any()) for key in "ab"}
    assert folds_of == {"a": 10, "b": 3}  # min(10, the smallest per-ground count)
    for train, test in splits:
        # a fold trains on the other examples of the keys it tests, every ground present
        assert set(kept.loc[train, "key"]) == set(kept.loc[test, "key"])
        for key in set(kept.loc[test, "key"]):
            assert set(kept.loc[train][kept.loc[train, "key"] == key]["ground"]) == {"foil", "rubber"}
    _, loo = condition_splits(examples, condition, scheme="stratified", groups=np.arange(len(examples)),
                              per_key_cv="loo")
    assert len(loo) == 40 and all(len(test) <= 2 for _, test in loo)


@pytest.mark.parametrize("n_classes, n_folds", [(2, 2), (4, 5), (3, 12)])
def test_the_permutation_null_is_gaussian_nb_refitted_on_permuted_rows(n_classes, n_folds):
    rng = np.random.default_rng(n_classes)
    n = 12 * n_folds
    y = np.repeat(np.array(["cardboard", "foil", "rubber", "styrofoam"][:n_classes]), n // n_classes)
    X = rng.standard_normal((n, 6)) * [1, 2, 0.1, 5, 1, 1] + [0, 9.8, 40, 0, 0, 0]
    X[:, 0] += (y == "foil") * 1.0
    fold = np.empty(n, dtype=int)
    for j, (_, test) in enumerate(StratifiedKFold(n_folds, shuffle=True, random_state=1).split(X, y)):
        fold[test] = j
    perms = np.vstack([np.arange(n), *(rng.permutation(n) for _ in range(4))])
    found = _gaussian_nb_null(X, y, fold, perms, 1e-9)
    for perm, accuracy in zip(perms, found):
        pred = cross_val_predict(GaussianNB(), X[perm], y, cv=[(np.flatnonzero(fold != j), np.flatnonzero(fold == j))
                                                               for j in range(n_folds)])
        assert accuracy == pytest.approx((pred == y).mean(), abs=1e-12)


def _ground_blind(feats, seed):
    """The same table with every feature drawn afresh, independent of the ground."""
    blind = feats.copy()
    blind[list(FEATURE_NAMES)] = np.random.default_rng(seed).standard_normal((len(feats), len(FEATURE_NAMES)))
    return blind


def test_the_null_band_shows_what_the_best_of_many_small_classifiers_gives_by_chance():
    feats = synthetic_features(400, grounds=("foil", "rubber", "styrofoam"), gaits=("crawl", "walk", "pace"),
                               seed=9)
    found = classification_study(feats, "stratified", conditions=["ground|sensors+gait", "ground|sensors+gait3"],
                                 n_splits=5, n_permutations=100).set_index("condition")
    single, triple = found.loc["ground|sensors+gait"], found.loc["ground|sensors+gait3"]
    assert single["accuracy_mean"] > single["null_mean_high"] and single["p_mean"] == pytest.approx(1 / 101)
    # 27 small triples: the best of them is well above the mean by chance alone
    assert triple["n_groups"] > 20 and triple["null_best_low"] > triple["null_mean_high"] + 0.1
    blind = []
    for seed in range(4):
        r = classification_study(_ground_blind(feats, seed), "stratified", conditions=["ground|sensors+gait3"],
                                 n_splits=5, n_permutations=100, seed=seed).iloc[0]
        blind.append(r)
    # without ground information the observed figures fall inside their null, not above it
    assert sum(r["null_mean_low"] <= r["accuracy_mean"] <= r["null_mean_high"] for r in blind) >= 3
    assert sum(r["p_best"] > 0.05 for r in blind) >= 3


def test_the_weighted_mean_and_the_reflex_counts():
    feats = synthetic_features(300, gaits=("crawl", "walk", "pace"), gait_p=(0.6, 0.3, 0.1), seed=10)
    feats["reflex"] = np.random.default_rng(1).random(len(feats)) < 0.05
    row = classification_study(feats, "stratified", conditions=["ground|sensors+gait2"], n_splits=5,
                               n_permutations=0).iloc[0]
    examples = sequence_examples(feats, 2)
    by_epoch = feats.set_index(["run_id", "epoch"])["reflex"]
    expected = [by_epoch[(r, e)] or by_epoch[(r, e + 1)] for r, e in zip(examples["run_id"], examples["epoch"])]
    assert examples["reflex"].tolist() == expected
    counts = examples.groupby(["key", "ground"]).size().unstack(fill_value=0)
    used = examples[examples["key"].isin(counts.index[(counts >= 2).all(axis=1)])]
    assert row["n_examples"] == len(used) and row["n_reflex_examples"] == used["reflex"].sum() > 0
    assert row["best_n_reflex"] == used.loc[used["key"] == row["best_group"], "reflex"].sum()
    # keys of unequal size: the example-weighted mean differs from the mean over keys
    assert row["accuracy_weighted"] != pytest.approx(row["accuracy_mean"], abs=1e-3)


def test_the_study_is_seeded():
    feats = synthetic_features(300, seed=8)
    # 20 permutations test the seeding of the nulls as 200 would
    a = classification_study(feats, "both", n_splits=5, block_epochs=20, seed=1, n_permutations=20)
    pd.testing.assert_frame_equal(a, classification_study(feats, "both", n_splits=5, block_epochs=20, seed=1,
                                                          n_permutations=20))


def test_the_schemes_are_parsed_from_their_names_once():
    assert cv_schemes("both", block_epochs=20, per_key_cv="loo") == (StratifiedCV(leave_one_out=True),
                                                                     GroupedCV(block_epochs=20))
    assert cv_schemes("grouped") == (GroupedCV(60),) and cv_schemes(StratifiedCV()) == (StratifiedCV(),)
    assert all(isinstance(s, CVScheme) for s in cv_schemes("both"))
    assert [s.name for s in cv_schemes("both")] == ["stratified", "grouped"]
    for wrong, message in (("loo", "unknown cv scheme 'loo'"), ([], "not a CV scheme"),
                           ([StratifiedCV(), "grouped"], "not a CV scheme: 'grouped'")):
        with pytest.raises(StudyError, match=message):
            cv_schemes(wrong)
    with pytest.raises(StudyError, match="unknown per-key cv 'kfold10'"):
        cv_schemes("grouped", per_key_cv="kfold10")
    with pytest.raises(StudyError, match="block_epochs must be at least 1"):
        GroupedCV(0)


def test_the_study_takes_scheme_objects_as_it_takes_their_names():
    feats = synthetic_features(100, seed=11)  # 5 blocks of 20 epochs per ground: enough for 4 folds
    named = classification_study(feats, "both", n_splits=4, block_epochs=20, per_key_cv="loo", n_permutations=5,
                                 esmc_lengths=(1,))
    given = classification_study(feats, [StratifiedCV(leave_one_out=True), GroupedCV(block_epochs=20)], n_splits=4,
                                 n_permutations=5, esmc_lengths=(1,))
    pd.testing.assert_frame_equal(named, given)
    assert list(given["cv"].unique()) == ["stratified", "grouped"]
    assert set(given.loc[given["cv"] == "stratified", "folds"]) == {"4", "loo per key"}


def test_the_study_refuses_a_single_ground_and_an_empty_dataset(tmp_path):
    with pytest.raises(StudyError, match="two grounds"):
        classification_study(synthetic_features(100, grounds=("foil",)), n_splits=5)
    with pytest.raises(StudyError, match="no epochs"):
        classification_study(Dataset(tmp_path / "empty", create=True))
    with pytest.raises(StudyError, match="time blocks"):
        classification_study(synthetic_features(100), "grouped", n_splits=10, block_epochs=60)


@pytest.fixture(scope="module")
def two_ground_dataset(tmp_path_factory):
    ds = Dataset(tmp_path_factory.mktemp("cls") / "ds", create=True)
    for seed, ground in enumerate(("foil", "rubber")):
        ds.add_run(make_run(120, run_id=f"run-{ground}", ground=ground, seed=seed, tumble_every=9, agent="random"))
    return ds


def test_fig2_draws_every_condition_the_study_computes():
    from analyses.figures import _LABELS
    computed = [c.name for c in CONDITIONS] + [f"ground|esmc-likelihood {n}" for n in (1, 2, 3)]
    assert [c for c in computed if c not in _LABELS] == []


def test_the_command_writes_json_csv_and_the_figure(two_ground_dataset, tmp_path):
    out = tmp_path / "out"
    result = puppy("analyze", "classify", two_ground_dataset.path, "--out", out, "--folds", "5",
                   "--block-epochs", "10")
    assert result.returncode == 0, result.stderr
    rows = json.loads((out / "classification.json").read_text())
    assert [(r["condition"], r["cv"]) for r in rows] == [(c.name, cv) for cv in ("stratified", "grouped")
                                                         for c in CONDITIONS] + \
        [(f"ground|esmc-likelihood {n}", "grouped") for n in (1, 2, 3)]
    for r in rows:
        for field in ("condition", "target", "cv", "accuracy_mean", "accuracy_std", "n_groups", "n_skipped",
                      "best_group", "best_accuracy", "chance"):
            assert field in r
        assert 0.0 <= r["accuracy_mean"] <= 1.0
    assert len(pd.read_csv(out / "classification.csv")) == len(rows)
    assert (out / "fig2.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    diagnostics = json.loads((out / "diagnostics.json").read_text())
    assert "not conditions of the paper" in diagnostics["note"]
    assert [r["ground"] for r in diagnostics["gait_accuracy_per_ground"]] == ["foil", "rubber"]
    labels = diagnostics["gait_confusion"]["labels"]
    confusion = pd.read_csv(out / "gait_confusion.csv", index_col=0)
    assert list(confusion.index) == labels and confusion.to_numpy().tolist() == diagnostics["gait_confusion"]["counts"]
    assert "diagnostics (not in the paper)" in result.stdout
    used = json.loads((out / "runs.json").read_text())
    assert used["agent"] == "random" and [r["run_id"] for r in used["runs"]] == ["run-foil", "run-rubber"]
    assert "mix agents" not in result.stderr


def test_the_command_takes_the_block_null_s_length(two_ground_dataset, tmp_path):
    for given, expected in (("7", {7}), ("none", {0})):
        out = tmp_path / given
        result = puppy("analyze", "classify", two_ground_dataset.path, "--out", out, "--folds", "3", "--cv",
                       "stratified", "--permutations", "5", "--null-block-epochs", given)
        assert result.returncode == 0, result.stderr
        rows = [r for r in json.loads((out / "classification.json").read_text()) if r["condition"] in
                ("ground|sensors", "ground|sensors+gait")]
        assert {r["null_block_epochs"] for r in rows} == expected
        assert all((r["block_p_mean"] is None) == (given == "none") for r in rows)
    refused = puppy("analyze", "classify", two_ground_dataset.path, "--out", tmp_path / "x", "--null-block-epochs",
                    "0")
    assert refused.returncode != 0 and "Traceback" not in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1 and "--null-block-epochs" in refused.stderr


def test_many_runs_are_counted_per_ground_not_listed(tmp_path, capsys):
    from analyses.studies.classify import MAX_RUNS_LISTED, study_runs

    ds = Dataset(tmp_path / "ds", create=True)
    for i in range(MAX_RUNS_LISTED + 1):
        ds.add_run(make_run(3, run_id=f"r{i:02d}", ground=("foil", "rubber")[i % 2], seed=i, agent="random"))
    runs, _ = study_runs(ds, None, None)
    printed = capsys.readouterr().out
    assert len(runs) == MAX_RUNS_LISTED + 1 and "r00" not in printed
    assert "studying 13 runs (random: 13; per ground foil: 7, rubber: 6), listed in runs.json" in printed
    study_runs(ds, None, "r00,r01")
    assert "studying 2 runs (random: 2): r00, r01" in capsys.readouterr().out


def test_the_command_studies_the_random_gait_runs_unless_told_otherwise(tmp_path, capsys):
    from analyses.studies.classify import study_runs

    ds = Dataset(tmp_path / "ds", create=True)
    for seed, ground in enumerate(("foil", "rubber")):
        ds.add_run(make_run(60, run_id=f"random-{ground}", ground=ground, seed=seed, agent="random"))
        ds.add_run(make_run(60, run_id=f"esmc-{ground}", ground=ground, seed=seed + 2, agent="esmc"))
    result = puppy("analyze", "classify", ds.path, "--out", tmp_path / "o", "--folds", "3", "--cv", "stratified")
    assert result.returncode == 0 and result.stderr == "", result.stderr
    runs = json.loads((tmp_path / "o" / "runs.json").read_text())
    assert (runs["agent"], sorted(r["run_id"] for r in runs["runs"])) == ("random", ["random-foil", "random-rubber"])

    def used(agent, run_ids=None):  # the same choice as the command's --agent and --runs, in this process
        chosen, agent = study_runs(ds, agent, run_ids)
        return agent, sorted(chosen["run_id"]), capsys.readouterr().err

    assert used("esmc")[:2] == ("esmc", ["esmc-foil", "esmc-rubber"])
    agent, runs, said = used("all")
    assert agent == "all" and len(runs) == 4 and "the runs mix agents (esmc: 2, random: 2)" in said
    agent, runs, said = used(None, "random-foil,esmc-rubber")
    assert agent is None and runs == ["esmc-rubber", "random-foil"] and "mix agents" in said
    assert_one_line_error(puppy("analyze", "classify", ds.path, "--out", tmp_path / "o", "--agent", "imported"),
                          ds.path, "no runs of agent 'imported' among those chosen; the dataset's runs are of "
                                   "esmc (2), random (2)")
    assert_one_line_error(puppy("analyze", "classify", ds.path, "--out", tmp_path / "o", "--runs", "nope"),
                          ds.path, "no run 'nope' in the dataset")


def test_the_command_says_in_one_line_what_is_wrong(tmp_path):
    ds = Dataset(tmp_path / "one", create=True)
    ds.add_run(make_run(30, run_id="only-foil", agent="random"))
    assert_one_line_error(puppy("analyze", "classify", ds.path, "--out", tmp_path / "o"), ds.path, "two grounds")
    assert_one_line_error(puppy("analyze", "classify", tmp_path / "none", "--out", tmp_path / "o"),
                          tmp_path / "none", "no such dataset")


def test_the_gait_diagnostics_show_mirror_images_confused_and_where():
    # bound_left and bound_right differ (by the sign of feature 2) on foil only; crawl shows plainly everywhere.
    rng = np.random.default_rng(3)
    parts = []
    for ground in ("foil", "rubber"):
        gait = rng.choice(["crawl", "bound_left", "bound_right"], size=600)
        values = rng.standard_normal((600, len(FEATURE_NAMES)))
        values[:, 1] += 6.0 * (gait == "crawl")
        if ground == "foil":
            values[:, 2] += np.where(gait == "bound_left", 4.0, np.where(gait == "bound_right", -4.0, 0.0))
        part = pd.DataFrame(values, columns=list(FEATURE_NAMES))
        part.insert(0, "run_id", f"run-{ground}")
        part.insert(1, "epoch", np.arange(600, dtype=np.int32))
        part.insert(2, "gait", gait)
        part.insert(3, "ground", ground)
        part.insert(4, "discarded", False)
        parts.append(part)
    diagnostics = gait_diagnostics(pd.concat(parts, ignore_index=True), n_splits=5)
    assert mirror_pairs(["crawl", "bound_left", "bound_right", "turn_left"]) == [("bound_left", "bound_right")]
    confusion = diagnostics["confusion"]
    assert confusion.to_numpy().sum() == 1200 and confusion.loc["crawl", "crawl"] >= 395
    assert confusion.loc["bound_left", "bound_right"] > 100  # the pair confused (on rubber)
    per_ground = diagnostics["per_ground"].set_index("ground")
    assert per_ground.loc["foil", "accuracy"] > 0.95 and 0.55 < per_ground.loc["rubber", "accuracy"] < 0.8
    assert per_ground["n_gaits"].eq(3).all() and per_ground["n_examples"].eq(600).all()
    merged = diagnostics["mirrors_merged"]["bound_left+bound_right"]
    assert merged > 0.97 and merged > diagnostics["accuracy"] + 0.1


def test_the_spread_over_collections_runs_the_study_once_per_seed(tmp_path):
    from analyses.classification import StudyError, collection_spread

    ds = Dataset(tmp_path / "ds", create=True)
    for seed in (4, 7):
        for ground in ("foil", "rubber"):
            ds.add_run(make_run(60, run_id=f"random-{ground}-{seed}", ground=ground, seed=seed, agent="random"))
    ds.add_run(make_run(60, run_id="esmc-foil", ground="foil", seed=9, agent="esmc"))  # not a collection
    per_collection, spread = collection_spread(ds, n_splits=3)
    assert sorted(per_collection["collection_seed"].unique()) == [4, 7]
    alone = classification_study(ds.epochs(run=["random-foil-7", "random-rubber-7"], derived=[EPOCH_FEATURES]), "stratified", n_splits=3,
                                 esmc_lengths=())
    seven = per_collection[per_collection["collection_seed"] == 7].reset_index(drop=True)
    assert np.allclose(seven["accuracy_mean"], alone["accuracy_mean"], equal_nan=True)
    row = spread.set_index("condition").loc["ground|sensors"]
    both = per_collection.loc[per_collection["condition"] == "ground|sensors", "accuracy_mean"]
    assert row["n_collections"] == 2 and row["accuracy_mean"] == pytest.approx(both.mean())
    assert row["accuracy_sd"] == pytest.approx(both.std(ddof=1))
    with pytest.raises(StudyError, match="at least two seeds, found 1"):
        collection_spread(ds, runs=["random-foil-4", "random-rubber-4"], n_splits=3)


def test_the_gain_of_longer_context_is_read_over_collections_with_seeds_as_units():
    from analyses.classification import context_gains

    rows = [{"cv": "stratified", "condition": f"ground|sensors+gait{n}{reading}", "collection_seed": seed,
             "accuracy_mean": base + {"": 0.0, "2": 0.05, "3": 0.05 + step}[n] + 0.001 * seed}
            for seed in (0, 1, 2) for n in ("", "2", "3")
            for reading, base, step in (("", 0.5, -0.1), (EPOCHWISE, 0.5, 0.02 + 0.005 * seed))]
    gains = context_gains(pd.DataFrame(rows)).set_index(["reading", "longer"])
    literal = gains.loc[("literal", "ground|sensors+gait3")]
    assert literal["verdict"] == "not above" and literal["mean"] == pytest.approx(-0.1)
    epochwise = gains.loc[("epochwise", "ground|sensors+gait3" + EPOCHWISE)]
    assert epochwise["differences"] == pytest.approx([0.02, 0.025, 0.03]) and epochwise["verdict"] == "above"
    assert epochwise["ci_low"] > 0 and epochwise["shorter"] == "ground|sensors+gait2" + EPOCHWISE
    two = context_gains(pd.DataFrame([r for r in rows if r["collection_seed"] < 2]))
    assert set(two["verdict"]) == {"undecided"}  # two collections do not decide


def test_the_study_reads_each_collection_on_asking(tmp_path):
    ds = Dataset(tmp_path / "ds", create=True)
    for seed in (4, 7):
        for ground in ("foil", "rubber"):
            ds.add_run(make_run(60, run_id=f"random-{ground}-{seed}", ground=ground, seed=seed, agent="random"))
    out = tmp_path / "out"
    result = puppy("analyze", "classify", ds.path, "--out", out, "--folds", "3", "--block-epochs", "10",
                   "--permutations", "0", "--collections")
    assert result.returncode == 0, result.stderr
    found = json.loads((out / "collections.json").read_text())
    assert {g["verdict"] for g in found["context_gains"]} == {"undecided"}
    assert sorted(pd.read_csv(out / "classification_seeds.csv")["collection_seed"].unique()) == [4, 7]
    assert "over collections: ground|sensors+gait3 epochwise minus" in result.stdout
    alone = puppy("analyze", "classify", ds.path, "--out", tmp_path / "one", "--folds", "3", "--block-epochs",
                  "10", "--permutations", "0", "--runs", "random-foil-4,random-rubber-4", "--collections")
    assert_one_line_error(alone, ds.path, "at least two seeds, found 1")


#: scikit-learn's checks feed PerKeyClassifier(key=0) continuous data, so its key column holds a new value in
#: every row: these checks then fit one estimator per row or predict for keys fit never saw, which a per-key
#: model refuses by design (unknown_key="error"); a dict in the key column is a bad key, not a bad feature.
KEYED_BY_DESIGN = {
    "check_classifiers_one_label": "every row of the check's data is a key of its own; predict meets unseen keys",
    "check_classifiers_train": "one training row per key: each key's GaussianNB has no variance to learn",
    "check_fit_idempotent": "predicts for keys of another draw, unseen in fit",
    "check_dtype_object": "the dict lands in the key column, where it is an unsortable key",
}


# GaussianNB on the checks' one-row keys divides by zero variances and warns each time; the checks judge the rest
@pytest.mark.filterwarnings("ignore::RuntimeWarning", "ignore::numpy.exceptions.ComplexWarning")
@parametrize_with_checks([PerKeyClassifier(key=0)], expected_failed_checks=lambda est: KEYED_BY_DESIGN)
def test_the_per_key_classifier_passes_scikit_learns_estimator_checks(estimator, check):
    check(estimator)


# -- the sequence study's power: synthetic controls at the paper's per-key sample sizes -----------------------------
def test_the_epochwise_reading_finds_the_information_longer_context_adds_and_the_literal_one_does_not():
    # Positive control: each epoch carries independent ground information given its own gait.
    for seed in range(3):
        feats = control_features("positive", seed)
        single, pair, triple = epochwise_readings(feats, seed)
        assert pair > single + 0.05 and triple > pair + 0.05, (single, pair, triple)
        if seed < 2:
            # the paper's per-key reading loses the triples' information to their few examples per ground
            pair, triple = literal_reading(feats, 2, seed, 20), literal_reading(feats, 3, seed, 60)
            assert triple < pair - 0.05, (pair, triple)


def test_the_epochwise_reading_adds_nothing_where_longer_context_holds_nothing_more():
    # Negative control: a sequence within one noise block repeats its first epoch's ground information.
    for seed in range(3):
        single, pair, triple = epochwise_readings(control_features("negative", seed), seed, block_epochs=NEGATIVE_BLOCK_EPOCHS)
        assert abs(pair - single) < 0.015 and abs(triple - pair) < 0.015, (single, pair, triple)


def test_the_epochwise_model_is_one_gaussian_nb_per_gait_over_all_epochs():
    feats = synthetic_features(300, gaits=("crawl", "walk", "pace"), seed=12)
    examples = sequence_examples(feats, 2)
    X, y = examples[["key", *(c for c in examples.columns if "@" in c)]], examples["ground"].to_numpy()
    model = EpochwiseNB(var_smoothing=0.0).fit(X, y)
    stacked = pd.concat([pd.DataFrame({"gait": examples["key"].str.split(">").str[j], "y": y,
                                       **{f: examples[f"{f}@{j}"] for f in FEATURE_NAMES}}) for j in range(2)])
    jll = np.log(np.bincount(pd.factorize(y, sort=True)[0]) / len(y))[None, :].repeat(len(y), axis=0)
    for i, gait in enumerate(model.gaits_):
        rows = stacked["gait"] == gait
        nb = GaussianNB(var_smoothing=0.0).fit(stacked.loc[rows, list(FEATURE_NAMES)].to_numpy(),
                                               stacked.loc[rows, "y"])
        np.testing.assert_allclose(model.theta_[i], nb.theta_, rtol=1e-9)
        np.testing.assert_allclose(model.var_[i], nb.var_, rtol=1e-7)
        for j in range(2):
            at = (examples["key"].str.split(">").str[j] == gait).to_numpy()
            x = examples.loc[at, [f"{f}@{j}" for f in FEATURE_NAMES]].to_numpy()
            jll[at] += nb.predict_joint_log_proba(x) - np.log(nb.class_prior_)
    np.testing.assert_allclose(model.predict_joint_log_proba(X), jll, rtol=1e-9)
    np.testing.assert_array_equal(model.predict(X), model.classes_[jll.argmax(axis=1)])
    # an epoch of a gait unseen in fit tells nothing: the sequence is read from its other epochs
    unseen = X.assign(key=X["key"].str.split(">").str[1].radd("gallop>"))
    walk = (examples["key"].str.split(">").str[1] == "walk").to_numpy()
    alone = model.predict_joint_log_proba(unseen)[walk]
    x = examples.loc[walk, [f"{f}@1" for f in FEATURE_NAMES]].to_numpy()
    nb = GaussianNB(var_smoothing=0.0).fit(stacked.loc[stacked["gait"] == "walk", list(FEATURE_NAMES)].to_numpy(),
                                           stacked.loc[stacked["gait"] == "walk", "y"])
    np.testing.assert_allclose(alone, model.class_log_prior_ +
                               nb.predict_joint_log_proba(x) - np.log(nb.class_prior_), rtol=1e-9)


def test_the_study_reports_the_epochwise_rows_beside_the_literal_ones():
    feats = synthetic_features(300, gaits=("crawl", "walk", "pace"), seed=13)
    table = classification_study(feats, "both", n_splits=5, block_epochs=20, n_permutations=0,
                                 esmc_lengths=()).set_index(["condition", "cv"])
    for n in ("", "2", "3"):
        row = table.loc[(f"ground|sensors+gait{n}{EPOCHWISE}", "stratified")]
        literal = table.loc[(f"ground|sensors+gait{n}", "stratified")]
        # the same keys are read: those with two examples on every ground
        assert row["n_groups"] == literal["n_groups"] and row["n_examples"] == literal["n_examples"]
        assert row["chance"] == pytest.approx(literal["chance"]) and 0.5 < row["accuracy_mean"] <= 1
        # under grouped folds the epochwise reading still reads every such key
        assert table.loc[(f"ground|sensors+gait{n}{EPOCHWISE}", "grouped"), "n_groups"] >= \
            table.loc[(f"ground|sensors+gait{n}", "grouped"), "n_groups"]


# -- a null that respects time ---------------------------------------------------------------------------------------
def test_the_block_null_is_not_fooled_by_ground_blind_autocorrelated_features():
    rows = [block_null(seed, n_epochs=1200, null_block_epochs="auto") for seed in range(10)]
    # each run drifts on its own, so the exchangeable null, which shuffles neighbours apart, calls it information
    assert all(r["p_shuffled"] <= 0.05 for r in rows)
    # blocks of five autocorrelation times (tau = 19 epochs) keep the drift in the null; 5% of a calibrated
    # test's p-values fall at or below 0.05, and this one's a little more often
    assert all(80 <= r["block_epochs"] <= 110 for r in rows)
    assert sum(r["p_block"] <= 0.05 for r in rows) <= 2


def test_the_block_null_finds_real_ground_information():
    for seed in range(3):
        r = classification_study(synthetic_features(600, seed=seed), "both", conditions=["ground|sensors+gait"],
                                 n_splits=5, block_epochs=20, n_permutations=50, seed=seed,
                                 esmc_lengths=()).set_index("cv")
        # independent epochs: blocks of five (tau = 1), and the ground information is far outside the null
        assert np.allclose(r["block_p_mean"], 1 / 51) and (r["null_block_epochs"] <= 8).all(), r["null_block_epochs"]


def test_the_epochwise_rows_block_null_is_not_fooled_and_finds_real_information():
    blind = [classification_study(ar1_features(seed), "stratified", conditions=["ground|sensors+gait2" + EPOCHWISE],
                                  n_splits=5, n_permutations=50, seed=seed, esmc_lengths=()).iloc[0]
             for seed in range(5)]
    assert all(r["null_block_epochs"] >= 80 for r in blind)
    assert sum(r["block_p_mean"] <= 0.05 for r in blind) <= 1, [r["block_p_mean"] for r in blind]
    real = classification_study(synthetic_features(600, seed=3), "stratified",
                                conditions=["ground|sensors+gait2" + EPOCHWISE], n_splits=5, n_permutations=50,
                                seed=3, esmc_lengths=()).iloc[0]
    assert real["block_p_mean"] == pytest.approx(1 / 51) and real["block_null_mean_high"] < real["accuracy_mean"]


def test_the_epochwise_block_null_is_the_model_refitted_on_relabelled_sequences():
    examples = sequence_examples(synthetic_features(200, gaits=("crawl", "walk", "pace"), seed=15), 2)
    X = examples[["key", *(c for c in examples.columns if "@" in c)]].reset_index(drop=True)
    y = examples["ground"].to_numpy()
    splits = list(StratifiedKFold(4, shuffle=True, random_state=0).split(X, y))
    keep = np.ones(len(y), dtype=bool)
    block = block_ids(examples["run_id"].to_numpy(), examples["epoch"].to_numpy(), 10)
    null = _epochwise_block_null(X, y, splits, keep, block, 3, seed=7)
    classes, c = np.unique(y, return_inverse=True)
    Y = permuted_block_labels(block, c, 3, np.random.default_rng([7, 2]))
    keys = X["key"].to_numpy()
    for p in range(3):
        pred = cross_val_predict(EpochwiseNB(), X, classes[Y[p]], cv=splits)
        per_key = pd.Series(pred == classes[Y[p]]).groupby(keys).mean().sort_index()
        np.testing.assert_allclose(null[:, p], per_key.to_numpy())


@pytest.mark.parametrize("n_classes, n_folds", [(2, 3), (4, 5)])
def test_the_block_null_is_gaussian_nb_refitted_on_relabelled_rows(n_classes, n_folds):
    rng = np.random.default_rng(n_classes)
    n = 60
    X = rng.standard_normal((n, 3)) + 100.0
    fold = np.arange(n) % n_folds
    Y = rng.integers(0, n_classes, (6, n))
    Y[0, fold != 0] = np.where(Y[0, fold != 0] == n_classes - 1, 0, Y[0, fold != 0])  # a class unseen in training
    fast = _relabelled_nb_accuracy(X, Y, fold, n_classes, 1e-9)
    for p, labels in enumerate(Y):
        right = 0
        for j in range(n_folds):
            train, test = fold != j, fold == j
            right += (GaussianNB().fit(X[train], labels[train]).predict(X[test]) == labels[test]).sum()
        assert fast[p] == pytest.approx(right / n)


# -- best keys out of sample ---------------------------------------------------------------------------------------
def test_the_key_accuracies_are_what_the_study_averages():
    feats = synthetic_features(300, gaits=("crawl", "walk", "pace"), seed=14)
    study = classification_study(feats, "both", n_splits=5, block_epochs=20, n_permutations=0,
                                 esmc_lengths=()).set_index(["condition", "cv"])
    keys = key_accuracies(feats, "both", n_splits=5, block_epochs=20)
    assert set(keys["condition"]) == {c.name for c in CONDITIONS if c.per_key}
    for (condition, cv), table in keys.groupby(["condition", "cv"]):
        row = study.loc[(condition, cv)]
        assert len(table) == row["n_groups"] and table["n_examples"].sum() == row["n_examples"]
        assert table["accuracy"].mean() == pytest.approx(row["accuracy_mean"])
        assert table["accuracy"].max() == pytest.approx(row["best_accuracy"])
    with pytest.raises(StudyError, match="not a per-key condition"):
        key_accuracies(feats, conditions=["ground|sensors"])


def test_the_best_key_is_read_on_the_collections_that_did_not_choose_it():
    rows = []
    for seed in (0, 1, 2):
        for key, accuracy in (("a>b", 0.6), ("b>c", 0.5), ("c>a", 0.4)):
            rows.append({"condition": "ground|sensors+gait2", "cv": "stratified", "key": key,
                         "accuracy": 0.95 if (seed, key) == (1, "c>a") else accuracy, "n_examples": 20,
                         "collection_seed": seed})
    rows.append({"condition": "ground|sensors+gait2", "cv": "stratified", "key": "only>here", "accuracy": 0.7,
                 "n_examples": 5, "collection_seed": 2})
    best = best_keys_out_of_sample(pd.DataFrame(rows)).set_index("chosen_on")
    assert list(best.columns) == list(BEST_KEY_COLUMNS)[:2] + list(BEST_KEY_COLUMNS)[3:]
    # on collection 1 the lucky c>a wins and reads 0.4 elsewhere
    assert best.loc[1, "best_group"] == "c>a" and best.loc[1, "accuracy_chosen"] == 0.95
    assert best.loc[1, "accuracy_elsewhere_mean"] == pytest.approx(0.4) and best.loc[1, "n_elsewhere"] == 2
    assert best.loc[1, "optimism"] == pytest.approx(0.55)
    assert best.loc[0, "best_group"] == "a>b" and best.loc[0, "optimism"] == pytest.approx(0.0)
    assert best.loc[0, "mean_over_keys_elsewhere"] == pytest.approx(((0.6 + 0.5 + 0.95) / 3 + (1.5 + 0.7) / 4) / 2)
    # a key read on no other collection has no out-of-sample figure
    assert best.loc[2, "best_group"] == "only>here" and best.loc[2, "n_elsewhere"] == 0
    assert np.isnan(best.loc[2, "accuracy_elsewhere_mean"])
    with pytest.raises(StudyError, match="at least two collections"):
        best_keys_out_of_sample(pd.DataFrame(rows[:3]))


def test_the_best_keys_over_collections_study_each_seed(tmp_path):
    ds = Dataset(tmp_path / "ds", create=True)
    for seed in (4, 7):
        for ground in ("foil", "rubber"):
            ds.add_run(make_run(80, run_id=f"random-{ground}-{seed}", ground=ground, seed=seed, agent="random"))
    per_key, best = best_keys_over_collections(ds, n_splits=3, conditions=["ground|sensors+gait"])
    assert sorted(per_key["collection_seed"].unique()) == [4, 7] and sorted(best["chosen_on"]) == [4, 7]
    seven = key_accuracies(ds.epochs(run=["random-foil-7", "random-rubber-7"], derived=[EPOCH_FEATURES]),
                           n_splits=3, conditions=["ground|sensors+gait"])
    pd.testing.assert_frame_equal(per_key[per_key["collection_seed"] == 7].drop(columns="collection_seed")
                                  .reset_index(drop=True), seven)
