"""Resampling that respects time: block lengths from the data's autocorrelation, labels permuted by blocks.

Each ground of the paper's design is one run in time, so neighbouring
epochs are not exchangeable. :func:`residual_autocorrelation` measures how
far the features of a run remember their past once each (run, gait) mean
is removed; :func:`block_length` turns it into a block length by a stated
rule (five integrated autocorrelation times); :func:`permuted_block_labels` draws ground labels permuted by blocks
of consecutive epochs, the null that keeps the runs' local dependence.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pandas as pd

#: The longest lag, epochs, that :func:`block_length` looks at.
MAX_LAG = 200
#: Blocks are this many integrated autocorrelation times long (:func:`block_length`).
TIMES_PER_BLOCK = 5


class Autocorrelation(NamedTuple):
    """Features' autocorrelation at lags 0..max_lag, averaged over features and runs."""

    mean_abs: np.ndarray  #: of the absolute autocorrelations, shape (max_lag + 1,)
    mean: np.ndarray  #: of the signed ones, shape (max_lag + 1,)
    n: float  #: the mean number of epochs per run, for the white-noise band 2 / sqrt(n)


def residual_autocorrelation(values: np.ndarray, run: np.ndarray, epoch: np.ndarray, gait: np.ndarray | None = None,
                             *, max_lag: int = MAX_LAG) -> Autocorrelation:
    """The mean (absolute and signed) autocorrelation of features at lags 0..max_lag.

    Each feature is centred on its (run, gait) mean, so that neither the
    grounds (one run each) nor the random gait sequence count as memory,
    and scaled by its standard deviation within the run. At lag L, the
    autocorrelation of a run's feature is the mean of z_t z_{t+L} over the
    epochs t of that run where both are present (gaps, e.g. discarded
    epochs, are left out, not closed); the result averages it, and its
    absolute value, over features and runs, weighting each run by its pairs.

    Parameters
    ----------
    values : ndarray of shape (n, d)
        Features of usable epochs; rows with a NaN are left out.
    run, epoch : ndarray of shape (n,)
        Each row's run and epoch number (an integer, consecutive epochs differ by 1).
    gait : ndarray of shape (n,), optional
        Each row's gait.
    max_lag : int

    Returns
    -------
    Autocorrelation
        Lag 0 is 1 where there are data.
    """
    values = np.asarray(values, dtype=np.float64)
    frame = pd.DataFrame(values)
    keys = [pd.Series(run).astype(str).to_numpy()] + ([] if gait is None else [pd.Series(gait).astype(str).to_numpy()])
    centred = (frame - frame.groupby(keys).transform("mean")).to_numpy()
    total = np.zeros(max_lag + 1)
    signed = np.zeros(max_lag + 1)
    weight = np.zeros(max_lag + 1)
    lengths = []
    run_codes = pd.factorize(pd.Series(run).astype(str))[0]
    epoch = np.asarray(epoch, dtype=np.int64)
    for r in range(run_codes.max() + 1 if len(run_codes) else 0):
        rows = np.flatnonzero(run_codes == r)
        e = epoch[rows] - epoch[rows].min()
        grid = np.full((e.max() + 1, values.shape[1]), np.nan)
        grid[e] = centred[rows]
        sd = np.nanstd(grid, axis=0)
        grid = grid / np.where(sd > 0, sd, np.nan)
        lengths.append(len(rows))
        for lag in range(min(max_lag, len(grid) - 1) + 1):
            prod = grid[:len(grid) - lag] * grid[lag:]
            present = np.isfinite(prod)
            pairs = present.sum(axis=0)
            used = pairs > 0
            if not used.any():
                continue
            acf = np.nansum(prod, axis=0)[used] / pairs[used]
            n_pairs = pairs[used].mean()
            total[lag] += np.abs(acf).mean() * n_pairs
            signed[lag] += acf.mean() * n_pairs
            weight[lag] += n_pairs
    with np.errstate(invalid="ignore"):
        return Autocorrelation(total / weight, signed / weight, float(np.mean(lengths)) if lengths else 0.0)


def block_length(acf: Autocorrelation, *, longest: int | None = None) -> int:
    """The block length, epochs, of a block permutation, from the features' autocorrelation.

    The rule: the integrated autocorrelation time tau = 1 + 2 sum_{k=1}^{K}
    rho(k), rho the mean signed autocorrelation, summed up to the lag K
    before the first at which the mean absolute autocorrelation falls below
    2 / sqrt(n) (the 95% band of a white-noise estimate from n epochs;
    beyond it the estimates are noise), or the AR(1) value (1 + rho(1)) /
    (1 - rho(1)) if that is larger; blocks of :data:`TIMES_PER_BLOCK` tau.
    The means of two neighbouring blocks of length b correlate by about
    tau / (4 b) (for AR(1), as rho(1) tends to 1), so blocks of 5 tau leave
    about 0.05: a permutation of such blocks keeps what a run remembers. White noise gives tau = 1, blocks of 5. At least 1, at most
    ``longest``.
    """
    bound = 2.0 / np.sqrt(max(acf.n, 1.0))
    below = np.flatnonzero(np.nan_to_num(acf.mean_abs[1:], nan=0.0) < bound)
    window = int(below[0]) if len(below) else len(acf.mean_abs) - 1  # lags 1..window are above the band
    summed = 1.0 + 2.0 * float(np.nansum(acf.mean[1:window + 1]))
    # The window stops where the estimates sink into their noise, and estimates of a slowly decaying
    # autocorrelation are biased low, so the sum can fall short; the AR(1) reading of lag 1 is a floor.
    rho1 = float(np.clip(np.nan_to_num(acf.mean[1]) if len(acf.mean) > 1 else 0.0, 0.0, 0.99))
    tau = max(1.0, summed, (1.0 + rho1) / (1.0 - rho1))
    found = int(np.ceil(TIMES_PER_BLOCK * tau))
    if longest is not None:
        found = min(found, longest)
    return max(1, found)


def block_ids(run: np.ndarray, epoch: np.ndarray, block_epochs: int) -> np.ndarray:
    """Each row's block of ``block_epochs`` consecutive epochs of its run (``epoch // block_epochs``), numbered 0.."""
    return pd.factorize(pd.Series(run).astype(str) + "/" +
                        (np.asarray(epoch, dtype=np.int64) // block_epochs).astype(str))[0]


def permuted_block_labels(block: np.ndarray, labels: np.ndarray, n_permutations: int,
                          rng: np.random.Generator) -> np.ndarray:
    """Labels permuted by blocks: each block takes the label of another block, all its rows alike.

    Parameters
    ----------
    block : ndarray of int, shape (n,)
        Each row's block (:func:`block_ids`, or any numbering); a block's rows share one label.
    labels : ndarray of shape (n,)
    n_permutations : int
    rng : numpy Generator

    Returns
    -------
    ndarray of shape (n_permutations, n)
        Row p gives each row the label of the block that permutation p put in its block's place.
    """
    block = np.unique(np.asarray(block), return_inverse=True)[1]
    labels = np.asarray(labels)
    n_blocks = block.max() + 1
    first = np.full(n_blocks, -1)
    first[block[::-1]] = np.arange(len(block))[::-1]  # a row of each block
    block_label = labels[first]
    if (labels != block_label[block]).any():
        raise ValueError("a block's rows must share one label")
    perms = rng.permuted(np.tile(np.arange(n_blocks), (n_permutations, 1)), axis=1)
    return block_label[perms][:, block]


__all__ = ["Autocorrelation", "MAX_LAG", "TIMES_PER_BLOCK", "block_ids", "block_length", "permuted_block_labels",
           "residual_autocorrelation"]
