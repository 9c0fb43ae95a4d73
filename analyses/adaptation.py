"""The adaptation study (the paper's Section 4.2 and Fig. 3): does the eSMC agent learn to walk better?

For each ground, the value v of each learning agent's runs over their
epochs, smoothed as in the paper (:func:`loess`), and its gait-selection
frequencies (shares, :func:`kernel_share`), beside a random-agent run of the
same ground as the baseline; and the mean value over the first and the last
``window`` epochs of each with circular-block-bootstrap 95% confidence
intervals (:func:`block_bootstrap_ci`, blocks chosen from the data by
:func:`politis_white_block`); for an agent that logs its decisions, also the
share of decisions whose chosen action had a random value. The claim "above
random" is read as the difference of last-window means over independent
runs, one per seed (:func:`seeds_difference`), and within one run of each
(:func:`window_difference`); a reading with too few seeds or too short
windows gives no verdict.

Runs are told apart by :class:`Arm`, built once from a run's parameters: the
agent, its learner's variant (for the eSMC agent the reading of the action
selection, :data:`puppy_models.esmc.SELECTIONS`) and the reading of the
value's irregularity (:data:`puppy_models.value.IRREGULARITY_READINGS`).
``str(arm)`` (``esmc:per-context``, ``esmc:per-context:dissimilarity``,
``random``) keys the summary and is what ``--agents`` takes. Each arm is
compared with the baseline valued by its own reading.

Contract: :func:`adaptation_study` returns a JSON-ready summary and, per
ground and arm, the smoothed curves (:func:`run_curves`); it reads the
dataset only. The choices the paper leaves open (which epochs count, the
smoothing, the windows, the bootstrap's blocks, the baseline per reading)
are set out in ``docs/adaptation.md``.
"""

from __future__ import annotations

import zlib
from collections.abc import Iterable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pandas as pd

from puppy_data.dataset import Dataset
from puppy_data.errors import DatasetError
from puppy_data.schema import EventKind, reflex_overrides, run_agent
from puppy_models.baselines import baseline_variant
from puppy_models.esmc import DEFAULT_SELECTION, SELECTIONS
from puppy_models.esmc.learner import SOURCE_CALIBRATING, SOURCE_RANDOM, learner_variant
from puppy_models.value import (
    EPOCH_VALUES,
    IRREGULARITY_READINGS,
    ValueFunction,
    epoch_values,
    recorded_value_function,
)

#: The name runs of the paper's eSMC agent record (collect.agents.AGENTS). The study tells eSMC arms
#: by the learner a run records (:attr:`Arm.selection`), not by this name.
ESMC_AGENT = "esmc"

#: The paper's smoothing window and comparison window, epochs.
PAPER_SPAN = 5000


def loess(y: np.ndarray, span: int, weights: np.ndarray | None = None) -> np.ndarray:
    """Local quadratic regression of ``y`` on its index, in a centred window of ``span`` points.

    Parameters
    ----------
    y : array of shape (n,)
        Equally spaced values; NaN entries get weight 0.
    span : int
        Window length in points (odd lengths are centred exactly; an even
        one is made odd by adding one).
    weights : array of shape (n,), optional
        Extra weights per point (default 1).

    Returns
    -------
    array of shape (n,)
        The fitted value at each point; NaN where the window holds fewer
        than three points of positive weight.
    """
    y = np.asarray(y, dtype=np.float64)
    n = y.size
    w_point = np.ones(n) if weights is None else np.asarray(weights, dtype=np.float64).copy()
    w_point[~np.isfinite(y)] = 0.0
    yv = np.where(w_point > 0, y, 0.0)
    u, tricube = _tricube(span)
    half = tricube.size // 2
    s = [_window_sums(w_point, tricube * u ** k) for k in range(5)]
    t = [_window_sums(w_point * yv, tricube * u ** k) for k in range(3)]
    # Normal equations of the weighted quadratic fit a + b u + c u^2, solved per point.
    a = np.array([[s[0], s[1], s[2]], [s[1], s[2], s[3]], [s[2], s[3], s[4]]]).transpose(2, 0, 1)
    rhs = np.array(t).T
    out = np.full(n, np.nan)
    ok = _window_counts(w_point > 0, half) >= 3
    if ok.any():
        with np.errstate(all="ignore"):
            det = np.linalg.det(a[ok])
            good = np.abs(det) > 1e-12 * np.abs(a[ok]).max(axis=(1, 2)) ** 3
        idx = np.flatnonzero(ok)[good]
        out[idx] = np.linalg.solve(a[idx], rhs[idx][..., None])[:, 0, 0]
    return out


