"""The adaptation study (paper, Section 4.2 and Fig. 3): smoothing, windows, intervals, the command."""

import json

import numpy as np
import pandas as pd
import pytest

from analyses.adaptation import (
    MIN_BLOCKS,
    Arm,
    adaptation_study,
    block_bootstrap_ci,
    block_length,
    kernel_share,
    learning_arms,
    loess,
    politis_white_block,
    random_valued,
    run_arm,
    scaled_block,
    seeds_difference,
    window_difference,
)
from analyses.figures import plot_random_valued
from conftest import assert_one_line_error, puppy
from puppy_data.dataset import Dataset
from puppy_data.run import Run
from puppy_data.schema import EPOCH_SAMPLES, SAMPLE_PERIOD_NS, Event, EventKind, RunMeta
from puppy_models.value import ValueFunction
from signals import make_run


def brute_loess(y, i, span):
    half = span // 2
    d = np.arange(max(-half, -i), min(half, len(y) - 1 - i) + 1)
    d = d[np.isfinite(y[i + d])]
    u = d / (half + 1)
    w = np.sqrt((1 - np.abs(u) ** 3) ** 3)
    design = np.vstack([np.ones_like(u), u, u * u]).T
    return np.linalg.lstsq(design * w[:, None], y[i + d] * w, rcond=None)[0][0]


def test_loess_is_the_local_weighted_quadratic_fit_and_skips_missing_points():
    rng = np.random.default_rng(1)
    y = np.sin(np.arange(3000) / 300) + 0.2 * rng.standard_normal(3000)
    y[200:260] = np.nan
    smooth = loess(y, 501)
    for i in (0, 5, 230, 1500, 2999):
        assert smooth[i] == pytest.approx(brute_loess(y, i, 501), abs=1e-9)


def test_loess_reproduces_a_quadratic_exactly():
    x = np.arange(2000.0)
    q = 0.3 + 1e-3 * x - 4e-7 * x ** 2
    assert np.allclose(loess(q, 301), q, atol=1e-9)


def test_the_block_bootstrap_interval_holds_the_mean_and_narrows_with_more_data():
    rng = np.random.default_rng(0)
    short, long = rng.normal(-0.2, 0.1, 200), rng.normal(-0.2, 0.1, 20000)
    lo_s, hi_s = block_bootstrap_ci(short, block=10, n_boot=500, rng=rng)
    lo_l, hi_l = block_bootstrap_ci(long, block=10, n_boot=500, rng=rng)
    assert lo_s < short.mean() < hi_s and lo_l < long.mean() < hi_l
    assert hi_l - lo_l < (hi_s - lo_s) / 5


def ar1(n, phi, rng, reps):
    """``reps`` series of an AR(1) process of mean 0 and lag-1 correlation ``phi``, started stationary."""
    x = np.empty((reps, n))
    x[:, 0] = rng.standard_normal(reps) / np.sqrt(1 - phi ** 2)
    for t in range(1, n):
        x[:, t] = phi * x[:, t - 1] + rng.standard_normal(reps)
    return x


def test_the_interval_covers_the_mean_of_a_known_correlated_process_at_about_its_nominal_rate():
    # 400 windows of 1,200 epochs whose neighbours correlate (phi = 0.5, about
    # what a kept gait gives); the true mean is 0. A 95% interval should hold
    # it in about 95% of them: binomial spread +-2.2 points, the block
    # bootstrap undercovers a little on short series.
    rng = np.random.default_rng(1)
    series = ar1(1200, 0.5, rng, 400)
    block = scaled_block(100, 1200)
    hits = [lo < 0 < hi for lo, hi in (block_bootstrap_ci(x, block=block, n_boot=1000, rng=rng) for x in series)]
    assert 0.90 <= np.mean(hits) <= 0.99
    # without blocks (as if epochs were independent) the interval is far too narrow
    naive = [lo < 0 < hi for lo, hi in (block_bootstrap_ci(x, block=1, n_boot=1000, rng=rng) for x in series[:100])]
    assert np.mean(naive) < 0.85


