"""The eSMC model counts what followed each context and the values that resulted (paper, Sections 3.3-3.4)."""

import gzip
import os
import random

import numpy as np
import orjson
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from puppy_data.errors import PuppyError
from puppy_models.esmc import AO, EsmcError, EsmcModel, Expected, ao_pairs, pack_bits, unpack_bits

A, B, C = AO("crawl", 0b01), AO("crawl", 0b10), AO("trot", 0b01)


def random_stream(n, seed, gaits=("crawl", "trot", "pace"), n_features=3):
    rng = random.Random(seed)
    aos = [AO(rng.choice(gaits), rng.randrange(1 << n_features)) for _ in range(n)]
    values = [round(rng.uniform(-1.5, 0.0), 3) for _ in range(n)]
    return aos, values


def brute_force_counts(aos, h, breaks=()):
    """Transition counts of length-h contexts by scanning the log, spelled out as the paper says."""
    counts = {}
    starts = sorted({0, *breaks, len(aos)})
    for lo, hi in zip(starts, starts[1:]):
        seg = aos[lo:hi]
        for t in range(h, len(seg) - 1):
            key = (tuple(seg[t - h:t + 1]), seg[t + 1])
            counts[key] = counts.get(key, 0) + 1
    return counts


def model_counts(model, h):
    return {(ctx, nxt): c for ctx, nexts in model.transitions_[h].items() for nxt, c in nexts.items()}


# -- counts and probabilities -----------------------------------------------------


def test_counts_and_probabilities_on_a_hand_worked_sequence():
    # A B A B A C: after A came B, B, C; after B came A, A.
    model = EsmcModel(max_history=2, n_features=2).fit([A, B, A, B, A, C])
    assert model.transition_counts([A], h=0) == {B: 2, C: 1}
    assert model.next_distribution([A], h=0) == pytest.approx({B: 2 / 3, C: 1 / 3})
    assert model.next_distribution([B], h=0) == {A: 1.0}
    # h = 1: the context is the current pair and the one before it, oldest first.
    assert model.next_distribution([A, B], h=1) == {A: 1.0}
    assert model.next_distribution([B, A], h=1) == pytest.approx({B: 0.5, C: 0.5})
    # h = 2: (A, B, A) was followed by B then C; (B, A, B) by A.
    assert model.transition_counts([A, B, A], h=2) == {B: 1, C: 1}
    assert model.transition_counts([B, A, B], h=2) == {A: 1}
    assert model.n_contexts(0) == 2 and model.n_contexts(1) == 2 and model.n_contexts(2) == 2
    # Only the last h + 1 pairs of a history matter.
    assert model.next_distribution([C, C, B, A], h=0) == model.next_distribution([A], h=0)
    # A context never seen, or a history too short for h, predicts nothing.
    assert model.next_distribution([C], h=0) == {}
    assert model.next_distribution([A], h=1) == {}
    assert model.most_likely_next([C]) is None


def test_most_likely_next_uses_the_longest_seen_context():
    model = EsmcModel(max_history=2, n_features=2).fit([A, B, A, B, A, C])
    # After A alone, B is more likely; after (B, A) B and C tie, the smaller pair wins.
    assert model.most_likely_next([A], h=0) == B
    assert model.most_likely_next([B, A], h=1) == B
    assert model.most_likely_next([A, B]) == A
    # Default h: the longest context that was seen; (C, B, A) was not, (B, A) was.
    assert model.next_distribution([C, B, A]) == model.next_distribution([B, A], h=1)
    # The model's own history is the default: after ...A, C the last context is new.
    assert model.history_ == (B, A, C)
    assert model.next_distribution() == {}


def test_the_most_likely_pair_does_not_depend_on_the_order_of_experience():
    one = EsmcModel(max_history=0, n_features=2).fit([A, B, A, C])
    two = EsmcModel(max_history=0, n_features=2).fit([A, C, A, B])
    assert one.most_likely_next([A]) == two.most_likely_next([A]) == B


# -- values -------------------------------------------------------------------------


