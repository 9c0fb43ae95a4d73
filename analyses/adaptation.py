"""The adaptation study (the paper's Section 4.2 and Fig. 3): does the eSMC agent learn to walk better?

For each ground, the value v and the gait-selection frequencies of the
adaptive (eSMC) agent's runs over their epochs, smoothed as in the paper,
beside a random-agent run of the same ground as the baseline; and the mean
value over the first and the last ``window`` epochs of each with bootstrap
95% confidence intervals. The eSMC runs are told apart by the reading of the
action selection they ran (:data:`puppy_models.esmc.SELECTIONS`) and of the
value's irregularity (:data:`puppy_models.value.IRREGULARITY_READINGS`), each
an *arm* of the study (:func:`run_arm`), so that every reading is reported
beside random; for each, also the share of decisions whose chosen action
had a random value.

Choices the paper leaves open, as made here:

- **Epochs.** DISCARDED epochs (the two after a tumble's reset) are left
  out of every curve and mean: the agent does not learn from them either.
  The tumbled epoch itself counts, with its value below -1.
- **Selection** is the agent's choice, not the gait run: where the wall
  reflex overrode the choice, the REFLEX event's ``agent_gait`` is used.
- **Smoothing**: :func:`loess` -- at each epoch a quadratic fitted by
  weighted least squares to the epochs of a centred window of ``span``
  epochs with tricube weights (MATLAB's ``smooth(..., 'loess')``, which the
  paper's caption describes); near the ends the window is cut off rather
  than shifted. Left-out epochs have weight 0.
- **Windows.** The first and the last ``window`` epochs (paper: 5,000) of
  each run, or each half of a run shorter than two windows (a random run
  need not be long: its value does not drift).
- **Confidence intervals**: consecutive epochs are not independent (an
  agent keeps a gait, a robot stays on a bad patch), so the bootstrap
  resamples blocks of consecutive epochs that wrap around the window's end
  (a circular block bootstrap, :func:`block_bootstrap_ci`) and takes the 2.5
  and 97.5 percentiles of the resampled means. The block is ``block``
  epochs for a 5,000-epoch window and scales as the window's cube root
  (:func:`scaled_block`).
- **Span**: a ``span`` longer than a run is cut to the run's length (the
  CLI says so); smoothed selection frequencies are clipped to [0, 1].
- **Baseline per reading**: values of two readings of the irregularity lie
  on other scales, so an arm is compared with the baseline valued by its
  own value function. Without a baseline run of that reading the
  baseline's run is valued again by it (its gaits do not depend on the
  value), as the arm ``random:<reading>`` (``revalued`` names its source).
"""

from __future__ import annotations

import zlib
from collections.abc import Iterable
from typing import Any

import numpy as np
import pandas as pd

from puppy_data.dataset import Dataset
from puppy_data.errors import DatasetError
from puppy_data.schema import EventKind, reflex_overrides, run_agent
from puppy_models.baselines import baseline_variant
from puppy_models.esmc.learner import DEFAULT_SELECTION, SOURCE_CALIBRATING, SOURCE_RANDOM, learner_variant
from puppy_models.value import (
    EPOCH_VALUES,
    IRREGULARITY_READINGS,
    ValueFunction,
    epoch_values,
    recorded_value_function,
)