def test_the_interval_holds_the_mean_well_inside_when_the_window_starts_badly():
    # Tumbles (values near -1.2) in a window's first epochs: a moving-block
    # bootstrap, whose blocks cannot wrap, draws those epochs less often and
    # put the interval at [-0.302, -0.251] around a mean of -0.300.
    rng = np.random.default_rng(2)
    x = -0.25 + rng.normal(0, 0.05, 600)
    x[:30] = -1.2
    lo, hi = block_bootstrap_ci(x, block=100, n_boot=4000, rng=np.random.default_rng(3))
    assert min(x.mean() - lo, hi - x.mean()) > 0.2 * (hi - lo)


def test_the_share_smoother_stays_within_the_shares_where_loess_overshoots():
    # a gait taken up at once: the local quadratic overshoots 1 after the turn and 0 before it
    y = np.r_[np.zeros(300), np.ones(300)]
    y[[50, 400]] = np.nan
    assert np.nanmax(loess(y, 101)) > 1 + 1e-3 and np.nanmin(loess(y, 101)) < -1e-3
    share = kernel_share(y, 101)
    assert np.nanmin(share) == 0.0 and np.nanmax(share) == 1.0
    # the tricube-weighted mean of the points present in the centred window
    for i in (0, 260, 310, 599):
        d = np.arange(max(-50, -i), min(50, len(y) - 1 - i) + 1)
        d = d[np.isfinite(y[i + d])]
        w = (1 - np.abs(d / 51) ** 3) ** 3
        assert share[i] == pytest.approx(np.sum(w * y[i + d]) / np.sum(w), abs=1e-12)
    rng = np.random.default_rng(4)
    noisy = (rng.random(5000) < np.linspace(0.02, 0.98, 5000)).astype(float)
    smooth = kernel_share(noisy, 5000)  # the window longer than the series: cut off, still shares
    assert 0 <= smooth.min() and smooth.max() <= 1 and smooth[0] < 0.4 < 0.6 < smooth[-1]


def test_the_politis_white_block_is_the_known_optimum_of_an_ar1_process():
    # For AR(1) with coefficient phi the circular bootstrap's optimal block is
    # (6 phi^2 / (1 - phi^2)^2)^(1/3) n^(1/3) (Politis and White 2004, with
    # Patton et al.'s correction): 37.6 epochs for phi 0.5 and 84.0 for phi
    # 0.8 at n = 20,000. The estimate's flat-top truncation biases it a little low.
    rng = np.random.default_rng(7)
    n = 20000
    for phi in (0.5, 0.8):
        optimum = (6 * phi ** 2 / (1 - phi ** 2) ** 2) ** (1 / 3) * n ** (1 / 3)
        blocks = [politis_white_block(x) for x in ar1(n, phi, rng, 16)]
        assert abs(np.median(blocks) / optimum - 1) < 0.12
    assert np.median([politis_white_block(x) for x in rng.standard_normal((16, 5000))]) < 2
    assert politis_white_block(np.full(500, -0.3)) == 1.0
    assert politis_white_block(np.repeat(rng.standard_normal(3), 100)) <= 3 * np.sqrt(300)  # bounded
    assert block_length(ar1(5000, 0.8, rng, 1)[0], None) > 20 and block_length(np.zeros(625), 100) == 50


def test_the_interval_with_a_block_chosen_from_the_data_covers_the_mean_at_about_its_nominal_rate():
    # windows of 1,000 epochs of an AR(1) process of phi 0.8, true mean 0; each holds about 40
    # blocks of its chosen length, more than the MIN_BLOCKS a verdict takes
    rng = np.random.default_rng(8)
    series = ar1(1000, 0.8, rng, 300)
    blocks = [block_length(x, None) for x in series]
    assert np.median([1000 / b for b in blocks]) > MIN_BLOCKS
    hits = [lo < 0 < hi for lo, hi in (block_bootstrap_ci(x, block=b, n_boot=500, rng=rng)
                                       for x, b in zip(series, blocks))]
    assert 0.86 <= np.mean(hits) <= 0.99