def test_value_of_an_action_is_the_mean_of_the_values_that_followed_it_in_the_context():
    #               t: 0     1     2     3     4     5
    aos = [A, B, A, C, A, B]
    values = [0.0, -0.2, -0.9, -0.5, -0.3, -0.4]
    model = EsmcModel(max_history=1, n_features=2).fit(aos, values)
    # After context [A] (t = 0, 2, 4) came B (v=-0.2), C (v=-0.5), B (v=-0.4).
    rec = model.action_values([A], h=0)
    assert rec["crawl"].n == 2 and rec["crawl"].mean == pytest.approx(-0.3)
    assert rec["trot"].n == 1 and rec["trot"].mean == pytest.approx(-0.5)
    # After [B] (t = 1) came A with v = -0.9; after [C] (t = 3) came A with -0.3.
    assert model.action_values([B], h=0)["crawl"] == (1, pytest.approx(-0.9))
    assert model.action_values([C], h=0)["crawl"] == (1, pytest.approx(-0.3))
    # The value of the very first epoch follows no context and is recorded nowhere.
    assert sum(r[0] for table in model.values_ for recs in table.values() for r in recs.values()) == 5 + 4
    # The sum is kept exactly, not averaged away: n and sum are stored.
    assert model.values_[0][(A,)]["crawl"] == (2, -0.2 + -0.4)


def test_longest_matching_history_is_preferred_per_action():
    # [A] was followed by crawl (B) twice and once by trot (C); the longer context
    # [C, A] was followed only by crawl, with a value that differs from [A]'s mean.
    aos = [A, B, C, A, B, A, C]
    values = [0.0, -0.1, -0.2, -0.3, -0.8, -0.5, -0.6]
    model = EsmcModel(max_history=1, n_features=2).fit(aos, values)
    exp = model.expected_values([C, A], actions=["crawl", "trot", "pace"], selection="per-action")
    assert list(exp) == ["crawl", "trot", "pace"]
    # crawl was tried after [C, A] (t = 3 -> B, v = -0.8): h = 1 wins over [A]'s mean.
    assert exp["crawl"] == Expected(pytest.approx(-0.8), 1, 1)
    # trot was never tried after [C, A], but after [A] (t = 5 -> C, v = -0.6): h = 0.
    assert exp["trot"] == Expected(pytest.approx(-0.6), 0, 1)
    # pace was never tried anywhere.
    assert exp["pace"] is None
    # With only [A] known, crawl's value is the h = 0 mean of -0.1 and -0.8.
    assert model.expected_values([A], actions=["crawl"], selection="per-action")["crawl"] == \
        Expected(pytest.approx(-0.45), 0, 2)
    # An unseen history gives no values at all.
    assert model.expected_values([AO("pace", 3)], actions=["crawl"], selection="per-action") == {"crawl": None}
    # Default actions: every gait with a value record.
    assert list(model.expected_values([C, A], selection="per-action")) == ["crawl", "trot"]


def test_the_longest_matching_context_decides_alone_per_context():
    aos = [A, B, C, A, B, A, C]
    values = [0.0, -0.1, -0.2, -0.3, -0.8, -0.5, -0.6]
    model = EsmcModel(max_history=1, n_features=2).fit(aos, values)
    exp = model.expected_values([C, A], actions=["crawl", "trot", "pace"], selection="per-context")
    # [C, A] holds crawl only: trot's value from [A] is not used
    assert exp == {"crawl": Expected(pytest.approx(-0.8), 1, 1), "trot": None, "pace": None}
    # where the longest context is unknown, the next shorter one that holds values decides
    assert model.expected_values([A, A], actions=["crawl", "trot"], selection="per-context") == \
        model.expected_values([A], actions=["crawl", "trot"]) == \
        {"crawl": Expected(pytest.approx(-0.45), 0, 2), "trot": Expected(pytest.approx(-0.6), 0, 1)}
    with pytest.raises(EsmcError, match="unknown selection"):
        model.expected_values([A], selection="longest")


def test_last_value_is_the_value_of_the_most_recent_epoch():
    model = EsmcModel(max_history=1, n_features=2)
    assert model.update(A, -0.25).last_value_ == -0.25
    assert model.update(B, None).last_value_ is None
    assert model.reset_history().last_value_ is None


def test_epochs_without_a_value_are_counted_but_not_valued():
    model = EsmcModel(max_history=0, n_features=2).fit([A, B, A, B], values=None)
    assert model.transition_counts([A]) == {B: 2}
    assert model.expected_values([A], ["crawl"]) == {"crawl": None}
    model.update(A, None).update(B, -0.5)
    assert model.action_values([A], h=0)["crawl"] == (1, -0.5)


# -- breaks ------------------------------------------------------------------------


def test_a_break_stops_the_history_from_bridging_the_gap():
    aos = [A, B, A, C, B, A]
    model = EsmcModel(max_history=2, n_features=2).fit(aos, breaks=[3])
    # Nothing followed [A] across the break (A at t=2, C at t=3).
    assert model.transition_counts([A], h=0) == {B: 1}
    # C, the first epoch after the break, follows no context.
    assert all(nxt != C for h in range(3) for _, nxt in model_counts(model, h))
    for h in range(3):
        assert model_counts(model, h) == brute_force_counts(aos, h, breaks=[3])
    # The history after the break starts afresh.
    assert model.history_ == (C, B, A)


