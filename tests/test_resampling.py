"""Block lengths from the autocorrelation and labels permuted by blocks (analyses.resampling)."""

import numpy as np
import pytest

from analyses.resampling import block_ids, block_length, permuted_block_labels, residual_autocorrelation


def ar1(n, phi, d, rng):
    e = np.empty((n, d))
    e[0] = rng.standard_normal(d)
    for t in range(1, n):
        e[t] = phi * e[t - 1] + np.sqrt(1 - phi ** 2) * rng.standard_normal(d)
    return e


@pytest.mark.parametrize("phi, low, high", [(0.0, 5, 6), (0.5, 12, 20), (0.9, 75, 110)])
def test_the_block_length_is_five_autocorrelation_times(phi, low, high):
    # tau = (1 + phi) / (1 - phi) for AR(1): 1, 3 and 19; blocks of 5 tau, over several draws
    for seed in range(3):
        rng = np.random.default_rng(seed)
        values = np.concatenate([ar1(2000, phi, 10, rng) for _ in range(4)])
        run = np.repeat(np.arange(4), 2000)
        epoch = np.tile(np.arange(2000), 4)
        acf = residual_autocorrelation(values, run, epoch, rng.choice(["a", "b"], len(run)))
        assert acf.mean[0] == pytest.approx(1.0) and acf.n == 2000
        assert low <= block_length(acf) <= high
        assert block_length(acf, longest=7) <= 7


def test_a_run_mean_and_gait_means_are_not_memory():
    rng = np.random.default_rng(0)
    run = np.repeat(np.arange(3), 1000)
    gait = rng.choice(["a", "b", "c"], len(run))
    values = rng.standard_normal((len(run), 4)) + 5.0 * run[:, None] + 3.0 * (gait == "b")[:, None]
    acf = residual_autocorrelation(values, run, np.tile(np.arange(1000), 3), gait)
    assert np.abs(acf.mean[1:20]).max() < 0.1 and block_length(acf) == 5


def test_gaps_are_left_out_not_closed():
    # two stretches of a constant far apart: no pair spans the gap, so no lag beyond the stretches is measured
    values = np.r_[np.full(10, 1.0), np.full(10, -1.0)][:, None] + np.random.default_rng(1).normal(0, 0.01, (20, 1))
    epoch = np.r_[np.arange(10), np.arange(100, 110)]
    acf = residual_autocorrelation(values, np.zeros(20), epoch, max_lag=50)
    assert np.isnan(acf.mean[20:90]).all() and np.isfinite(acf.mean[:10]).all()


def test_labels_permuted_by_blocks_keep_each_block_whole_and_its_labels():
    run = np.repeat(["r0", "r1", "r2"], 50)
    epoch = np.tile(np.arange(50), 3)
    labels = np.repeat(["foil", "rubber", "styrofoam"], 50)
    block = block_ids(run, epoch, 10)
    assert len(np.unique(block)) == 15
    perms = permuted_block_labels(block, labels, 30, np.random.default_rng(0))
    assert perms.shape == (30, 150)
    for p in perms:
        for b in np.unique(block):
            assert len(set(p[block == b])) == 1  # a block moves whole
        assert sorted(p) == sorted(labels)  # equal blocks: the label counts stay
    assert (perms != labels).any(axis=1).mean() > 0.9
    with pytest.raises(ValueError, match="share one label"):
        permuted_block_labels(np.zeros(4, dtype=int), np.array(["a", "a", "b", "b"]), 2, np.random.default_rng(0))