def test_the_difference_over_seeds_covers_the_true_difference_and_decides_only_with_three_seeds():
    # 400 experiments of 5 seeds: arm and baseline last-window means of spread 0.01, the arm 0.005
    # higher. The t interval of the mean difference holds 0.005 in about 95% of them (binomial
    # spread +-2.2 points)
    rng = np.random.default_rng(9)
    covered, above = [], []
    for _ in range(400):
        arm = dict(enumerate(rng.normal(-0.395, 0.01, 5)))
        base = dict(enumerate(rng.normal(-0.4, 0.01, 5)))
        reading = seeds_difference(arm, base)
        covered.append(reading["ci95"][0] < 0.005 < reading["ci95"][1])
        above.append(reading["verdict"] == "above")
    assert 0.91 <= np.mean(covered) <= 0.99
    assert 0.1 < np.mean(above) < 0.6  # a difference of half a run's spread: found in some experiments
    clear = seeds_difference({0: -0.30, 1: -0.31, 2: -0.29}, {0: -0.40, 1: -0.41, 2: -0.40, 7: 0.0})
    assert clear["seeds"] == [0, 1, 2] and clear["verdict"] == "above"  # paired by seed: 7 has no pair
    assert seeds_difference({0: -0.40, 1: -0.30, 2: -0.35}, {0: -0.35, 1: -0.35, 2: -0.35})["verdict"] == \
        "not above"
    two = seeds_difference({0: -0.30, 1: -0.31}, {0: -0.40, 1: -0.41})
    assert two["verdict"] == "undecided" and two["reason"].startswith("too few runs to decide: 2 seeds")
    assert two["ci95"] is not None and seeds_difference({0: -0.3}, {0: -0.4})["ci95"] is None


def test_the_difference_within_a_run_decides_only_where_the_windows_hold_enough_blocks():
    rng = np.random.default_rng(10)
    arm, base = -0.30 + 0.02 * rng.standard_normal(2000), -0.40 + 0.02 * rng.standard_normal(1000)
    reading = window_difference(arm, base, block=None, n_boot=500, rng=rng)
    assert reading["verdict"] == "above" and reading["ci95"][0] < 0.1 < reading["ci95"][1]
    assert reading["blocks"] >= MIN_BLOCKS
    short = window_difference(arm[:20], base[:20], block=None, n_boot=500, rng=rng)
    assert short["verdict"] == "undecided" and short["reason"].startswith("too few epochs to decide")
    # the same windows, but consecutive epochs alike for 100 at a time: few blocks, no verdict
    slow = window_difference(np.repeat(arm[:20], 100), np.repeat(base[:10], 100), block=None, n_boot=500, rng=rng)
    assert slow["verdict"] == "undecided" and slow["blocks"] < MIN_BLOCKS


def test_the_block_scales_with_the_cube_root_of_the_window():
    assert scaled_block(100, 5000) == 100 and scaled_block(100, 625) == 50 and scaled_block(100, 1) == 6
    assert scaled_block(1, 10) == 1


def adaptation_run(run_id, agent, speeds, gaits, *, reflex_at=None, learner=None, value_function=None, seed=0):
    """A run whose epoch k walks at speeds[k] m/s with perfectly periodic knees, upright: its value is
    0.1 * speed / 0.25 - 0.5 exactly (identical periods: irregularity 1 by the default reading).
    ``learner``: the learner parameters it records; ``value_function``: the function it records."""
    n = len(speeds)
    base = make_run(n, run_id=run_id)
    t_s = base.t_ns / 1e9
    channels = dict(base.channels)
    for i, leg in enumerate(("fl", "fr", "hl", "hr")):
        channels[f"knee_{leg}"] = 0.3 * np.sin(2 * np.pi * t_s + i)  # 1-s period: both halves alike
    channels["acc_z"] = np.full(base.n_samples, 9.81)
    step = np.repeat(np.asarray(speeds, float), EPOCH_SAMPLES) * SAMPLE_PERIOD_NS * 1e-9
    # within an epoch the trunk moves at its speed; between epochs it does not jump
    within = step.reshape(n, EPOCH_SAMPLES).cumsum(axis=1) - step.reshape(n, EPOCH_SAMPLES)[:, :1]
    channels["pos_x"] = (within + np.concatenate([[0], within[:-1, -1].cumsum()])[:, None]).ravel()
    channels["pos_y"] = np.zeros(base.n_samples)
    events = [Event(int(base.t_ns[k * EPOCH_SAMPLES]), EventKind.EPOCH_START, k, g) for k, g in enumerate(gaits)]
    if reflex_at is not None:
        events.append(Event(int(base.t_ns[reflex_at * EPOCH_SAMPLES]), EventKind.REFLEX, reflex_at, "",
                            {"agent_gait": "pace"}))
    meta = RunMeta(run_id=run_id, source="sim", ground="foil", seed=seed, gaits={"pace": {}, "walk": {}},
                   parameters={"agent": agent, **({} if learner is None else {"learner": learner}),
                               **({} if value_function is None else {"value_function": value_function.to_dict()})})
    return Run(meta, base.t_ns, channels, sorted(events, key=lambda e: (e.t_ns, e.epoch)))