#: The name runs of the paper's eSMC agent record (collect.agents.AGENTS); its arms are named by reading.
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
    half = max(int(span) // 2, 1)
    # Offsets d = -half .. half, scaled to u in [-1, 1] so that the moment
    # sums stay well conditioned; tricube weights vanish at |u| = 1.
    d = np.arange(-half, half + 1)
    u = d / (half + 1)
    tricube = (1 - np.abs(u) ** 3) ** 3

    def smooth(series: np.ndarray, k: int) -> np.ndarray:
        # sum_d tricube(d) u(d)^k series[i + d] for every i: a correlation, done as an FFT convolution.
        kernel = (tricube * u ** k)[::-1]
        size = n + kernel.size - 1
        nfft = 1 << (size - 1).bit_length()
        full = np.fft.irfft(np.fft.rfft(series, nfft) * np.fft.rfft(kernel, nfft), nfft)[:size]
        return full[half:half + n]

    s = [smooth(w_point, k) for k in range(5)]
    t = [smooth(w_point * yv, k) for k in range(3)]
    # Normal equations of the weighted quadratic fit a + b u + c u^2, solved per point.
    a = np.array([[s[0], s[1], s[2]], [s[1], s[2], s[3]], [s[2], s[3], s[4]]]).transpose(2, 0, 1)
    rhs = np.array(t).T
    used = np.concatenate([[0], np.cumsum(w_point > 0)])
    idx = np.arange(n)
    count = used[np.minimum(idx + half + 1, n)] - used[np.maximum(idx - half, 0)]
    out = np.full(n, np.nan)
    ok = count >= 3
    if ok.any():
        with np.errstate(all="ignore"):
            det = np.linalg.det(a[ok])
            good = np.abs(det) > 1e-12 * np.abs(a[ok]).max(axis=(1, 2)) ** 3
        idx = np.flatnonzero(ok)[good]
        out[idx] = np.linalg.solve(a[idx], rhs[idx][..., None])[:, 0, 0]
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


def run_curves(dataset: Dataset, run_id: str, gaits: list[str], *, span: int = PAPER_SPAN,
               value_function: ValueFunction | None = None) -> pd.DataFrame:
    """One run's smoothed curves: per epoch the raw and smoothed value and each gait's smoothed frequency.

    The value is the run's own (the dataset's cached ``EPOCH_VALUES``), or by ``value_function``.

    Columns: ``epoch``, ``value`` (NaN for discarded epochs), ``chosen``,
    ``value_smooth``, ``freq_<gait>`` for each gait in ``gaits``, and for
    an agent that logs its decisions ``random_valued`` / ``n_random_valued``
    (:func:`random_valued`) and ``random_valued_smooth``, the smoothed
    share of decisions whose chosen action had a random value (all NaN for
    a random agent).
    """
    if value_function is None:
        epochs = dataset.epochs(run=run_id, derived=[EPOCH_VALUES])
        events = dataset.read_run(run_id).events
    else:
        run = dataset.read_run(run_id)
        events = run.events
        values = epoch_values(run, value_function).drop(columns="run_id")
        epochs = dataset.epochs(run=run_id).merge(values, on="epoch", how="left", validate="one_to_one")
    epochs = epochs.sort_values("epoch").reset_index(drop=True)
    chosen = agent_choices(dataset, run_id, epochs, events)
    keep = ~epochs["discarded"].to_numpy()
    value = np.where(keep, epochs["value"].to_numpy(np.float64), np.nan)
    span = min(span, len(epochs))  # a longer window than the run would fit one quadratic to all of it
    by_random, n_random = random_valued(epochs, events)
    out = {"epoch": epochs["epoch"].to_numpy(), "value": value, "chosen": chosen.to_numpy(),
           "value_smooth": loess(value, span), "random_valued": by_random, "n_random_valued": n_random,
           "random_valued_smooth": np.clip(loess(by_random, span), 0.0, 1.0)}
    for gait in gaits:
        indicator = np.where(keep, (chosen == gait).to_numpy(np.float64), np.nan)
        # a share of choices: a local quadratic can overshoot where it turns, a share cannot
        out[f"freq_{gait}"] = np.clip(loess(indicator, span), 0.0, 1.0)
    return pd.DataFrame(out)


def window_summary(curves: pd.DataFrame, window: int, *, block: int, n_boot: int,
                   rng: np.random.Generator) -> dict[str, Any]:
    """Mean value over the first and the last ``window`` epochs (halves of a short run), with CIs,
    and the gait-selection frequencies over the last window."""
    n = len(curves)
    w = min(window, n // 2)
    out: dict[str, Any] = {"n_epochs": n, "window_epochs": w, "block_epochs": scaled_block(block, w)}
    decides = "random_valued" in curves and curves["random_valued"].notna().any()  # an agent that logs decisions
    for name, part in (("first", curves.iloc[:w]), ("last", curves.iloc[n - w:])):
        v = part["value"].dropna().to_numpy()
        low, high = block_bootstrap_ci(v, block=out["block_epochs"], n_boot=n_boot, rng=rng)
        out[f"{name}_mean_value"] = float(v.mean()) if v.size else None
        out[f"{name}_ci95"] = [low, high]
        if decides:
            out[f"{name}_random_valued_share"] = float(part["random_valued"].mean())
            out[f"{name}_random_valued_actions"] = float(part["n_random_valued"].mean())
    last = curves.iloc[n - w:]
    freq = last.loc[last["value"].notna(), "chosen"].value_counts(normalize=True)
    out["last_gait_frequencies"] = {g: round(float(f), 4) for g, f in freq.items()}
    out["most_selected_gaits"] = list(freq.index[:3])
    return out


def run_arm(parameters: dict[str, Any]) -> str:
    """The study arm of a run, from its parameters: the agent's name (``parameters["agent"]``), and for
    an agent that records a learner (``parameters["learner"]``) ``:`` and the learner's variant
    (:func:`puppy_models.esmc.learner.learner_variant`, e.g. ``esmc:per-context``; for a baseline its
    hyper-parameters that differ from the defaults, :func:`puppy_models.baselines.baseline_variant`, e.g.
    ``qlearning:alpha0.3``); then, for a run valued by the other reading of the irregularity, ``:`` and
    that reading (:attr:`puppy_models.value.ValueFunction.variant`, e.g. ``esmc:per-context:dissimilarity``,
    ``random:dissimilarity``; a run recorded before the reading was an option is ``dissimilarity``)."""
    value_function = recorded_value_function(parameters)  # the run's own
    parts = [run_agent(parameters)]
    learner = parameters.get("learner")
    if learner is not None:
        parts.append(learner_variant(learner, value_function.bounds) or baseline_variant(learner))
    parts.append(value_function.variant)
    return ":".join(part for part in parts if part)


def with_reading(arm: str, value_function: ValueFunction) -> str:
    """``arm`` (of the default reading) named for the reading of ``value_function``, as :func:`run_arm` names it."""
    return f"{arm}:{value_function.variant}" if value_function.variant else arm


def arm_variant(arm: str) -> str:
    """An eSMC arm's reading (``per-context`` of ``esmc:per-context``), else the arm's name."""
    agent, _, variant = arm.partition(":")
    return variant if agent == ESMC_AGENT and variant else arm


def arm_order(arm: str) -> tuple:
    """The eSMC arms first (named by their reading), those of the value's default reading first, the default
    reading of the action selection before the other, then the rest."""
    other_value = arm.rpartition(":")[2] in IRREGULARITY_READINGS  # named by the other reading of the value
    selection = arm_variant(arm).partition(":")[0]  # per-context of esmc:per-context:dissimilarity
    return (arm.partition(":")[0] != ESMC_AGENT, other_value, selection != DEFAULT_SELECTION, arm)


def _runs_by_arm(dataset: Dataset, agents: Iterable[str] | None = None,
                 grounds: Iterable[str] | None = None) -> dict[str, dict[str, str]]:
    """Per ground (of ``grounds`` if given), per arm (:func:`run_arm`), the longest run whose gaits an agent
    chose and recorded (``parameters["agent"]``: not an imported log; ties: the first run id). ``agents``
    names agents (``esmc``: both readings) or arms (``esmc:per-action``: one); only their runs are taken.

    Raises
    ------
    DatasetError
        If a ground of ``grounds`` has no run in the dataset, or a name of ``agents`` no run on those grounds.
    """
    runs = dataset.runs().sort_values(["n_epochs", "run_id"], ascending=[False, True])
    if grounds is not None:
        grounds = list(grounds)
        absent = sorted(set(grounds) - set(runs["ground"]))
        if absent:
            raise DatasetError(dataset.path, f"no run on {', '.join(absent)}; its grounds: "
                                             f"{', '.join(sorted(set(runs['ground'])))}")
        runs = runs[runs["ground"].isin(grounds)]
    wanted = None if agents is None else set(agents)
    chosen: dict[str, dict[str, str]] = {}
    seen: set[str] = set()
    arms: set[str] = set()
    for r in runs.itertuples():
        parameters = dataset.run_meta(r.run_id).parameters
        agent = parameters.get("agent")
        if not isinstance(agent, str):
            continue  # an imported log: no agent chose its gaits
        arm = run_arm(parameters)
        seen.add(agent)
        arms.add(arm)
        if wanted is None or agent in wanted or arm in wanted:
            chosen.setdefault(r.ground, {}).setdefault(arm, r.run_id)
    absent = set() if wanted is None else wanted - seen - arms
    if absent:
        where = "" if grounds is None else f" on {', '.join(grounds)}"
        raise DatasetError(dataset.path, f"no run of agent or arm {', '.join(sorted(absent))}{where}; its "
                                         f"agents{where}: {', '.join(sorted(seen)) or 'none'} (arms: "
                                         f"{', '.join(sorted(arms, key=arm_order)) or 'none'})")
    return {g: dict(sorted(by.items(), key=lambda item: arm_order(item[0]))) for g, by in sorted(chosen.items())}


def learning_arms(summary: dict[str, Any]) -> list[str]:
    """The arms of an :func:`adaptation_study` summary whose runs learned, over all grounds, in arm order."""
    return sorted({arm for entry in summary["grounds"].values() for arm in entry["learning"]}, key=arm_order)


def adaptation_study(dataset: Dataset, *, span: int = PAPER_SPAN, window: int = PAPER_SPAN, block: int = 100,
                     n_boot: int = 2000, seed: int = 0, baseline: str = "random",
                     agents: Iterable[str] | None = None,
                     grounds: Iterable[str] | None = None) -> tuple[dict[str, Any], dict[str, dict[str, pd.DataFrame]]]:
    """The study over every ground that has a run of a learning agent (one that records a learner).

    ``baseline`` is the arm the learning arms are compared with: the paper's
    random gait selection. ``agents``: only the runs of these agents or arms (``esmc``, or
    ``esmc:per-action``; default all); ``grounds``: only the runs on these grounds (default all, mixed
    arenas too).

    Returns
    -------
    summary : dict
        ``parameters`` (``baseline`` among them), and per ground: the run ids
        used per arm (:func:`run_arm`), ``learning`` (the arms whose runs
        learned), per arm :func:`window_summary` and its values'
        ``irregularity_reading``; ``baselines``: per learning arm, the
        baseline arm valued by its reading; ``revalued``: per baseline arm
        made by valuing another's run again (module docstring), that arm;
        and ``above_random``: per learning arm, whether its last-window mean
        lies above its baseline's with non-overlapping 95% intervals.
    curves : dict
        Per ground, per arm, :func:`run_curves`.

    Raises
    ------
    DatasetError
        If the dataset holds no run of a learning agent (such as the eSMC agent).
    """
    runs = _runs_by_arm(dataset, agents, grounds)
    learning = {g: [arm for arm, rid in by.items() if "learner" in dataset.run_meta(rid).parameters]
                for g, by in runs.items()}
    grounds = [g for g in runs if learning[g]]
    if not grounds:
        raise DatasetError(dataset.path, "no run of a learning agent (one that records a learner) in the "
                                         "dataset: collect one with 'puppy collect sim --agent esmc ...'")
    gaits = sorted({g for ground in grounds for rid in runs[ground].values()
                    for g in dataset.run_meta(rid).gaits})
    summary: dict[str, Any] = {"parameters": {"span_epochs": span, "window_epochs": window, "block_epochs": block,
                                              "n_bootstrap": n_boot, "seed": seed, "baseline": baseline},
                               "grounds": {}}
    curves: dict[str, dict[str, pd.DataFrame]] = {}
    for ground in grounds:
        by_arm = dict(runs[ground])
        functions = {arm: recorded_value_function(dataset.run_meta(rid).parameters) for arm, rid in by_arm.items()}
        baselines, revalued = _baselines(by_arm, functions, learning[ground], baseline)
        for arm, source in revalued.items():
            by_arm[arm] = by_arm[source]
        by_arm = dict(sorted(by_arm.items(), key=lambda item: arm_order(item[0])))
        entry: dict[str, Any] = {"runs": by_arm, "learning": learning[ground], "baselines": baselines,
                                 "revalued": revalued}
        curves[ground] = {}
        for arm, run_id in by_arm.items():
            c = run_curves(dataset, run_id, gaits, span=span,
                           value_function=functions[arm] if arm in revalued else None)
            curves[ground][arm] = c
            # each arm its own generator: its intervals do not depend on which other runs the dataset holds
            rng = np.random.default_rng([seed, zlib.crc32(ground.encode()), zlib.crc32(arm.encode())])
            entry[arm] = {**window_summary(c, window, block=block, n_boot=n_boot, rng=rng),
                          "span_epochs": min(span, len(c)), "irregularity_reading": functions[arm].irregularity_reading}
        if baselines:
            entry["above_random"] = {arm: bool(entry[arm]["last_ci95"][0] > entry[baselines[arm]]["last_ci95"][1])
                                     for arm in learning[ground] if arm in baselines}
        summary["grounds"][ground] = entry
    return summary, curves


def _baselines(by_arm: dict[str, str], functions: dict[str, ValueFunction], learning: list[str],
               baseline: str) -> tuple[dict[str, str], dict[str, str]]:
    """Per learning arm, the baseline arm valued by its value function; and the baseline arms to make by
    valuing another reading's baseline run again (arm -> the arm whose run it values), which add to
    ``functions`` their function. A ground without a baseline run gives none."""
    readings = [with_reading(baseline, ValueFunction(irregularity_reading=r)) for r in IRREGULARITY_READINGS]
    present = [arm for arm in readings if arm in by_arm]
    baselines: dict[str, str] = {}
    revalued: dict[str, str] = {}
    if not present:
        return baselines, revalued
    for arm in learning:
        target = with_reading(baseline, functions[arm])
        if target not in by_arm and target not in revalued:
            revalued[target] = present[0]  # the default reading's run when there is one
            functions[target] = functions[arm]
        baselines[arm] = target
    return baselines, revalued


__all__ = ["ESMC_AGENT", "PAPER_SPAN", "adaptation_study", "agent_choices", "arm_order", "arm_variant",
           "block_bootstrap_ci", "block_bootstrap_means", "percentile_interval", "learning_arms", "loess", "random_valued", "run_arm", "run_curves", "scaled_block",
           "window_summary", "with_reading"]