def test_breaks_given_as_a_mask_or_as_reset_history_calls_agree():
    aos, values = random_stream(60, seed=3)
    mask = np.zeros(60, bool)
    mask[[10, 11, 40]] = True
    by_index = EsmcModel(n_features=3).fit(aos, values, breaks=[10, 11, 40])
    by_mask = EsmcModel(n_features=3).fit(aos, values, breaks=mask)
    online = EsmcModel(n_features=3)
    for i, (ao, v) in enumerate(zip(aos, values)):
        if mask[i]:
            online.reset_history()
        online.update(ao, v)
    assert by_index.state_equal(by_mask) and by_index.state_equal(online)
    for h in range(5):
        assert model_counts(by_index, h) == brute_force_counts(aos, h, breaks=[10, 11, 40])


# -- one code path online and offline --------------------------------------------------


def test_replaying_a_logged_run_rebuilds_the_online_model_exactly():
    aos, values = random_stream(500, seed=1)
    online = EsmcModel(n_features=3)
    for ao, v in zip(aos, values):
        online.update(ao, v)
    offline = EsmcModel(n_features=3).fit(aos, values)
    assert offline.state_equal(online)
    # The sums are bit-identical, not merely close.
    assert offline.values_ == online.values_
    # In chunks, with partial_fit continuing the history across chunks.
    chunked = EsmcModel(n_features=3)
    for lo in range(0, 500, 77):
        chunked.partial_fit(aos[lo:lo + 77], values[lo:lo + 77])
    assert chunked.state_equal(online)
    # fit forgets what came before.
    assert EsmcModel(n_features=3).fit(aos[:10]).fit(aos, values).state_equal(online)


def test_observe_packs_the_feature_levels():
    levels = np.array([1, 0, 1, 1, 0, 0, 0, 0, 0, 1])
    model = EsmcModel().observe("crawl", levels, -0.1)
    assert model.history_ == (AO("crawl", 0b1000001101),)
    with pytest.raises(EsmcError, match="expected 10 feature levels"):
        model.observe("crawl", levels[:9])


def test_feature_i_is_bit_i():
    assert pack_bits([1, 0, 0]) == 1 and pack_bits([0, 0, 1]) == 4
    levels = np.random.default_rng(0).integers(0, 2, (20, 10))
    pairs = ao_pairs(["trot"] * 20, levels)
    assert [p.bits for p in pairs] == [pack_bits(row) for row in levels]
    assert all((p.levels(10) == row).all() for p, row in zip(pairs, levels))
    assert (unpack_bits(pack_bits([0, 1, 1, 0]), 4) == [0, 1, 1, 0]).all()
    with pytest.raises(EsmcError, match="0 or 1"):
        pack_bits([0, 2])
    with pytest.raises(EsmcError, match="3 gaits but 20 rows"):
        ao_pairs(["trot"] * 3, levels)


# -- memory ---------------------------------------------------------------------------


def test_memory_grows_with_the_contexts_seen_not_with_the_possible_ones():
    aos, values = random_stream(2000, seed=5, n_features=10)
    model = EsmcModel().fit(aos, values)
    # 3 gaits x 2^10 observations make ~10^16 possible length-5 contexts; ~2000 are stored.
    assert model.n_contexts() <= len(aos) * (model.max_history + 1)
    for h in range(5):
        assert model.n_contexts(h) == len({tuple(aos[t - h:t + 1]) for t in range(h, len(aos) - 1)})
    # A run that repeats itself stores its few contexts once.
    loop = EsmcModel().fit([A, B, C] * 1000)
    assert [loop.n_contexts(h) for h in range(5)] == [3] * 5


# -- input checks ---------------------------------------------------------------------


@pytest.mark.parametrize("ao, match", [
    (("crawl", 1 << 10), "do not fit n_features=10"),
    (("crawl", -1), "do not fit"),
    (("", 0), "non-empty str"),
    (("crawl", 1.0), "must be an int"),
    (("crawl", True), "must be an int"),
    ("crawl", "expected an action-observation pair"),
])
def test_a_bad_pair_is_refused_with_what_was_received(ao, match):
    with pytest.raises(EsmcError, match=match):
        EsmcModel().update(ao, 0.0)