@pytest.fixture
def adapted(tmp_path):
    """An eSMC run that speeds up and turns to pacing, beside a steady random run."""
    n = 400
    ramp = np.linspace(0.0, 0.25, n)
    gaits = ["pace" if (k * 7919) % n < k else "walk" for k in range(n)]
    dataset = Dataset(tmp_path / "ds", create=True)
    dataset.add_run(adaptation_run("sim-foil-esmc", "esmc", ramp, gaits, reflex_at=10, learner={}))
    dataset.add_run(adaptation_run("sim-foil-random", "random", np.full(200, 0.1),
                                   ["pace", "walk"] * 100))
    return dataset


def test_the_study_sees_the_agent_improve_beyond_the_random_baseline(adapted):
    summary, curves = adaptation_study(adapted, span=51, window=50, block=5, n_boot=500)
    entry = summary["grounds"]["foil"]
    esmc, random = entry["esmc:per-action"], entry["random"]  # a run that does not name its reading: per-action
    assert entry["runs"] == {"esmc:per-action": "sim-foil-esmc", "random": "sim-foil-random"}
    assert esmc["first_mean_value"] == pytest.approx(0.1 * np.linspace(0, 1, 400)[:50].mean() - 0.5)
    assert esmc["last_mean_value"] > -0.42 and random["last_mean_value"] == pytest.approx(-0.46)
    assert esmc["first_ci95"][0] < esmc["first_mean_value"] < esmc["first_ci95"][1]
    assert entry["above_random"] == {"esmc:per-action": True}
    assert esmc["most_selected_gaits"][0] == "pace"
    assert random["window_epochs"] == 50 and esmc["window_epochs"] == 50
    c = curves["foil"]["esmc:per-action"]
    assert c.loc[10, "chosen"] == "pace"  # the reflex's override undone
    assert c["freq_pace"].iloc[-1] > 0.8 > 0.2 > c["freq_pace"].iloc[0]


def test_a_span_longer_than_the_run_is_cut_to_it_and_frequencies_stay_shares(adapted, tmp_path):
    summary, curves = adaptation_study(adapted, span=5000, window=50, block=5, n_boot=200)
    assert summary["grounds"]["foil"]["esmc:per-action"]["span_epochs"] == 400
    freq = curves["foil"]["esmc:per-action"][["freq_pace", "freq_walk"]].to_numpy()
    assert np.nanmin(freq) >= 0 and np.nanmax(freq) <= 1
    result = puppy("analyze", "adaptation", adapted.path, "--out", tmp_path / "o", "--window", "50",
                   "--bootstrap", "100")
    assert result.returncode == 0, result.stderr
    assert "note: sim-foil-esmc has 400 epochs, fewer than --span 5000: smoothed over the whole run" in result.stderr


def test_a_random_run_shorter_than_two_windows_is_split_in_halves(adapted):
    summary, _ = adaptation_study(adapted, span=51, window=5000, block=5, n_boot=200)
    assert summary["grounds"]["foil"]["random"]["window_epochs"] == 100
    assert summary["grounds"]["foil"]["esmc:per-action"]["window_epochs"] == 200


def test_puppy_analyze_adaptation_writes_the_summary_and_fig3(adapted, tmp_path):
    out = tmp_path / "out"
    result = puppy("analyze", "adaptation", adapted.path, "--out", out, "--span", "51", "--window", "50",
                   "--bootstrap", "300")
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "adaptation.json").read_text())
    assert summary["grounds"]["foil"]["above_random"] == {"esmc:per-action": True}
    for figure in ("fig3.png", "random_valued.png"):
        assert (out / figure).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # one seed, and a last window of 50 epochs of a ramp: neither reading can decide, and says so
    assert summary["grounds"]["foil"]["verdict"] == {"esmc:per-action": "undecided"}
    line = next(x for x in result.stdout.splitlines() if "minus random" in x)
    assert "too few runs to decide: 1 seed" in line and "too few epochs to decide" in line
    assert "not above" not in result.stdout


