"""The internal value of an epoch (paper, Section 3.4): v = -tumbled - 0.4 irregularity + 0.1 speed - 0.1."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from puppy_data.dataset import Dataset
from puppy_data.run import Run
from puppy_data.schema import EPOCH_SAMPLES, SAMPLE_PERIOD_NS
from puppy_models.value import EPOCH_VALUES, KNEES, ValueFunction, epoch_values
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


def test_identical_periods_upright_and_still_give_the_offset():
    c = ValueFunction().components(epoch(np.sin(np.linspace(0, 6, 50))))
    assert c["irregularity"][0] == 0 and c["tumbled"][0] == 0 and c["speed"][0] == 0
    assert c["value"][0] == pytest.approx(-0.1)


def test_a_second_period_mirroring_the_first_is_fully_irregular():
    c = ValueFunction().components(epoch(np.sin(np.linspace(0, 6, 50)), second=lambda a: 2 * a.mean() - a))
    assert c["irregularity"][0] == pytest.approx(1.0)
    assert c["value"][0] == pytest.approx(-0.5)


def test_irregularity_does_not_depend_on_the_knee_amplitude():
    shape = np.sin(np.linspace(0, 6, 50))
    louder = lambda a: a.mean() + 1.3 * (a - a.mean())  # noqa: E731 - the second period swings wider
    small = ValueFunction().components(epoch(0.1 * shape, second=louder))
    large = ValueFunction().components(epoch(10 * shape, second=louder))
    assert 0 < small["irregularity"][0] == pytest.approx(large["irregularity"][0])


def test_knees_that_do_not_move_count_as_regular():
    assert ValueFunction().components(epoch(np.zeros(50)))["irregularity"][0] == 0


def test_tumbled_from_acc_z_costs_one():
    upright = ValueFunction().components(epoch(np.zeros(50), acc_z=9.81))
    on_its_side = ValueFunction().components(epoch(np.zeros(50), acc_z=0.5))
    assert upright["tumbled"][0] == 0 and on_its_side["tumbled"][0] == 1
    assert on_its_side["value"][0] == pytest.approx(upright["value"][0] - 1)


def test_speed_is_normalised_to_the_maximum_and_clipped():
    f = ValueFunction(speed_max_m_s=0.25)
    speeds = [f.components(epoch(np.zeros(50), speed_m_s=v))["speed"][0] for v in (0.125, 0.25, 0.6)]
    assert speeds == pytest.approx([0.5, 1.0, 1.0])
    assert f.components(epoch(np.zeros(50), speed_m_s=0.25))["value"][0] == pytest.approx(0.0)


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, (4, EPOCH_SAMPLES), elements=st.floats(-3, 3)),
       st.floats(-12, 12), st.floats(0, 1), st.sampled_from([(1.0, 0.4, 0.1), (-1.0, -0.4, -0.1), (0.5, -2.0, 0.3)]))
def test_the_value_stays_in_its_bounds_whatever_the_signs_of_the_weights(knees, acc_z, speed, weights):
    arrays_ = epoch(np.zeros(50), acc_z=acc_z, speed_m_s=speed)
    for name, row in zip(KNEES, knees):
        arrays_[name] = row[None]
    f = ValueFunction(**dict(zip(("tumble_weight", "irregularity_weight", "speed_weight"), weights)))
    c = f.components(arrays_)
    low, high = f.bounds
    assert 0 <= c["irregularity"][0] <= 1
    assert low <= c["value"][0] <= high


def test_the_bounds_are_reached():
    assert ValueFunction().bounds == pytest.approx((-1.5, 0.0))  # tumbled and irregular; at full speed
    assert ValueFunction(tumble_weight=-1.0, speed_weight=-0.1).bounds == pytest.approx((-0.6, 0.9))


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