def test_bad_values_and_breaks_are_refused():
    model = EsmcModel(n_features=2)
    with pytest.raises(EsmcError, match="finite"):
        model.update(A, float("nan"))
    with pytest.raises(EsmcError, match="2 pairs but 1 values"):
        model.fit([A, B], [0.0])
    with pytest.raises(EsmcError, match=r"break indices must lie in \[0, 2\)"):
        model.fit([A, B], breaks=[2])
    with pytest.raises(EsmcError, match="h must be an int in"):
        model.next_distribution([A], h=5)
    with pytest.raises(EsmcError, match=r"max_history must be in \[0, 100\]"):
        EsmcModel(max_history=-1).update(A)
    # Both habits of catching work: the toolkit's and scikit-learn's.
    assert issubclass(EsmcError, PuppyError) and issubclass(EsmcError, ValueError)


# -- save and load ----------------------------------------------------------------------


@pytest.mark.parametrize("name", ["model.json", "model.json.gz"])
def test_save_load_round_trip_is_exact_and_learning_continues_identically(tmp_path, name):
    aos, values = random_stream(400, seed=7)
    values = [v / 3 for v in values]  # sums with long binary expansions
    model = EsmcModel(n_features=3).fit(aos[:300], values[:300], breaks=[50])
    loaded = EsmcModel.load(model.save(tmp_path / name))
    assert loaded.state_equal(model)
    assert loaded.get_params() == model.get_params()
    for m in (model, loaded):
        m.partial_fit(aos[300:], values[300:])
    assert loaded.state_equal(model)
    assert loaded.expected_values(actions=["crawl", "trot", "pace"]) == \
        model.expected_values(actions=["crawl", "trot", "pace"])
    # Saving again gives the same bytes: the file is a function of the model.
    assert model.save(tmp_path / ("b" + name)).read_bytes() == loaded.save(tmp_path / ("c" + name)).read_bytes()


def test_a_table_value_column_with_missing_values_can_be_fitted_as_it_is():
    epochs = pd.DataFrame({"value": [-0.3, np.nan, -0.1]})  # NaN: an epoch without a value
    model = EsmcModel(n_features=2).fit([A, B, A], values=epochs["value"])
    assert model.state_equal(EsmcModel(n_features=2).fit([A, B, A], values=[-0.3, None, -0.1]))
    assert model.expected_values([A], actions=["crawl"])["crawl"] is None  # B followed A, without a value
    assert model.expected_values([B], actions=["crawl"])["crawl"].value == -0.1


def test_a_saved_model_gets_the_permissions_of_any_new_file(tmp_path):
    mask = os.umask(0o022)
    try:
        path = EsmcModel(n_features=2).fit([A, B]).save(tmp_path / "m.json")
    finally:
        os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o644
    assert [p.name for p in tmp_path.iterdir()] == ["m.json"]  # no temporary file left


def test_an_empty_model_round_trips(tmp_path):
    model = EsmcModel(max_history=2, n_features=4)
    loaded = EsmcModel.load(model.save(tmp_path / "m.json"))
    assert loaded.state_equal(model) and loaded.n_updates_ == 0


def test_a_file_of_another_format_version_is_refused(tmp_path):
    path = EsmcModel(n_features=2).fit([A, B]).save(tmp_path / "m.json")
    doc = orjson.loads(path.read_bytes())
    doc["format_version"] = 2
    path.write_bytes(orjson.dumps(doc))
    with pytest.raises(EsmcError, match="format version 2 is not supported") as info:
        EsmcModel.load(path)
    assert str(path) in str(info.value)


def _valid_doc():
    aos, values = random_stream(40, seed=2)
    return EsmcModel(max_history=2, n_features=3).fit(aos, values).to_dict()


def _set(path, value):
    def edit(doc):
        target = doc
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value
        return doc
    return edit