def seeded(dataset, seeds, *, n=600, lift=0.1):
    """Per seed an eSMC run that speeds up to a plateau ``lift`` m/s faster than the seed's random run,
    both with epoch-to-epoch noise (each epoch's value independent of the next's)."""
    for s in seeds:
        rng = np.random.default_rng(s)
        plateau = 0.12 + lift + 0.01 * rng.standard_normal()
        speeds = np.minimum(np.linspace(0.0, 2 * plateau, n), plateau) + 0.02 * rng.standard_normal(n)
        gaits = ["pace" if k % 3 else "walk" for k in range(n)]
        dataset.add_run(adaptation_run(f"sim-foil-esmc-s{s}", "esmc", speeds, gaits, learner={}, seed=s))
        dataset.add_run(adaptation_run(f"sim-foil-random-s{s}", "random", 0.12 + 0.02 * rng.standard_normal(300),
                                       ["pace", "walk"] * 150, seed=s))
    return dataset


def test_the_claim_is_read_over_the_seeds_each_an_independent_run(tmp_path):
    dataset = seeded(Dataset(tmp_path / "ds", create=True), range(3))
    dataset.add_run(adaptation_run("sim-foil-esmc-s4", "esmc", np.zeros(500), ["walk"] * 500, learner={}, seed=4))
    summary, _ = adaptation_study(dataset, span=51, window=150, n_boot=500)
    entry = summary["grounds"]["foil"]
    arm = "esmc:per-action"
    assert entry["runs"] == {arm: "sim-foil-esmc-s0", "random": "sim-foil-random-s0"}  # the lowest seed's
    # another length (seed 4's 500 epochs) learns for another time: not one of the seeds
    assert entry["seeds"][arm]["seeds"] == [0, 1, 2] and entry["seeds"]["random"]["seeds"] == [0, 1, 2]
    assert entry["seeds"][arm]["last_mean_values"][0] == pytest.approx(entry[arm]["last_mean_value"])
    over, within = entry["difference"][arm]["over_seeds"], entry["difference"][arm]["within_run"]
    lasts = [entry["seeds"][a]["last_mean_values"] for a in (arm, "random")]
    assert over["differences"] == pytest.approx(np.subtract(*lasts).tolist())
    assert over["n_seeds"] == 3 and over["verdict"] == "above" and 0 < over["ci95"][0] < 0.04 < over["ci95"][1]
    assert within["verdict"] == "above" and within["blocks"] >= MIN_BLOCKS
    assert entry["verdict"] == {arm: "above"} and entry["above_random"] == {arm: True}
    # two seeds: the interval over seeds exists but decides nothing
    two = seeded(Dataset(tmp_path / "two", create=True), range(2))
    entry = adaptation_study(two, span=51, window=150, n_boot=500)[0]["grounds"]["foil"]
    assert entry["verdict"] == {arm: "undecided"} and entry["difference"][arm]["within_run"]["verdict"] == "above"
    assert entry["difference"][arm]["over_seeds"]["reason"].startswith("too few runs to decide: 2 seeds")


def test_an_arm_no_better_than_random_over_the_seeds_is_not_above(tmp_path):
    dataset = seeded(Dataset(tmp_path / "ds", create=True), range(4), lift=0.0)
    entry = adaptation_study(dataset, span=51, window=150, n_boot=500)[0]["grounds"]["foil"]
    assert entry["verdict"] == {"esmc:per-action": "not above"}


def test_a_dataset_without_a_learning_agent_run_gets_one_clear_line(tmp_path):
    dataset = Dataset(tmp_path / "ds", create=True)
    dataset.add_run(make_run(3))
    result = puppy("analyze", "adaptation", dataset.path, "--out", tmp_path / "out")
    assert_one_line_error(result, dataset.path, "no run of a learning agent")


