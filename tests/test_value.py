"""The internal value of an epoch (paper, Section 3.4): v = -tumbled - 0.4 irregularity + 0.1 speed - 0.1."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from puppy_data.dataset import Dataset
from puppy_data.run import Run
from puppy_data.schema import EPOCH_SAMPLES, SAMPLE_PERIOD_NS
from puppy_models.value import (
    DEFAULT_IRREGULARITY_READING,
    EPOCH_VALUES,
    IRREGULARITY_READINGS,
    KNEES,
    ValueFunction,
    epoch_values,
    recorded_value_function,
)
from signals import make_run

SECONDS = (EPOCH_SAMPLES - 1) * SAMPLE_PERIOD_NS * 1e-9  # first to last sample


def epoch(knee_period=None, *, second=None, acc_z=9.81, speed_m_s=0.0, n=1):
    """Arrays of shape (n, 100): knees repeating ``knee_period`` (50 samples) unless ``second`` is given."""
    rng = np.random.default_rng(0)
    out = {}
    for i, name in enumerate(KNEES):
        a = rng.normal(size=50) if knee_period is None else knee_period + i
        b = a if second is None else second(a)
        out[name] = np.tile(np.concatenate([a, b]), (n, 1))
    out["acc_z"] = np.full((n, EPOCH_SAMPLES), acc_z, dtype=float)
    out["pos_x"] = np.tile(np.linspace(0, speed_m_s * SECONDS, EPOCH_SAMPLES), (n, 1))
    out["pos_y"] = np.full((n, EPOCH_SAMPLES), 3.0)
    return out


def test_identical_periods_are_fully_irregular_by_the_postprints_words():
    # the corrected Section 3.4: "1 for identical patterns during both periods"
    c = ValueFunction().components(epoch(np.sin(np.linspace(0, 6, 50))))
    assert c["irregularity"][0] == 1 and c["tumbled"][0] == 0 and c["speed"][0] == 0
    assert c["value"][0] == pytest.approx(-0.5)


def test_identical_periods_upright_and_still_give_the_offset_in_the_dissimilarity_reading():
    c = ValueFunction(irregularity_reading="dissimilarity").components(epoch(np.sin(np.linspace(0, 6, 50))))
    assert c["irregularity"][0] == 0 and c["tumbled"][0] == 0 and c["speed"][0] == 0
    assert c["value"][0] == pytest.approx(-0.1)


def test_a_second_period_mirroring_the_first_is_fully_irregular_in_the_dissimilarity_reading():
    mirrored = epoch(np.sin(np.linspace(0, 6, 50)), second=lambda a: 2 * a.mean() - a)
    c = ValueFunction(irregularity_reading="dissimilarity").components(mirrored)
    assert c["irregularity"][0] == pytest.approx(1.0)
    assert c["value"][0] == pytest.approx(-0.5)
    default = ValueFunction().components(mirrored)
    assert default["irregularity"][0] == pytest.approx(0.0, abs=1e-12)
    assert default["value"][0] == pytest.approx(-0.1)


@pytest.mark.parametrize("reading", IRREGULARITY_READINGS)
def test_irregularity_does_not_depend_on_the_knee_amplitude(reading):
    shape = np.sin(np.linspace(0, 6, 50))
    louder = lambda a: a.mean() + 1.3 * (a - a.mean())  # noqa: E731 - the second period swings wider
    f = ValueFunction(irregularity_reading=reading)
    small = f.components(epoch(0.1 * shape, second=louder))
    large = f.components(epoch(10 * shape, second=louder))
    assert 0 < small["irregularity"][0] < 1
    assert small["irregularity"][0] == pytest.approx(large["irregularity"][0])


def test_the_two_readings_add_up_to_one():
    knees = epoch(None, second=lambda a: np.roll(a, 7))  # random knees, the second period shifted
    d = ValueFunction(irregularity_reading="dissimilarity").components(knees)["irregularity"]
    s = ValueFunction(irregularity_reading="similarity").components(knees)["irregularity"]
    assert 0 < d[0] < 1 and s[0] == pytest.approx(1 - d[0])


def test_knees_that_do_not_move_count_as_identical_periods():
    assert ValueFunction().components(epoch(np.zeros(50)))["irregularity"][0] == 1
    assert ValueFunction(irregularity_reading="dissimilarity").components(epoch(np.zeros(50)))["irregularity"][0] == 0


def test_an_unknown_reading_is_refused_naming_the_readings():
    with pytest.raises(ValueError, match="irregularity_reading must be similarity or dissimilarity .*'postprint'"):
        ValueFunction(irregularity_reading="postprint")


def test_a_value_function_recorded_before_the_reading_was_an_option_reads_as_dissimilarity():
    assert ValueFunction().irregularity_reading == DEFAULT_IRREGULARITY_READING == "similarity"
    for f in (ValueFunction(), ValueFunction(irregularity_reading="dissimilarity", offset=-0.2)):
        assert ValueFunction.from_dict(f.to_dict()) == f
    old = {k: v for k, v in ValueFunction().to_dict().items() if k != "irregularity_reading"}
    assert ValueFunction.from_dict(old) == ValueFunction(irregularity_reading="dissimilarity")
    assert recorded_value_function({"value_function": old}).irregularity_reading == "dissimilarity"
    assert recorded_value_function({}) == ValueFunction()  # no function recorded (an imported log): the default
    assert ValueFunction().variant == ""
    assert ValueFunction(irregularity_reading="dissimilarity").variant == "dissimilarity"


def test_tumbled_from_acc_z_costs_one():
    upright = ValueFunction().components(epoch(np.zeros(50), acc_z=9.81))
    on_its_side = ValueFunction().components(epoch(np.zeros(50), acc_z=0.5))
    assert upright["tumbled"][0] == 0 and on_its_side["tumbled"][0] == 1
    assert on_its_side["value"][0] == pytest.approx(upright["value"][0] - 1)


def test_speed_is_normalised_to_the_maximum_and_clipped():
    f = ValueFunction(speed_max_m_s=0.25)
    speeds = [f.components(epoch(np.zeros(50), speed_m_s=v))["speed"][0] for v in (0.125, 0.25, 0.6)]
    assert speeds == pytest.approx([0.5, 1.0, 1.0])
    # still knees are identical periods: irregular by the postprint's words, regular by the dissimilarity
    assert f.components(epoch(np.zeros(50), speed_m_s=0.25))["value"][0] == pytest.approx(-0.4)
    old = ValueFunction(speed_max_m_s=0.25, irregularity_reading="dissimilarity")
    assert old.components(epoch(np.zeros(50), speed_m_s=0.25))["value"][0] == pytest.approx(0.0)


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, (4, EPOCH_SAMPLES), elements=st.floats(-3, 3)),
       st.floats(-12, 12), st.floats(0, 1), st.sampled_from([(1.0, 0.4, 0.1), (-1.0, -0.4, -0.1), (0.5, -2.0, 0.3)]),
       st.sampled_from(IRREGULARITY_READINGS))
def test_the_value_stays_in_its_bounds_whatever_the_signs_of_the_weights(knees, acc_z, speed, weights, reading):
    arrays_ = epoch(np.zeros(50), acc_z=acc_z, speed_m_s=speed)
    for name, row in zip(KNEES, knees):
        arrays_[name] = row[None]
    f = ValueFunction(**dict(zip(("tumble_weight", "irregularity_weight", "speed_weight"), weights)),
                      irregularity_reading=reading)
    c = f.components(arrays_)
    low, high = f.bounds
    assert 0 <= c["irregularity"][0] <= 1
    assert low <= c["value"][0] <= high


@pytest.mark.parametrize("reading", IRREGULARITY_READINGS)
def test_the_bounds_are_reached(reading):
    f = ValueFunction(irregularity_reading=reading)
    assert f.bounds == pytest.approx((-1.5, 0.0))  # tumbled and irregular; at full speed
    assert ValueFunction(tumble_weight=-1.0, speed_weight=-0.1, irregularity_reading=reading).bounds == \
        pytest.approx((-0.6, 0.9))
    # the lowest: tumbled, still, fully irregular; the highest: upright, at full speed, fully regular
    shape = np.sin(np.linspace(0, 6, 50))
    identical, mirrored = shape, lambda a: 2 * a.mean() - a
    irregular = epoch(identical, acc_z=0.0) if reading == "similarity" else epoch(identical, second=mirrored, acc_z=0.0)
    regular = epoch(identical, second=mirrored, speed_m_s=0.25) if reading == "similarity" else \
        epoch(identical, speed_m_s=0.25)
    assert f.components(irregular)["value"][0] == pytest.approx(f.bounds[0])
    assert f.components(regular)["value"][0] == pytest.approx(f.bounds[1], abs=1e-12)


def test_one_epoch_and_a_table_of_epochs_give_bit_identical_values():
    run = make_run(12, tumble_every=5)
    table = epoch_values(run)
    arrays_ = run.epoch_arrays(["knee_fl", "knee_fr", "knee_hl", "knee_hr", "acc_z", "pos_x", "pos_y"])
    f = ValueFunction()
    one_by_one = [f({k: v[i] for k, v in arrays_.items()}) for i in range(len(table))]
    assert np.array_equal(one_by_one, table["value"].to_numpy())


def test_every_epoch_has_a_value_but_in_a_run_without_coordinates():
    sim = epoch_values(make_run(3))
    assert list(sim.columns) == ["run_id", "epoch", "value", "value_tumbled", "irregularity", "speed"]
    assert np.isfinite(sim["value"]).all()
    real = epoch_values(make_run(3, truth=False))
    assert real["speed"].isna().all() and real["value"].isna().all()
    assert np.isfinite(real["irregularity"]).all()


def test_an_incomplete_epoch_has_no_value():
    full = make_run(3)
    cut = Run(full.meta, full.t_ns[:250], {k: v[:250] for k, v in full.channels.items()},
              [e for e in full.events if e.t_ns < full.t_ns[250]])
    values = epoch_values(cut)["value"].to_numpy()
    assert np.isfinite(values[:2]).all() and np.isnan(values[2])


def test_a_run_recorded_with_another_value_function_is_valued_with_it():
    run = make_run(3)
    meta = type(run.meta).from_dict({**run.meta.to_dict(), "parameters": {
        "value_function": ValueFunction(offset=-0.5).to_dict()}})
    shifted = epoch_values(Run(meta, run.t_ns, run.channels, run.events))["value"]
    assert np.allclose(shifted - epoch_values(run)["value"], -0.4)


def test_a_run_recorded_before_the_reading_was_an_option_keeps_the_dissimilarity_reading():
    run = make_run(3)
    old = {k: v for k, v in ValueFunction().to_dict().items() if k != "irregularity_reading"}
    meta = type(run.meta).from_dict({**run.meta.to_dict(), "parameters": {"value_function": old}})
    before = epoch_values(Run(meta, run.t_ns, run.channels, run.events))["irregularity"].to_numpy()
    now = epoch_values(run)["irregularity"].to_numpy()  # make_run records no function: the default
    assert np.all((0 < before) & (before < 1))
    np.testing.assert_allclose(now, 1 - before)


def test_values_cached_under_the_old_version_are_recomputed_by_the_postprints_reading(tmp_path):
    import dataclasses

    ds = Dataset(tmp_path / "ds", create=True)
    ds.add_run(make_run(4, run_id="a"))
    # what VALUE_VERSION 1 cached: the dissimilarity, for a run that records no value function
    old = dataclasses.replace(EPOCH_VALUES, version=1, compute=lambda d, r: epoch_values(
        d.read_run(r), ValueFunction(irregularity_reading="dissimilarity")))
    cached = ds.epochs(derived=[old])["irregularity"].to_numpy()
    now = ds.epochs(derived=[EPOCH_VALUES])["irregularity"].to_numpy()
    np.testing.assert_allclose(now, 1 - cached)


def test_runs_of_the_two_readings_are_cached_apart(tmp_path):
    ds = Dataset(tmp_path / "ds", create=True)
    run = make_run(4, run_id="a")
    for run_id, reading in (("similar", "similarity"), ("dissimilar", "dissimilarity")):
        meta = type(run.meta).from_dict({**run.meta.to_dict(), "run_id": run_id, "parameters": {
            "value_function": ValueFunction(irregularity_reading=reading).to_dict()}})
        ds.add_run(Run(meta, run.t_ns, run.channels, run.events))
    epochs = ds.epochs(derived=[EPOCH_VALUES]).sort_values(["run_id", "epoch"])
    similar = epochs.loc[epochs["run_id"] == "similar", "irregularity"].to_numpy()
    dissimilar = epochs.loc[epochs["run_id"] == "dissimilar", "irregularity"].to_numpy()
    np.testing.assert_allclose(similar, 1 - dissimilar)
    again = Dataset(ds.path).epochs(derived=[EPOCH_VALUES]).sort_values(["run_id", "epoch"])
    np.testing.assert_array_equal(again["irregularity"].to_numpy(), epochs["irregularity"].to_numpy())


def test_a_dataset_derives_the_values_once_and_again_under_a_new_definition(tmp_path, monkeypatch):
    import dataclasses

    import puppy_models.value as value_module

    ds = Dataset(tmp_path / "ds", create=True)
    runs = [make_run(6, run_id="a", tumble_every=3), make_run(4, run_id="b", ground="rubber", seed=1)]
    for run in runs:
        ds.add_run(run)
    derived = ds.epochs(derived=[EPOCH_VALUES])
    for run in runs:
        expected = epoch_values(run)
        got = derived.loc[derived["run_id"] == run.meta.run_id]
        np.testing.assert_array_equal(got["value"].to_numpy(), expected["value"].to_numpy())
    calls = []
    real = value_module.epoch_values
    monkeypatch.setattr(value_module, "epoch_values", lambda run: calls.append(run.meta.run_id) or real(run))
    ds.epochs(derived=[EPOCH_VALUES])
    assert calls == []  # cached, keyed by the raw file's SHA-256 and the version
    newer = dataclasses.replace(EPOCH_VALUES, version=EPOCH_VALUES.version + 1)
    again = ds.epochs(derived=[newer])
    assert calls == ["a", "b"]  # a stale cache is recomputed, never reused
    np.testing.assert_array_equal(again["value"].to_numpy(), derived["value"].to_numpy())
    ds.epochs(derived=[newer])
    assert calls == ["a", "b"]