def _tricube(span: int) -> tuple[np.ndarray, np.ndarray]:
    """A centred window of ``span`` points (an even span made odd): offsets scaled to u in (-1, 1) and
    their tricube weights."""
    half = max(int(span) // 2, 1)
    # scaled so that the moment sums of loess stay well conditioned; the weights vanish at |u| = 1
    u = np.arange(-half, half + 1) / (half + 1)
    return u, (1 - np.abs(u) ** 3) ** 3


def _window_sums(series: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """sum_d kernel(d) series[i + d] for every i, d over the centred window (cut off at the ends):
    a correlation, done as an FFT convolution."""
    n, half = series.size, kernel.size // 2
    flipped = kernel[::-1]
    size = n + flipped.size - 1
    nfft = 1 << (size - 1).bit_length()
    full = np.fft.irfft(np.fft.rfft(series, nfft) * np.fft.rfft(flipped, nfft), nfft)[:size]
    return full[half:half + n]


def _window_counts(present: np.ndarray, half: int) -> np.ndarray:
    """How many of the points ``i - half .. i + half`` are ``present``, for every i."""
    n = present.size
    used = np.concatenate([[0], np.cumsum(present)])
    idx = np.arange(n)
    return used[np.minimum(idx + half + 1, n)] - used[np.maximum(idx - half, 0)]


def kernel_share(y: np.ndarray, span: int) -> np.ndarray:
    """The tricube-weighted mean of ``y`` in a centred window of ``span`` points (cut off at the ends).

    A smoother of shares: with ``y`` 0/1 indicators (NaN entries left out)
    it is a mean with non-negative weights, so it lies in [0, 1] wherever it
    is defined, where a local quadratic (:func:`loess`) overshoots at a
    turn. Same window and weights as :func:`loess`; NaN where the window
    holds fewer than three points.
    """
    y = np.asarray(y, dtype=np.float64)
    present = np.isfinite(y)
    _, tricube = _tricube(span)
    half = tricube.size // 2
    # a direct sum, not an FFT: sums of non-negative terms, so the weighted sum of the ones never
    # exceeds the sum of the weights, not even by a rounding
    weight = np.convolve(present.astype(np.float64), tricube, "full")[half:half + y.size]
    total = np.convolve(np.where(present, y, 0.0), tricube, "full")[half:half + y.size]
    out = np.full(y.size, np.nan)
    ok = _window_counts(present, half) >= 3
    out[ok] = total[ok] / weight[ok]
    return out


def block_bootstrap_ci(values: np.ndarray, *, block: int, n_boot: int, rng: np.random.Generator,
                       level: float = 0.95) -> tuple[float, float]:
    """Circular block bootstrap interval of the mean of a series (NaN-free).

    Each resample joins ceil(n / block) blocks of ``block`` consecutive
    values that may start anywhere and wrap around the end (the circular
    block bootstrap of Politis and Romano), the last block cut so that a
    resample has n values. Every value is then drawn equally often, so the
    resampled means centre on the sample mean; a moving-block bootstrap,
    whose blocks cannot wrap, draws the values near the ends less often
    and gives off-centre intervals on short series.
    """
    means = block_bootstrap_means(values, block=block, n_boot=n_boot, rng=rng)
    if means is None:
        return float("nan"), float("nan")
    return percentile_interval(means, level)


def block_bootstrap_means(values: np.ndarray, *, block: int, n_boot: int,
                          rng: np.random.Generator) -> np.ndarray | None:
    """The ``n_boot`` resampled means of :func:`block_bootstrap_ci`'s circular block bootstrap (None when empty)."""
    x = np.asarray(values, dtype=np.float64)
    n = x.size
    if n == 0:
        return None
    block = max(1, min(block, n))
    n_blocks = -(-n // block)
    starts = rng.integers(0, n, size=(n_boot, n_blocks))
    lengths = np.full(n_blocks, block)
    lengths[-1] = n - block * (n_blocks - 1)
    cums = np.concatenate([[0.0], np.cumsum(np.concatenate([x, x[:block - 1]]))])
    return (cums[starts + lengths] - cums[starts]).sum(axis=1) / n


def percentile_interval(draws: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """The central ``level`` interval of bootstrap draws (percentiles)."""
    tail = (1 - level) / 2 * 100
    low, high = np.percentile(draws, [tail, 100 - tail])
    return float(low), float(high)


def scaled_block(block: int, n: int, reference: int = PAPER_SPAN) -> int:
    """The bootstrap block length for a window of ``n`` epochs: ``block`` at ``reference`` epochs,
    scaled as n^(1/3) (the rate that keeps a block bootstrap's error smallest), at least 1."""
    return max(1, int(round(block * (n / reference) ** (1 / 3))))


def politis_white_block(values: np.ndarray) -> float:
    """The automatic block length of the circular block bootstrap of the mean, epochs (unrounded).

    Politis and White (2004), with the correction of Patton, Politis and
    White (2009): the block that minimises the bootstrap variance's mean
    squared error, b = (2 G^2 / D)^(1/3) n^(1/3), with G = sum_k lambda(k/M)
    |k| R(k), D = 4/3 (sum_k lambda(k/M) R(k))^2 (the circular bootstrap's),
    R the sample autocovariances, lambda the flat-top kernel (1 to 1/2, then
    falling linearly to 0 at 1) and M twice the smallest lag m >= 1 after
    which K_N = 5 autocorrelations in a row are below 2 sqrt(log10(n) / n),
    at most sqrt(n) + K_N. Bounded by 1 and min(3 sqrt(n), n / 3). For an
    AR(1) process of coefficient phi it tends to (6 phi^2 / (1 -
    phi^2)^2)^(1/3) n^(1/3).
    """
    x = np.asarray(values, dtype=np.float64)
    n = x.size
    if n < 8:
        return 1.0
    e = x - x.mean()
    k_n = max(5, int(np.ceil(np.sqrt(np.log10(n)))))
    m_max = min(int(np.ceil(np.sqrt(n))) + k_n, n - 1)
    b_max = float(np.ceil(min(3 * np.sqrt(n), n / 3)))
    # R(k) = sum_t e_t e_(t+k) / n for every lag at once: the FFT of the zero-padded series' periodogram
    nfft = 1 << (2 * n - 1).bit_length()
    acov = np.fft.irfft(np.abs(np.fft.rfft(e, nfft)) ** 2, nfft)[:m_max + 1] / n
    if acov[0] <= (1e-12 * np.abs(x).max()) ** 2:
        return 1.0  # a constant (to rounding): any block gives the same zero-width interval
    small = np.abs(acov[1:] / acov[0]) < 2 * np.sqrt(np.log10(n) / n)  # small[j]: lag j + 1
    m_hat = next((m for m in range(1, m_max - k_n + 1) if small[m:m + k_n].all()), None)
    if m_hat is None:  # no quiet stretch: the last significant lag (Patton's code)
        significant = np.flatnonzero(~small)
        m_hat = int(significant[-1]) + 1 if significant.size else 1
    big_m = min(2 * m_hat, m_max)
    k = np.arange(1, big_m + 1)
    lam = np.where(k / big_m <= 0.5, 1.0, 2 * (1 - k / big_m))
    g = 2 * np.sum(lam * k * acov[1:big_m + 1])
    long_run = acov[0] + 2 * np.sum(lam * acov[1:big_m + 1])
    if long_run <= 0:
        return 1.0  # negatively correlated: blocks do not widen the interval
    b = (2 * g ** 2 / (4 / 3 * long_run ** 2)) ** (1 / 3) * n ** (1 / 3)
    return float(min(max(b, 1.0), b_max))


def block_length(values: np.ndarray, block: int | None) -> int:
    """The bootstrap block for a window of ``values``, epochs: chosen from the data
    (:func:`politis_white_block`, rounded up) when ``block`` is None, else ``block`` scaled to the
    window (:func:`scaled_block`)."""
    n = np.asarray(values).size
    if block is None:
        return int(np.ceil(politis_white_block(values)))
    return scaled_block(block, n)


#: The fewest seeds (independent runs of an arm and of its baseline, paired by seed) for the
#: interval of the difference over seeds to decide "above random".
MIN_SEEDS = 3
#: The fewest bootstrap blocks each last window must hold for the within-run reading to decide.
#: With fewer the resamples rearrange a handful of blocks and the interval undercovers (a coverage
#: sweep on AR(1) series with blocks by :func:`politis_white_block`; its figures: docs/provenance.md).
MIN_BLOCKS = 30
#: The verdicts of a reading of "above random".
ABOVE, NOT_ABOVE, UNDECIDED = "above", "not above", "undecided"


def seeds_difference(arm: dict[int, float], baseline: dict[int, float], *, level: float = 0.95) -> dict[str, Any]:
    """The claim "above random" over independent runs: the arm's last-window mean minus its baseline's,
    per seed both have (``arm``, ``baseline``: seed -> mean value), and a t interval of the mean
    difference with the seeds as units.

    Returns ``seeds``, ``differences`` (value units), ``n_seeds``, ``mean``, ``ci95`` (None with
    fewer than two seeds) and ``verdict``: ``above`` when the interval lies above 0, ``not above``
    when it does not, ``undecided`` (with a ``reason``) with fewer than :data:`MIN_SEEDS` seeds.
    """
    from scipy import stats

    seeds = sorted(set(arm) & set(baseline))
    d = np.array([arm[s] - baseline[s] for s in seeds], dtype=np.float64)
    out: dict[str, Any] = {"seeds": seeds, "differences": d.tolist(), "n_seeds": len(seeds),
                           "mean": float(d.mean()) if d.size else None, "ci95": None, "method": "paired t"}
    if d.size >= 2:
        half = stats.t.ppf(0.5 + level / 2, d.size - 1) * d.std(ddof=1) / np.sqrt(d.size)
        out["ci95"] = [float(d.mean() - half), float(d.mean() + half)]
    if d.size < MIN_SEEDS:
        out.update(verdict=UNDECIDED, reason=f"too few runs to decide: {d.size} seed{'s' * (d.size != 1)} "
                                             f"of arm and baseline, {MIN_SEEDS} decide")
    else:
        out["verdict"] = ABOVE if out["ci95"][0] > 0 else NOT_ABOVE
    return out


def window_difference(arm: np.ndarray, baseline: np.ndarray, *, block: int | None, n_boot: int,
                      rng: np.random.Generator, level: float = 0.95) -> dict[str, Any]:
    """The claim "above random" within one run of each: the arm's last-window mean value minus its
    baseline's (``arm``, ``baseline``: the windows' values, NaN-free), with the circular block
    bootstrap's interval (each window resampled on its own, :func:`block_length`).

    Returns ``mean``, ``ci95``, ``block_epochs`` (arm's, baseline's), ``blocks`` (the fewest blocks
    a window holds) and ``verdict`` as :func:`seeds_difference`'s, ``undecided`` (with a ``reason``)
    when a window holds fewer than :data:`MIN_BLOCKS` blocks or none is empty.
    """
    blocks = [block_length(v, block) for v in (arm, baseline)]
    held = min((v.size / b for v, b in zip((arm, baseline), blocks)), default=0.0)
    out: dict[str, Any] = {"mean": None, "ci95": [float("nan"), float("nan")], "block_epochs": blocks,
                           "blocks": round(float(held), 1)}
    draws = [block_bootstrap_means(v, block=b, n_boot=n_boot, rng=rng) for v, b in zip((arm, baseline), blocks)]
    if draws[0] is None or draws[1] is None:
        out.update(verdict=UNDECIDED, reason="too few epochs to decide: an empty window")
        return out
    out["mean"] = float(arm.mean() - baseline.mean())
    out["ci95"] = list(percentile_interval(draws[0] - draws[1], level))
    if held < MIN_BLOCKS:
        out.update(verdict=UNDECIDED, reason=f"too few epochs to decide: a last window holds {held:.1f} "
                                             f"blocks of its bootstrap, {MIN_BLOCKS} decide")
    else:
        out["verdict"] = ABOVE if out["ci95"][0] > 0 else NOT_ABOVE
    return out


def agent_choices(dataset: Dataset, run_id: str, epochs: pd.DataFrame, events=None) -> pd.Series:
    """The gait the agent chose for each epoch (``epochs`` of one run): the reflex's override undone.

    ``events``: the run's events, if already read."""
    events = dataset.read_run(run_id).events if events is None else events
    overridden = reflex_overrides(events)
    return pd.Series([overridden.get(int(k), g) for k, g in zip(epochs["epoch"], epochs["gait"])],
                     index=epochs.index, name="chosen")


def random_valued(epochs: pd.DataFrame, events) -> tuple[np.ndarray, np.ndarray]:
    """For each epoch, how the agent's value-based decision that chose its gait stood.

    From the DECISION event at the end of the epoch before (the first
    epoch's gait has none). Returns two float arrays of shape (n_epochs,):
    1.0 where the chosen action's expected value was a random one, else 0.0;
    and how many of the actions had random values. NaN where there is no
    value-based decision: the first epoch, calibration, a random agent.
    """
    decisions = {e.epoch: e.info for e in events if e.kind is EventKind.DECISION}
    chosen = np.full(len(epochs), np.nan)
    count = np.full(len(epochs), np.nan)
    for i, k in enumerate(epochs["epoch"].to_numpy()):
        info = decisions.get(int(k) - 1)
        sources = info.get("source", {}) if info else {}
        if not sources or SOURCE_CALIBRATING in sources.values():
            continue
        chosen[i] = float(sources.get(info["gait"]) == SOURCE_RANDOM)
        count[i] = float(sum(v == SOURCE_RANDOM for v in sources.values()))
    return chosen, count


def _run_values(dataset: Dataset, run_id: str,
                value_function: ValueFunction | None = None) -> tuple[pd.DataFrame, list]:
    """A run's epochs in order with their ``value`` (the dataset's cached ``EPOCH_VALUES``, or by
    ``value_function``), and its events."""
    if value_function is None:
        epochs = dataset.epochs(run=run_id, derived=[EPOCH_VALUES])
        events = dataset.read_run(run_id).events
    else:
        run = dataset.read_run(run_id)
        events = run.events
        values = epoch_values(run, value_function).drop(columns="run_id")
        epochs = dataset.epochs(run=run_id).merge(values, on="epoch", how="left", validate="one_to_one")
    return epochs.sort_values("epoch").reset_index(drop=True), events


def run_curves(dataset: Dataset, run_id: str, gaits: list[str], *, span: int = PAPER_SPAN,
               value_function: ValueFunction | None = None) -> pd.DataFrame:
    """One run's smoothed curves: per epoch the raw and smoothed value and each gait's smoothed frequency.

    The value is the run's own (the dataset's cached ``EPOCH_VALUES``), or by ``value_function``.

    Columns: ``epoch``, ``value`` (NaN for discarded epochs), ``chosen``,
    ``value_smooth`` (:func:`loess`), ``freq_<gait>`` for each gait in
    ``gaits`` (the share of choices, :func:`kernel_share`: within [0, 1]),
    and for an agent that logs its decisions ``random_valued`` /
    ``n_random_valued`` (:func:`random_valued`) and ``random_valued_smooth``,
    the smoothed share of decisions whose chosen action had a random value
    (all NaN for a random agent).
    """
    epochs, events = _run_values(dataset, run_id, value_function)
    chosen = agent_choices(dataset, run_id, epochs, events)
    keep = ~epochs["discarded"].to_numpy()
    value = np.where(keep, epochs["value"].to_numpy(np.float64), np.nan)
    span = min(span, len(epochs))  # a longer window than the run would fit one quadratic to all of it
    by_random, n_random = random_valued(epochs, events)
    out = {"epoch": epochs["epoch"].to_numpy(), "value": value, "chosen": chosen.to_numpy(),
           "value_smooth": loess(value, span), "random_valued": by_random, "n_random_valued": n_random,
           "random_valued_smooth": kernel_share(by_random, span)}
    for gait in gaits:
        # a share of choices: a weighted mean of 0/1 indicators, which a local quadratic's turns would overshoot
        out[f"freq_{gait}"] = kernel_share(np.where(keep, (chosen == gait).to_numpy(np.float64), np.nan), span)
    return pd.DataFrame(out)


def _windows(n: int, window: int) -> int:
    """The epochs of each of the first and last windows of an ``n``-epoch run (halves of a short one)."""
    return min(window, n // 2)


def window_summary(curves: pd.DataFrame, window: int, *, block: int | None, n_boot: int,
                   rng: np.random.Generator) -> dict[str, Any]:
    """Mean value over the first and the last ``window`` epochs (halves of a short run), with CIs,
    and the gait-selection frequencies over the last window.

    ``block``: the bootstrap's block for a 5,000-epoch window, scaled to the window; None: chosen
    from each window's values (:func:`block_length`). ``first_block_epochs`` and
    ``last_block_epochs`` are the blocks used, ``block_epochs`` the last window's."""
    n = len(curves)
    w = _windows(n, window)
    out: dict[str, Any] = {"n_epochs": n, "window_epochs": w}
    decides = "random_valued" in curves and curves["random_valued"].notna().any()  # an agent that logs decisions
    for name, part in (("first", curves.iloc[:w]), ("last", curves.iloc[n - w:])):
        v = part["value"].dropna().to_numpy()
        out[f"{name}_block_epochs"] = block_length(v, block)
        low, high = block_bootstrap_ci(v, block=out[f"{name}_block_epochs"], n_boot=n_boot, rng=rng)
        out[f"{name}_mean_value"] = float(v.mean()) if v.size else None
        out[f"{name}_ci95"] = [low, high]
        if decides:
            out[f"{name}_random_valued_share"] = float(part["random_valued"].mean())
            out[f"{name}_random_valued_actions"] = float(part["n_random_valued"].mean())
    out["block_epochs"] = out["last_block_epochs"]
    last = curves.iloc[n - w:]
    freq = last.loc[last["value"].notna(), "chosen"].value_counts(normalize=True)
    out["last_gait_frequencies"] = {g: round(float(f), 4) for g, f in freq.items()}
    out["most_selected_gaits"] = list(freq.index[:3])
    return out


def _last_window(curves: pd.DataFrame, window: int) -> np.ndarray:
    """The values of a run's last window (:func:`window_summary`'s), discarded epochs left out."""
    n = len(curves)
    return curves["value"].iloc[n - _windows(n, window):].dropna().to_numpy()


def _window_means(dataset: Dataset, run_id: str, window: int,
                  value_function: ValueFunction | None) -> tuple[float | None, float | None]:
    """A run's mean value over its first and last windows (:func:`window_summary`'s), without its curves."""
    epochs, _ = _run_values(dataset, run_id, value_function)
    value = epochs["value"].where(~epochs["discarded"].to_numpy())
    n = len(value)
    w = _windows(n, window)
    means = [value.iloc[:w].mean(), value.iloc[n - w:].mean()]
    return tuple(float(m) if np.isfinite(m) else None for m in means)


@dataclass(frozen=True)
class Arm:
    """One arm of the study: the runs of one agent, learner variant and reading of the value.

    Built from a run's parameters (:meth:`of_run`); ``str(arm)`` is its name, the key of the
    study's summary and what ``--agents`` takes: the fields that are not empty, joined by ``:``
    (``esmc:per-context``, ``esmc:per-context:dissimilarity``, ``qlearning:alpha0.3``,
    ``random:dissimilarity``, ``random``).
    """

    #: Who chose the gaits (:func:`puppy_data.schema.run_agent`: ``esmc``, ``random``, ...).
    agent: str
    #: The recorded learner's variant: an eSMC learner's reading of the action selection, then
    #: ``:rv<low>_<high>`` for an unusual range of its random values
    #: (:func:`puppy_models.esmc.learner.learner_variant`); a baseline's hyper-parameters that
    #: differ from its defaults (:func:`puppy_models.baselines.baseline_variant`); else "".
    learner: str = ""
    #: The reading of the value's irregularity when not the default
    #: (:attr:`puppy_models.value.ValueFunction.variant`, ``dissimilarity``), else "".
    reading: str = ""
    #: The eSMC learner's reading of the action selection (:data:`puppy_models.esmc.SELECTIONS`);
    #: "" when the run records no eSMC learner.
    selection: str = ""

    @classmethod
    def of_run(cls, parameters: dict[str, Any]) -> Arm:
        """The arm of a run, from its recorded ``parameters`` (``agent``, ``learner``, ``value_function``;
        a run recorded before the reading of the value was an option reads ``dissimilarity``)."""
        value_function = recorded_value_function(parameters)  # the run's own
        learner = parameters.get("learner")
        if learner is None:
            return cls(run_agent(parameters), reading=value_function.variant)
        esmc_variant = learner_variant(learner, value_function.bounds)  # "" for a learner of another kind
        # learner_variant puts the selection first, then ":" and the rest
        return cls(run_agent(parameters), esmc_variant or baseline_variant(learner), value_function.variant,
                   esmc_variant.split(":", 1)[0])

    @classmethod
    def parse(cls, name: str) -> Arm:
        """The arm named ``name`` (``str(arm)``, e.g. a key of a written summary or ``--baseline``): the
        one place a name is taken apart. A learner variant that starts with a reading of the action
        selection is an eSMC learner's; a last part that is a reading of the irregularity, the reading."""
        agent, *rest = name.split(":")
        reading = rest.pop() if rest and rest[-1] in IRREGULARITY_READINGS else ""
        selection = rest[0] if rest and rest[0] in SELECTIONS else ""
        return cls(agent, ":".join(rest), reading, selection)

    def __str__(self) -> str:
        return ":".join(part for part in (self.agent, self.learner, self.reading) if part)

    @property
    def label(self) -> str:
        """An eSMC arm's variant and reading (``per-context:dissimilarity``), else the arm's name."""
        # what the run records (an eSMC learner), not the agent's name: the figures label by the learner
        return ":".join(p for p in (self.learner, self.reading) if p) if self.selection else str(self)

    def with_reading(self, value_function: ValueFunction) -> Arm:
        """The same arm valued by ``value_function``'s reading of the irregularity."""
        return replace(self, reading=value_function.variant)

    def sort_key(self) -> tuple:
        """The eSMC arms (those that record an eSMC learner) first; within each group those of the
        value's default reading first, then the default reading of the action selection; then by name."""
        # eSMC by the learner the run records, not by the agent's name: an agent of another name that
        # runs the eSMC learner is an eSMC arm, the ground-aware agent's learner of its own kind is not
        default_selection = self.selection == DEFAULT_SELECTION
        return (not self.selection, bool(self.reading), not default_selection, str(self))


def _as_arm(arm: Arm | str) -> Arm:
    return arm if isinstance(arm, Arm) else Arm.parse(arm)


def run_arm(parameters: dict[str, Any]) -> str:
    """The name of a run's arm, from its parameters: ``str(Arm.of_run(parameters))``."""
    return str(Arm.of_run(parameters))


def arm_variant(arm: Arm | str) -> str:
    """An eSMC arm's reading (``per-context`` of ``esmc:per-context``), else the arm's name (:attr:`Arm.label`)."""
    return _as_arm(arm).label


def arm_order(arm: Arm | str) -> tuple:
    """The sort key of an arm or an arm's name (:meth:`Arm.sort_key`)."""
    return _as_arm(arm).sort_key()


def _runs_by_arm(dataset: Dataset, agents: Iterable[str] | None = None,
                 grounds: Iterable[str] | None = None) -> dict[str, dict[Arm, list[str]]]:
    """Per ground (of ``grounds`` if given), per arm, the runs whose gaits an agent chose and recorded
    (``parameters["agent"]``: not an imported log), in arm order: first the longest (ties: the
    lowest seed, then the first run id), then one run per further seed of the same length (the
    lowest seeds first), the independent runs the study's readings over seeds take. ``agents``
    names agents (``esmc``: both readings) or arms (``esmc:per-action``: one); only their runs are
    taken.

    Raises
    ------
    DatasetError
        If a ground of ``grounds`` has no run in the dataset, or a name of ``agents`` no run on those grounds.
    """
    runs = dataset.runs().sort_values(["n_epochs", "seed", "run_id"], ascending=[False, True, True])
    if grounds is not None:
        grounds = list(grounds)
        absent = sorted(set(grounds) - set(runs["ground"]))
        if absent:
            raise DatasetError(dataset.path, f"no run on {', '.join(absent)}; its grounds: "
                                             f"{', '.join(sorted(set(runs['ground'])))}")
        runs = runs[runs["ground"].isin(grounds)]
    wanted = None if agents is None else set(agents)
    chosen: dict[str, dict[Arm, list[str]]] = {}
    taken: dict[tuple[str, Arm], tuple[int, set]] = {}  # (ground, arm) -> (the longest's epochs, seeds taken)
    seen: set[str] = set()
    arms: set[Arm] = set()
    for r in runs.itertuples():
        parameters = dataset.run_meta(r.run_id).parameters
        agent = parameters.get("agent")
        if not isinstance(agent, str):
            continue  # an imported log: no agent chose its gaits
        arm = Arm.of_run(parameters)
        seen.add(agent)
        arms.add(arm)
        if wanted is not None and agent not in wanted and str(arm) not in wanted:
            continue
        length, seeds = taken.setdefault((r.ground, arm), (r.n_epochs, set()))
        # another length learns for another time: not a repetition of the same run
        if r.n_epochs == length and r.seed not in seeds:
            seeds.add(r.seed)
            chosen.setdefault(r.ground, {}).setdefault(arm, []).append(r.run_id)
    absent = set() if wanted is None else wanted - seen - {str(arm) for arm in arms}
    if absent:
        where = "" if grounds is None else f" on {', '.join(grounds)}"
        raise DatasetError(dataset.path, f"no run of agent or arm {', '.join(sorted(absent))}{where}; its "
                                         f"agents{where}: {', '.join(sorted(seen)) or 'none'} (arms: "
                                         f"{', '.join(map(str, sorted(arms, key=Arm.sort_key))) or 'none'})")
    return {g: _in_arm_order(by) for g, by in sorted(chosen.items())}


def _in_arm_order(by_arm: dict[Arm, Any]) -> dict[Arm, Any]:
    return dict(sorted(by_arm.items(), key=lambda item: item[0].sort_key()))


def learning_arms(summary: dict[str, Any]) -> list[str]:
    """The arms of an :func:`adaptation_study` summary whose runs learned, over all grounds, in arm order."""
    return sorted({arm for entry in summary["grounds"].values() for arm in entry["learning"]}, key=arm_order)


def adaptation_study(dataset: Dataset, *, span: int = PAPER_SPAN, window: int = PAPER_SPAN,
                     block: int | None = None, n_boot: int = 2000, seed: int = 0, baseline: str = "random",
                     agents: Iterable[str] | None = None, grounds: Iterable[str] | None = None,
                     any_agent: bool = False) -> tuple[dict[str, Any], dict[str, dict[str, pd.DataFrame]]]:
    """The study over every ground that has a run of a learning agent (one that records a learner), or
    with ``any_agent`` a run of any agent (the learning arms are then still the ones compared with
    ``baseline``).

    ``span``, ``window``: epochs; ``block``: the bootstrap's block for a
    5,000-epoch window, scaled to each window, or None (default) to choose it
    from each window's values (:func:`politis_white_block`); ``n_boot``
    bootstrap resamples. ``baseline`` is the arm the learning arms are
    compared with: the paper's random gait selection. ``agents``: only the
    runs of these agents or arms (``esmc``, or ``esmc:per-action``; default
    all); ``grounds``: only the runs on these grounds (default all, mixed
    arenas too).

    Returns
    -------
    summary : dict
        ``parameters`` (``baseline`` among them), and per ground: ``runs``,
        the run used per arm (keyed by ``str(Arm)``: its longest, lowest
        seed first), ``learning`` (the arms whose runs learned), per arm
        :func:`window_summary` of that run and its values'
        ``irregularity_reading``; ``baselines``: per learning arm, the
        baseline arm valued by its reading; ``revalued``: per baseline arm
        made by valuing another's run again (docs/adaptation.md), that arm;
        ``seeds``: per arm, its runs of that length, one per seed (``seeds``,
        ``runs``, ``first_mean_values``, ``last_mean_values``);
        ``difference``: per learning arm, its last-window mean minus its
        baseline's, read over the seeds (:func:`seeds_difference`, the
        claim's reading) and within the one run of each
        (:func:`window_difference`), each with its ``verdict``;
        ``verdict``: per learning arm, the verdict over seeds (the claim's);
        ``above_random``: per learning arm, whether the within-run interval
        of the difference lies above 0 (the reading of a one-seed dataset).
    curves : dict
        Per ground, per arm, :func:`run_curves` of the run of ``runs``.

    Raises
    ------
    DatasetError
        If the dataset holds no run of a learning agent (such as the eSMC agent), or with ``any_agent``
        no run of the ``agents`` asked for.
    """
    runs = _runs_by_arm(dataset, agents, grounds)
    learning = {g: [arm for arm, ids in by.items() if "learner" in dataset.run_meta(ids[0]).parameters]
                for g, by in runs.items()}
    grounds = [g for g in runs if runs[g] and (any_agent or learning[g])]
    if not grounds and any_agent:
        raise DatasetError(dataset.path, "no run of the agents asked for in the dataset")
    if not grounds:
        raise DatasetError(dataset.path, "no run of a learning agent (one that records a learner) in the "
                                         "dataset: collect one with 'puppy collect sim --agent esmc ...'")
    gaits = sorted({g for ground in grounds for ids in runs[ground].values()
                    for g in dataset.run_meta(ids[0]).gaits})
    options = {"span": span, "window": window, "block": block, "n_boot": n_boot, "seed": seed}
    summary: dict[str, Any] = {"parameters": {"span_epochs": span, "window_epochs": window, "block_epochs": block,
                                              "block_rule": "politis-white" if block is None else "scaled",
                                              "n_bootstrap": n_boot, "seed": seed, "baseline": baseline,
                                              "min_seeds": MIN_SEEDS, "min_blocks": MIN_BLOCKS},
                               "grounds": {}}
    curves: dict[str, dict[str, pd.DataFrame]] = {}
    for ground in grounds:
        summary["grounds"][ground], curves[ground] = _ground_study(
            dataset, ground, runs[ground], learning[ground], Arm.parse(baseline), gaits, **options)
    return summary, curves


def _ground_study(dataset: Dataset, ground: str, runs: dict[Arm, list[str]], learning: list[Arm],
                  baseline: Arm, gaits: list[str], *, span: int, window: int, block: int | None, n_boot: int,
                  seed: int) -> tuple[dict[str, Any], dict[str, pd.DataFrame]]:
    """One ground's summary entry and curves (:func:`adaptation_study`), keyed by the arms' names."""
    functions = {arm: recorded_value_function(dataset.run_meta(ids[0]).parameters) for arm, ids in runs.items()}
    baselines, revalued = _baselines(runs, functions, learning, baseline)
    by_arm = _in_arm_order({**runs, **{arm: runs[source] for arm, source in revalued.items()}})
    entry: dict[str, Any] = {"runs": {str(arm): ids[0] for arm, ids in by_arm.items()},
                             "learning": [str(arm) for arm in learning],
                             "baselines": {str(arm): str(base) for arm, base in baselines.items()},
                             "revalued": {str(arm): str(source) for arm, source in revalued.items()},
                             "seeds": {}}
    curves: dict[str, pd.DataFrame] = {}
    last_means: dict[Arm, dict[int, float]] = {}
    for arm, ids in by_arm.items():
        name = str(arm)
        function = functions[arm] if arm in revalued else None
        curves[name] = run_curves(dataset, ids[0], gaits, span=span, value_function=function)
        rng = _arm_rng(seed, ground, name)
        entry[name] = {**window_summary(curves[name], window, block=block, n_boot=n_boot, rng=rng),
                       "span_epochs": min(span, len(curves[name])),
                       "irregularity_reading": functions[arm].irregularity_reading}
        means = [(entry[name]["first_mean_value"], entry[name]["last_mean_value"])]
        means += [_window_means(dataset, rid, window, function) for rid in ids[1:]]
        seeds = [int(dataset.run_meta(rid).seed) for rid in ids]
        entry["seeds"][name] = {"seeds": seeds, "runs": list(ids),
                                "first_mean_values": [first for first, _ in means],
                                "last_mean_values": [last for _, last in means]}
        last_means[arm] = {s: last for s, (_, last) in zip(seeds, means) if last is not None}
    if baselines:
        entry["difference"], entry["verdict"], entry["above_random"] = {}, {}, {}
        for arm, base in baselines.items():
            over = seeds_difference(last_means[arm], last_means[base])
            within = window_difference(_last_window(curves[str(arm)], window),
                                       _last_window(curves[str(base)], window), block=block, n_boot=n_boot,
                                       rng=_arm_rng(seed, ground, f"{arm}-{base}"))
            entry["difference"][str(arm)] = {"baseline": str(base), "over_seeds": over, "within_run": within}
            entry["verdict"][str(arm)] = over["verdict"]  # the claim is about learning runs: seeds decide it
            entry["above_random"][str(arm)] = bool(within["ci95"][0] > 0)
    return entry, curves


def _arm_rng(seed: int, ground: str, name: str) -> np.random.Generator:
    """Each arm its own generator: its intervals do not depend on which other runs the dataset holds."""
    return np.random.default_rng([seed, zlib.crc32(ground.encode()), zlib.crc32(name.encode())])


def _baselines(by_arm: dict[Arm, Any], functions: dict[Arm, ValueFunction], learning: list[Arm],
               baseline: Arm) -> tuple[dict[Arm, Arm], dict[Arm, Arm]]:
    """Per learning arm, the baseline arm valued by its value function; and the baseline arms to make by
    valuing another reading's baseline run again (arm -> the arm whose run it values), which add to
    ``functions`` their function. A ground without a baseline run gives none."""
    readings = [baseline.with_reading(ValueFunction(irregularity_reading=r)) for r in IRREGULARITY_READINGS]
    present = [arm for arm in readings if arm in by_arm]
    baselines: dict[Arm, Arm] = {}
    revalued: dict[Arm, Arm] = {}
    if not present:
        return baselines, revalued
    for arm in learning:
        target = baseline.with_reading(functions[arm])
        if target not in by_arm and target not in revalued:
            revalued[target] = present[0]  # the default reading's run when there is one
            functions[target] = functions[arm]
        baselines[arm] = target
    return baselines, revalued


__all__ = ["ABOVE", "Arm", "ESMC_AGENT", "MIN_BLOCKS", "MIN_SEEDS", "NOT_ABOVE", "PAPER_SPAN", "UNDECIDED",
           "adaptation_study", "agent_choices", "arm_order", "arm_variant", "block_bootstrap_ci",
           "block_bootstrap_means", "block_length", "kernel_share", "learning_arms", "loess", "percentile_interval",
           "politis_white_block", "random_valued", "run_arm", "run_curves", "scaled_block", "seeds_difference",
           "window_difference", "window_summary"]