def test_runs_of_each_reading_are_arms_of_their_own():
    assert run_arm({"agent": "random"}) == "random"
    assert run_arm({"agent": "esmc", "learner": {}}) == "esmc:per-action"  # from before there were two readings
    assert run_arm({"agent": "esmc", "learner": {"selection": "per-context", "value_range": [-1.5, 0.0]}}) == \
        "esmc:per-context"
    assert run_arm({"agent": "esmc", "learner": {"selection": "per-context", "value_range": [-1.0, 0.0]}}) == \
        "esmc:per-context:rv-1_0"
    assert run_arm({"agent": "esmc", "learner": {"selection": "per-context", "max_history": 4}}) == "esmc:per-context"
    assert run_arm({"agent": "esmc", "learner": {"selection": "per-context", "max_history": 2}}) == \
        "esmc:per-context:h2"


def test_runs_of_the_other_reading_of_the_irregularity_are_arms_of_their_own():
    other = ValueFunction(irregularity_reading="dissimilarity").to_dict()
    before = {k: v for k, v in ValueFunction().to_dict().items() if k != "irregularity_reading"}
    per_context = {"selection": "per-context", "value_range": [-1.5, 0.0]}
    assert run_arm({"agent": "esmc", "learner": per_context, "value_function": ValueFunction().to_dict()}) == \
        "esmc:per-context"
    assert run_arm({"agent": "esmc", "learner": per_context, "value_function": other}) == \
        "esmc:per-context:dissimilarity"
    assert run_arm({"agent": "esmc", "learner": per_context, "value_function": before}) == \
        "esmc:per-context:dissimilarity"  # recorded before the reading was an option
    assert run_arm({"agent": "random", "value_function": other}) == "random:dissimilarity"
    assert run_arm({"agent": "random"}) == "random"  # no function recorded: the default


def test_an_arm_is_a_value_whose_name_parses_back_to_it():
    other = ValueFunction(irregularity_reading="dissimilarity").to_dict()
    runs = [{"agent": "random"}, {"agent": "random", "value_function": other}, {"agent": "esmc", "learner": {}},
            {"agent": "esmc", "learner": {"selection": "per-context", "value_range": [-1.0, 0.0]},
             "value_function": other},
            {"agent": "qlearning", "learner": {"kind": "qlearning", "alpha": 0.3, "gamma": 0.2, "epsilon": 0.005}},
            {"agent": "esmc-aware", "learner": {"kind": "esmc-aware", "selection": "per-context"}}]
    for parameters in runs:
        arm = Arm.of_run(parameters)
        assert str(arm) == run_arm(parameters) and Arm.parse(str(arm)) == arm
    arm = Arm.of_run(runs[3])
    assert (arm.agent, arm.learner, arm.reading, arm.selection) == ("esmc", "per-context:rv-1_0", "dissimilarity",
                                                                    "per-context")
    assert arm.label == "per-context:rv-1_0:dissimilarity" and Arm.of_run(runs[1]).label == "random:dissimilarity"
    assert Arm.of_run(runs[5]) == Arm("esmc-aware")  # a learner of another kind: no eSMC variant
    assert Arm("random").with_reading(ValueFunction(irregularity_reading="dissimilarity")) == Arm.of_run(runs[1])


def test_the_arms_that_record_an_esmc_learner_come_first_whatever_the_agent_is_called():
    names = ["random", "random:dissimilarity", "qlearning", "esmc:per-action:dissimilarity", "esmc:per-action",
             "esmc:per-context", "mine:per-action", "esmc-aware"]
    ordered = [str(a) for a in sorted(map(Arm.parse, names), key=Arm.sort_key)]
    assert ordered == ["esmc:per-context", "esmc:per-action", "mine:per-action", "esmc:per-action:dissimilarity",
                       "esmc-aware", "qlearning", "random", "random:dissimilarity"]
    summary = {"grounds": {"foil": {"learning": ["qlearning", "esmc:per-action"]},
                           "rubber": {"learning": ["esmc:per-context"]}}}
    assert learning_arms(summary) == ["esmc:per-context", "esmc:per-action", "qlearning"]