@pytest.mark.parametrize("edit", [
    _set(["format"], "something-else"),
    _set(["params"], {"max_history": 2}),
    _set(["params", "max_history"], "4"),
    _set(["params", "max_history"], 10 ** 9),  # would ask for tables by the billion before any check
    _set(["pairs", 0], ["crawl", 99]),
    _set(["pairs", 0], ["crawl"]),
    _set(["pairs"], "nope"),
    _set(["history"], [10 ** 6]),
    _set(["last_value"], "high"),
    _set(["n_updates"], -1),
    _set(["levels"], [[]]),
    _set(["levels", 0, 0, "context"], [0, 1]),
    _set(["levels", 0, 0, "context"], 5),
    _set(["levels", 0, 0, "next"], [[0, 0]]),
    _set(["levels", 0, 0, "next"], []),
    _set(["levels", 0, 0, "next", 0], [0]),
    _set(["levels", 0, 0, "values"], [["crawl", 10 ** 6, 0.0]]),
    _set(["levels", 0, 0, "values"], [["crawl", 1, None]]),
    _set(["levels", 1, 0], "x"),
    _set(["levels", 2], None),
    lambda doc: [doc],
    lambda doc: {k: v for k, v in doc.items() if k != "levels"},
])
def test_a_malformed_file_gives_an_esmc_error_never_another_traceback(tmp_path, edit):
    path = tmp_path / "m.json"
    path.write_bytes(orjson.dumps(edit(_valid_doc())))
    with pytest.raises(EsmcError) as info:
        EsmcModel.load(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("data", [b"", b"{not json", b"\x1f\x8bgarbage", gzip.compress(b"[1, 2", mtime=0), b"null"])
def test_a_file_that_is_not_a_model_gives_an_esmc_error(tmp_path, data):
    path = tmp_path / "m.json"
    path.write_bytes(data)
    with pytest.raises(EsmcError):
        EsmcModel.load(path)


def test_a_missing_file_or_folder_gives_an_esmc_error(tmp_path):
    with pytest.raises(EsmcError, match="cannot read"):
        EsmcModel.load(tmp_path / "absent.json")
    with pytest.raises(EsmcError, match="cannot write"):
        EsmcModel().save(tmp_path / "no" / "such" / "m.json")
    assert list(tmp_path.iterdir()) == []


def test_a_truncated_file_gives_an_esmc_error(tmp_path):
    path = EsmcModel(n_features=3).fit(*random_stream(40, seed=4)).save(tmp_path / "m.json")
    data = path.read_bytes()
    for cut in range(1, len(data), max(1, len(data) // 50)):
        path.write_bytes(data[:cut])
        with pytest.raises(EsmcError):
            EsmcModel.load(path)


# -- properties -------------------------------------------------------------------------

pairs = st.builds(AO, st.sampled_from(["crawl", "trot", "pace"]), st.integers(0, 3))


@settings(max_examples=60, deadline=None)
@given(aos=st.lists(pairs, max_size=60), breaks=st.sets(st.integers(0, 59)), h=st.integers(0, 3))
def test_probabilities_after_every_seen_context_sum_to_one(aos, breaks, h):
    breaks = sorted(b for b in breaks if b < len(aos))
    model = EsmcModel(max_history=3, n_features=2).fit(aos, breaks=breaks)
    assert model_counts(model, h) == brute_force_counts(aos, h, breaks)
    for context in model.contexts(h):
        dist = model.next_distribution(list(context), h=h)
        assert dist and sum(dist.values()) == pytest.approx(1.0)
        assert all(0.0 < p <= 1.0 for p in dist.values())
        assert model.most_likely_next(list(context), h=h) in dist
    # Every epoch but the first of each stretch is counted once per history length it can complete.
    assert model.n_updates_ == len(aos)



values_st = st.one_of(st.none(), st.floats(-2.0, 0.0, allow_nan=False))


@settings(max_examples=40, deadline=None)
@given(stream=st.lists(st.tuples(pairs, values_st, st.booleans()), max_size=50))
def test_fit_equals_updates_and_survives_a_round_trip(tmp_path_factory, stream):
    online = EsmcModel(max_history=2, n_features=2)
    for ao, v, brk in stream:
        if brk:
            online.reset_history()
        online.update(ao, v)
    aos, values, mask = ([x[i] for x in stream] for i in range(3))
    offline = EsmcModel(max_history=2, n_features=2).fit(aos, values, breaks=np.array(mask, dtype=bool))
    assert offline.state_equal(online)
    path = tmp_path_factory.mktemp("m") / "m.json.gz"
    assert EsmcModel.load(online.save(path)).state_equal(online)


def test_the_model_imports_its_file_format_and_not_the_other_way():
    import ast
    from pathlib import Path

    import puppy_models.esmc as package

    def imports(name: str, top_level: bool) -> set[str]:
        tree = ast.parse((Path(package.__file__).parent / f"{name}.py").read_text())
        nodes = tree.body if top_level else [n for f in ast.walk(tree) if isinstance(f, ast.FunctionDef)
                                             for n in ast.walk(f)]
        found = set()
        for node in nodes:
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                found |= {node.module} if node.module else {a.name for a in node.names}
        return found

    assert "modelfile" in imports("model", top_level=True) and "modelfile" not in imports("model", top_level=False)
    assert "model" not in imports("modelfile", top_level=True)