def test_an_arm_of_the_other_reading_is_compared_with_random_valued_by_it(tmp_path):
    n = 400
    ramp = np.linspace(0.0, 0.25, n)
    gaits = ["pace" if (k * 7919) % n < k else "walk" for k in range(n)]
    dataset = Dataset(tmp_path / "ds", create=True)
    dataset.add_run(adaptation_run("sim-foil-esmc", "esmc", ramp, gaits, learner={}))
    dataset.add_run(adaptation_run("sim-foil-esmc-dissimilarity", "esmc", ramp, gaits, learner={},
                                   value_function=ValueFunction(irregularity_reading="dissimilarity")))
    dataset.add_run(adaptation_run("sim-foil-random", "random", np.full(200, 0.1), ["pace", "walk"] * 100))
    summary, curves = adaptation_study(dataset, span=51, window=50, block=5, n_boot=300)
    entry = summary["grounds"]["foil"]
    other = "esmc:per-action:dissimilarity"
    assert list(entry["runs"]) == ["esmc:per-action", other, "random", "random:dissimilarity"]
    assert entry["runs"]["random:dissimilarity"] == "sim-foil-random"  # the same run, valued again
    assert entry["revalued"] == {"random:dissimilarity": "random"}
    assert entry["baselines"] == {"esmc:per-action": "random", other: "random:dissimilarity"}
    # identical periods: irregularity 1 by the default reading, 0 by the other
    assert entry["random"]["last_mean_value"] == pytest.approx(-0.46)
    assert entry["random:dissimilarity"]["last_mean_value"] == pytest.approx(-0.06)
    assert entry[other]["first_mean_value"] == pytest.approx(entry["esmc:per-action"]["first_mean_value"] + 0.4)
    assert [entry[a]["irregularity_reading"] for a in entry["runs"]] == \
        ["similarity", "dissimilarity", "similarity", "dissimilarity"]
    assert entry["above_random"] == {"esmc:per-action": True, other: True}
    np.testing.assert_allclose(curves["foil"]["random:dissimilarity"]["value"],
                               curves["foil"]["random"]["value"] + 0.4)
    # ranked within each reading, never one reading's value against the other's
    from analyses.compare_agents import compare_agents

    comparison, _ = compare_agents(dataset, span=51, window=50, block=5, n_boot=300)
    ranking = comparison["grounds"]["foil"]["ranking"]
    assert [(r["arm"], r["irregularity_reading"]) for r in ranking] == [
        ("esmc:per-action", "similarity"), ("random", "similarity"),
        (other, "dissimilarity"), ("random:dissimilarity", "dissimilarity")]
    assert [r["above_next"] for r in ranking] == [True, None, True, None]


def test_the_share_of_random_valued_choices_comes_from_the_logged_decisions():
    epochs = pd.DataFrame({"epoch": np.arange(5)})
    sources = [{"a": "calibrating", "b": "calibrating"}, {"a": "random", "b": "h2"}, {"a": "random", "b": "random"},
               {"a": "last", "b": "random"}]
    chosen = ["a", "b", "b", "a"]
    events = [Event(k, EventKind.DECISION, k, "", {"gait": g, "source": src})
              for k, (g, src) in enumerate(zip(chosen, sources))]
    share, count = random_valued(epochs, events)
    # epoch k's gait was chosen at the end of epoch k - 1
    assert np.array_equal(share, [np.nan, np.nan, 0.0, 1.0, 0.0], equal_nan=True)
    assert np.array_equal(count, [np.nan, np.nan, 1.0, 2.0, 1.0], equal_nan=True)


def test_the_random_valued_figure_draws_any_number_of_learning_arms(tmp_path):
    # reproduce's dataset holds six (three readings of the eSMC agent, two baselines, the ground-aware agent); one more
    arms = ["esmc:per-context", "esmc:per-action", "esmc:per-context:dissimilarity", "qlearning", "ucb",
            "esmc-aware:per-context", "dqn"]
    share = pd.DataFrame({"epoch": np.arange(4), "random_valued": [np.nan, 1.0, 0.0, 0.0],
                          "random_valued_smooth": [np.nan, 0.6, 0.4, 0.2]})
    summary = {"grounds": {"foil": {"learning": arms, **{a: {"last_random_valued_share": 0.2} for a in arms}}}}
    plot_random_valued(summary, {"foil": dict.fromkeys(arms, share)}, tmp_path / "r.png")
    assert (tmp_path / "r.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
