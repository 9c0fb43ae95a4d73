"""``puppy reproduce``: collect what the paper's figures need, run both studies, write one report page.

The scales (``analyses/data/reproduce.toml``) say how many epochs per ground
are collected with random gaits (Sec. 4.1) and with the eSMC agent
(Sec. 4.2), and how the studies are run. Collection goes through the
``puppy collect sim`` command in a child process -- the analyses never import
the simulator -- into ``DIR/dataset``; runs already there with the same
parameters are reused (a run's id encodes them; a stored run built from other
world files or by another revision of the simulation is refused, see
``collect.collector.SIM_REVISION``). Then the classification study
(random runs only), the adaptation study, the figures and ``DIR/report.html``.

The closed loop runs in both readings of the action selection under the
value's default reading of the irregularity, and in the default selection
under the other (:data:`CLOSED_LOOPS`): each reading is reported, the compute
kept to three closed loops per ground.
"""

from __future__ import annotations

import math
import os
import platform
import subprocess
import sys
import time
import tomllib
from importlib.metadata import PackageNotFoundError, version
from importlib.resources import files
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd

from puppy_data.dataset import Dataset
from puppy_data.errors import PuppyError
from puppy_models.esmc import DEFAULT_SELECTION, SELECTIONS
from puppy_models.features import EPOCH_FEATURES
from puppy_models.value import (
    DEFAULT_IRREGULARITY_READING,
    EPOCH_VALUES,
    IRREGULARITY_READINGS,
    recorded_value_function,
)

from .adaptation import ESMC_AGENT, adaptation_study, arm_variant
from .compare_agents import compare_agents
from .classification import classification_study, collection_spread, confusion_matrices, gait_diagnostics
from .figures import (
    plot_agents,
    plot_confusion,
    plot_feature_distributions,
    plot_fig2,
    plot_fig3,
    plot_ground_aware,
    plot_random_valued,
    plot_recognition_path,
    plot_trajectories,
)
from .ground_aware import ground_aware_study
from .recognition import is_mixed, recognize
from .value_terms import term_spreads, value_terms
from .paper_results import load_paper_preferences, load_paper_results
from .report import image_tag, table_html, write_csv, write_json, write_report
from .sensor_stats import sensor_statistics

REPRODUCE_FILE = "reproduce.toml"
#: The paper's two agents, by the names the runs record and ``puppy collect sim --agent`` takes: random
#: gaits (the classification study's data and the adaptation study's baseline) and the eSMC agent; and
#: the learning baselines beyond the paper, compared with both.
RANDOM_AGENT = "random"
BASELINE_AGENTS = ("qlearning", "ucb")
#: The eSMC agent's closed loops, (action selection, irregularity reading): both selections under the
#: value's default reading, the default selection under the other.
CLOSED_LOOPS = ([(selection, DEFAULT_IRREGULARITY_READING) for selection in SELECTIONS]
                + [(DEFAULT_SELECTION, r) for r in IRREGULARITY_READINGS if r != DEFAULT_IRREGULARITY_READING])

SCALE_KEYS = ("random_epochs", "esmc_epochs", "calibration_epochs", "seed", "jobs", "folds", "block_epochs",
              "span_epochs", "window_epochs")
#: The mixed-arena keys of a scale (beyond the paper), optional: 0, or a scale without them, skips that part.
ARENA_KEYS = ("arena_random_epochs", "arena_esmc_epochs", "arena_seeds")
#: The mixed arena of the reproduction: the one whose tiles the robot crosses most often (5-m tiles).
ARENA = "checkerboard"
PACKAGES = ("puppy-smc", "numpy", "pandas", "pyarrow", "scikit-learn", "mujoco", "mcap", "matplotlib", "h5py",
            "rosbags")


class ReproduceError(PuppyError):
    """The reproduction cannot run (unknown scale, a failed step)."""


def load_scales(path: str | os.PathLike[str] | None = None) -> dict[str, dict[str, int]]:
    """The scales of the built-in file, or of a user's file of the same form."""
    where = path or f"analyses/data/{REPRODUCE_FILE}"
    try:
        text = Path(path).read_text(encoding="utf-8") if path else \
            files("analyses").joinpath("data", REPRODUCE_FILE).read_text(encoding="utf-8")
        scales = tomllib.loads(text)
    except (OSError, tomllib.TOMLDecodeError) as err:
        raise ReproduceError(where, f"cannot read the scales: {err}") from None
    for name, scale in scales.items():
        missing = [k for k in SCALE_KEYS if k not in scale]
        bad = [k for k in SCALE_KEYS + ARENA_KEYS if k in scale and (not isinstance(scale[k], int) or scale[k] < 0)]
        if missing or bad:
            raise ReproduceError(where, f"scale {name!r}: missing {missing} or not non-negative integers {bad}")
    return scales


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version(), "platform": platform.platform(), "cpus": str(os.cpu_count())}
    for package in PACKAGES:
        try:
            out[package] = version(package)
        except PackageNotFoundError:
            out[package] = "not installed"
    return out


def _puppy(*args: Any, progress: bool) -> None:
    """Run a puppy command in a child process; its progress bar goes to this terminal."""
    command = [sys.executable, "-m", "puppy_data.cli", *map(str, args)]
    done = subprocess.run(command, stdout=None if progress else subprocess.DEVNULL, stderr=None if progress else
                          subprocess.PIPE, text=True)
    if done.returncode != 0:
        detail = (done.stderr or "").strip().splitlines()
        raise ReproduceError(None, f"'puppy {' '.join(map(str, args[:2]))}' failed"
                                   + (f": {detail[-1]}" if detail else " (see above)"))


def reproduce(scale_name: str, out: str | os.PathLike[str], *, scales_file: str | os.PathLike[str] | None = None,
              seeds: int = 1, progress: bool = True, say: Callable[[str], None] = print) -> Path:
    """Collect, study and report at one scale; return the report's path.

    ``seeds`` > 1 also collects the random-gait runs of the next ``seeds - 1``
    seeds and reports the classification study's spread over the
    collections (:func:`analyses.classification.collection_spread`); the
    figures and every other table stay those of the scale's own seed.
    """
    scales = load_scales(scales_file)
    if scale_name not in scales:
        raise ReproduceError(None, f"unknown scale {scale_name!r}; choose from {', '.join(scales)}")
    if seeds < 1:
        raise ReproduceError(None, f"seeds must be at least 1, got {seeds}")
    s = scales[scale_name]
    out = Path(out)
    figures = out / "figures"
    try:
        figures.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ReproduceError(out, f"cannot create: {err.strerror or err}") from err
    data = out / "dataset"
    timings: dict[str, float] = {}
    started = time.perf_counter()
    quiet = [] if progress else ["--quiet"]

    say(f"[1/5] collecting {s['random_epochs']} random-gait epochs per ground")
    t = time.perf_counter()
    for seed in range(s["seed"], s["seed"] + seeds):
        _puppy("collect", "sim", "--ground", "all", "--agent", RANDOM_AGENT, "--epochs", s["random_epochs"],
               "--seed", seed, "--jobs", s["jobs"], "--out", data, *quiet, progress=progress)
    say(f"[2/5] collecting {s['esmc_epochs']} closed-loop eSMC epochs per ground, for each reading of the action "
        f"selection and the value's irregularity ({', '.join(f'{a}/{b}' for a, b in CLOSED_LOOPS)})")
    for selection, reading in CLOSED_LOOPS:
        _puppy("collect", "sim", "--ground", "all", "--agent", ESMC_AGENT, "--selection", selection,
               "--irregularity", reading, "--epochs", s["esmc_epochs"], "--calibration-epochs",
               s["calibration_epochs"], "--seed", s["seed"], "--jobs", s["jobs"], "--out", data, *quiet,
               progress=progress)
    say(f"      ... and the learning baselines beyond the paper ({', '.join(BASELINE_AGENTS)}), as long")
    for agent in BASELINE_AGENTS:
        _puppy("collect", "sim", "--ground", "all", "--agent", agent, "--epochs", s["esmc_epochs"],
               "--calibration-epochs", s["calibration_epochs"], "--seed", s["seed"], "--jobs", s["jobs"],
               "--out", data, *quiet, progress=progress)
    timings["collection (or reuse)"] = time.perf_counter() - t

    dataset = Dataset(data)
    runs = dataset.runs()
    runs = runs[[not is_mixed(dataset.run_meta(r)) for r in runs["run_id"]]]  # the arenas come in step 5
    grounds = sorted(runs["ground"].unique())
    default_valued = np.array([recorded_value_function(dataset.run_meta(r).parameters).variant == ""
                               for r in runs["run_id"]], dtype=bool)
    collections = runs.loc[(runs["agent"] == RANDOM_AGENT) & (runs["n_epochs"] == s["random_epochs"])
                           & runs["seed"].between(s["seed"], s["seed"] + seeds - 1) & default_valued]
    random_ids = list(collections.loc[collections["seed"] == s["seed"], "run_id"])
    random_feats = dataset.epochs(run=random_ids, derived=[EPOCH_FEATURES])

    say("[3/5] classification study (random-gait runs)")
    t = time.perf_counter()
    results = classification_study(random_feats, "both", n_splits=s["folds"], seed=s["seed"],
                                   block_epochs=s["block_epochs"], progress=progress)
    paper = load_paper_results("sim")
    results = results.merge(paper.drop(columns="robot").rename(columns={"accuracy_mean": "paper_accuracy_mean",
                                                                        "best_accuracy": "paper_best_accuracy"}),
                            on="condition", how="left")
    plot_fig2(results, paper, figures / "fig2.png")
    write_csv(out / "classification.csv", results, index=False)
    matrices = confusion_matrices(random_feats, n_splits=s["folds"], seed=s["seed"])
    plot_confusion(matrices, figures / "confusion.png")
    diagnostics = gait_diagnostics(random_feats, n_splits=s["folds"], seed=s["seed"])
    per_gait = results[(results["condition"] == "ground|sensors+gait") & (results["cv"] == "stratified")]
    gait = per_gait["best_group"].iloc[0] if len(per_gait) and per_gait["best_group"].iloc[0] else "pace"
    plot_feature_distributions(random_feats, gait, figures / "features.png")
    spread_html = ""
    if seeds > 1:
        say(f"      ... and on each of {seeds} random-gait collections (seeds {s['seed']}-{s['seed'] + seeds - 1})")
        per_collection, spread = collection_spread(dataset, runs=collections["run_id"], cv="stratified",
                                                   n_splits=s["folds"], seed=s["seed"],
                                                   block_epochs=s["block_epochs"])
        write_csv(out / "classification_seeds.csv", per_collection, index=False)
        spread_html = _spread_html(spread, seeds)
    timings["classification study"] = time.perf_counter() - t

    say("[4/5] adaptation study, figures and report")
    t = time.perf_counter()
    summary, curves = adaptation_study(dataset, span=s["span_epochs"], window=s["window_epochs"], seed=s["seed"],
                                       baseline=RANDOM_AGENT, agents=(RANDOM_AGENT, ESMC_AGENT), grounds=grounds)
    write_json(out / "adaptation.json", summary)
    plot_fig3(summary, curves, figures / "fig3.png")
    plot_random_valued(summary, curves, figures / "random_valued.png")
    comparison, all_curves = compare_agents(dataset, span=s["span_epochs"], window=s["window_epochs"],
                                            seed=s["seed"], baseline=RANDOM_AGENT, grounds=grounds)
    write_json(out / "compare_agents.json", comparison)
    plot_agents(comparison, all_curves, figures / "compare_agents.png")
    terms = value_terms(dataset, runs=random_ids)
    write_csv(out / "value_terms.csv", terms, index=False)
    extra = set(collections["run_id"]) - set(random_ids)  # the other seeds' collections: not drawn
    paths = {r: dataset.samples(run=r, columns=["pos_x", "pos_y"]).iloc[::25] for r in runs["run_id"]
             if r not in extra}
    # The arena's half width as recorded by the collector, else what the paths reach.
    half = dataset.run_meta(runs["run_id"].iloc[0]).parameters.get("arena_half_m") or \
        math.ceil(max(float(np.abs(xy.to_numpy()).max()) for xy in paths.values()))
    plot_trajectories(paths, half, figures / "trajectories.png")
    still = figures / "robot.png"
    styrofoam = [r for r in random_ids if dataset.run_meta(r).ground == "styrofoam"] or random_ids
    _puppy("render", data, "--run", styrofoam[0], "--start", "20", "--out", still, progress=False)
    timings["adaptation study and figures"] = time.perf_counter() - t

    arena_html = ""
    if s.get("arena_random_epochs", 0) and s.get("arena_esmc_epochs", 0) and s.get("arena_seeds", 0):
        t = time.perf_counter()
        arena_html = _mixed_arena(s, data, out, figures, random_feats, quiet, progress, say)
        timings["mixed arena"] = time.perf_counter() - t
        dataset.reload()  # the dataset's tables below list the arena's runs too

    sections = [
        ("What was run", _summary_html(s, scale_name, runs, results, summary)),
        ("Dataset", table_html(dataset.runs()[["run_id", "ground", "n_epochs", "duration_s"]], floatfmt="{:.0f}")
         + _flags_html(dataset) + _run_versions_html(dataset)),
        ("Fig. 2: ground classification with action context", image_tag(figures / "fig2.png", "Fig. 2")
         + table_html(_classification_table(results))),
        ("Gait (sequence) conditions against chance (not in the paper)", _sequence_null_html(results)),
        *([("Spread over collections (not in the paper)", spread_html)] if spread_html else []),
        ("Confusion matrices", image_tag(figures / "confusion.png", "confusion matrices")),
        ("Diagnostics (not in the paper): the gait classes", _diagnostics_html(diagnostics)),
        ("Diagnostics (not in the paper): sensor statistics beside the lab's Webots simulations",
         "<p>Mean and standard deviation of every channel over all samples of the random-gait runs, beside "
         "those PuPy ships for its Webots runs (gaits and grounds not stated; its knee angles are zero at the "
         "spring's rest, ours at the straight leg). Units: rad, N, m/s^2.</p>"
         + table_html(sensor_statistics(dataset, runs=random_ids).reset_index())),
        (f"Feature distributions per ground (gait {gait})", image_tag(figures / "features.png", "features")),
        ("Fig. 3: value and gait selection of the eSMC agent", image_tag(figures / "fig3.png", "Fig. 3")
         + table_html(_adaptation_table(summary, load_paper_preferences()))
         + "<p>Both readings of the paper's action selection (docs/esmc.md): <i>per-context</i>, the longest "
           "matching context decides alone and its untried actions get random values; <i>per-action</i>, each "
           "action takes its value from the longest context that tried it. Both under the postprint's reading "
           "of the value's irregularity, 1 for identical gait periods; the default selection also under the "
           "other, <i>dissimilarity</i>, 0 for identical periods (arms <code>:dissimilarity</code>). The two "
           "readings' values lie on other scales: each arm is compared with the random runs valued by its own "
           "reading (the same runs, valued again: <code>random:dissimilarity</code>). How often the chosen gait "
           "had a random value:</p>" + image_tag(figures / "random_valued.png", "random-valued decisions")),
        ("Which term of the value decides the preferred gaits",
         "<p>Each gait's mean value in the random-gait runs, by ground, split into the value's terms as they "
         "enter it (tumbles, irregularity, speed; the offset is -0.1 throughout), under each reading of the "
         "irregularity (docs/esmc.md). Per ground, the three gaits of highest mean value and how far each term "
         "spreads over the gaits, i.e. how much it can move a gait in the ranking (every gait's terms are in "
         "value_terms.csv):</p>" + table_html(term_spreads(terms))),
        ("Every agent against the others (not in the paper)",
         "<p>The eSMC agent in each reading, random gaits, and two learning baselines that see what the eSMC "
         "agent sees and earn its value (tabular Q-learning and a UCB bandit over its contexts, their "
         "parameters chosen by a small search on one ground and one seed, then frozen; docs/environments.md), "
         "each as long as the eSMC runs; ranked within each reading of the irregularity:</p>"
         + image_tag(figures / "compare_agents.png", "every agent") + table_html(_comparison_table(comparison))),
        ("Trajectories and the robot", image_tag(figures / "trajectories.png", "trajectories")
         + image_tag(still, "the robot, rendered by MuJoCo from a logged run")),
        *([(f"Beyond the paper: recognising the ground while walking a mixed arena ({ARENA})", arena_html)]
          if arena_html else []),
    ]
    timings["total"] = time.perf_counter() - started
    parameters = {"scale": scale_name, **s, "seeds": seeds, "dataset": str(data)}
    report = write_report(out / "report.html", title=f"puppy-smc: reproduction of Hoffmann et al. (2012), "
                                                      f"{scale_name} scale",
                          sections=sections, parameters=parameters, versions=_versions(), timings=timings)
    say(f"{report}: written in {timings['total']:.0f} s")
    return report



def _mixed_arena(s: dict, data: Path, out: Path, figures: Path, random_feats: pd.DataFrame, quiet: list[str],
                 progress: bool, say: Callable[[str], None]) -> str:
    """Step 5: random runs on the mixed arena, recognised by models of the random one-ground runs; the
    ground-aware eSMC agent against the paper's on it, paired by seed. Returns the report's section."""
    from puppy_models.recognition import GroundRecognizer

    seeds = range(s["seed"], s["seed"] + s["arena_seeds"])
    say(f"[5/5] beyond the paper, on the mixed arena {ARENA}: {s['arena_random_epochs']} random-gait epochs per seed "
        f"recognised, then the ground-aware and the paper's eSMC agent, {s['arena_esmc_epochs']} epochs each, "
        f"seeds {seeds[0]}-{seeds[-1]}")
    recognizer = GroundRecognizer().fit(random_feats)
    recognizer_file = recognizer.save(out / "recognizer.json.gz")
    common = ("--arena", ARENA, "--jobs", s["jobs"], "--out", data, *quiet)
    for seed in seeds:
        _puppy("collect", "sim", *common, "--agent", RANDOM_AGENT, "--epochs", s["arena_random_epochs"], "--seed",
               seed, progress=progress)
        for agent in ((ESMC_AGENT,), ("esmc-aware", "--option", f"recognizer={recognizer_file.resolve()}")):
            _puppy("collect", "sim", *common, "--agent", *agent, "--epochs", s["arena_esmc_epochs"],
                   "--calibration-epochs", s["calibration_epochs"], "--seed", seed, progress=progress)
    dataset = Dataset(data)
    metas = {r: dataset.run_meta(r) for r in dataset.run_ids}
    mixed_random = [r for r, m in metas.items() if is_mixed(m) and m.ground == ARENA and m.agent == RANDOM_AGENT
                    and m.seed in seeds and m.parameters.get("n_epochs") == s["arena_random_epochs"]]
    result = recognize(dataset, recognizer, runs=sorted(mixed_random))
    rec = result["summary"]
    write_json(out / "recognition.json", rec)
    first = sorted(mixed_random)[0]
    plot_recognition_path(result["epochs"][result["epochs"]["run_id"] == first],
                          dataset.run_meta(first).parameters["ground"], figures / "recognition_path.png",
                          title=f"{first}: the robot's path, one dot per epoch (tiles shaded by ground; star: start)")
    study, tables = ground_aware_study(dataset, window=max(s["window_epochs"] // 2, 1), last=s["window_epochs"],
                                       span=s["span_epochs"], seed=s["seed"])
    write_json(out / "ground_aware.json", study)
    plot_ground_aware(study, tables, figures / "ground_aware.png")
    crossings = rec["crossings"]
    latency = ("none caught" if not crossings["caught"] else
               f"{crossings['caught']} caught before the robot moved on, median latency "
               f"{crossings['median_latency_epochs']:g} epochs (mean {crossings['mean_latency_epochs']:.1f}; 90% "
               f"within {crossings['latency_quantiles_epochs']['0.9']:g})")
    confusion = pd.DataFrame(rec["confusion"]).T.rename_axis("true (rows), recognised (columns)").reset_index()
    entry = study["arenas"].get(ARENA)
    html = (f"<p>The floor of the arena is a checkerboard of 5-m tiles of the four grounds. A recogniser "
            f"(docs/recognition.md) holds a posterior over the grounds after every epoch: one eSMC model per ground, "
            f"learned from the random-gait runs above, and a hidden Markov model with a switch rate of "
            f"{recognizer.switch_rate:g} per epoch. Over {len(mixed_random)} random-gait run(s) of "
            f"{s['arena_random_epochs']} epochs on the arena, the most probable ground was the one under the robot "
            f"in <b>{100 * rec['accuracy']:.1f}%</b> of the {rec['n_usable']} usable epochs (chance, the most "
            f"frequent ground: {100 * rec['chance']:.1f}%; epochs that did not cross an edge: "
            f"{100 * rec['accuracy_within_tiles']:.1f}%). The robot crossed {crossings['n']} edges between grounds, "
            f"{latency}.</p>" + table_html(confusion)
            + image_tag(figures / "recognition_path.png", "the path by true and recognised ground"))
    if entry is not None:
        last = entry["last"]
        rows = [{"agent": "eSMC (the paper's)" if a == "blind" else "eSMC, a model per recognised ground",
                 "last-window value": last[a]["mean"], "95% CI": "[{:.3f}, {:.3f}]".format(*last[a]["ci95"])}
                for a in ("blind", "aware")]
        seeds_table = pd.DataFrame([{"seed": d["seed"], "aware - blind": d["difference"],
                                     "95% CI": "[{:+.3f}, {:+.3f}]".format(*d["ci95"])} for d in last["per_seed"]])
        by_ground = pd.DataFrame([{"ground under the robot": g, "blind": r["blind"]["mean"], "aware": r["aware"]["mean"],
                                   "aware - blind": r.get("difference"),
                                   "share of epochs (aware)": r["aware"]["share_of_epochs"]}
                                  for g, r in entry["by_ground"].items()])
        html += (f"<p>The ground-aware eSMC agent keeps one model and value table per ground and acts with the one "
                 f"the recogniser believes; the paper's agent keeps one. Both on the arena, {entry['n_epochs']} "
                 f"epochs, paired by seed (same terrain, start and learner seed). The aware agent's belief was the "
                 f"ground under it in {100 * entry['recognition']['belief_right']:.1f}% of its epochs. Last "
                 f"{study['parameters']['last_epochs']} epochs:</p>" + table_html(pd.DataFrame(rows), floatfmt="{:.3f}")
                 + table_html(seeds_table, floatfmt="{:+.3f}") + "<p>By the ground under the robot:</p>"
                 + table_html(by_ground, floatfmt="{:.3f}") + image_tag(figures / "ground_aware.png", "ground-aware"))
    return html


def _spread_html(spread: pd.DataFrame, seeds: int) -> str:
    """:func:`analyses.classification.collection_spread`'s summary as a paragraph and a table (percent)."""
    table = spread.copy()
    for c in ("accuracy_mean", "accuracy_sd", "accuracy_min", "accuracy_max"):
        table[c] = 100 * table[c]
    table = table.rename(columns={c: c + " (%)" for c in table.columns if c.startswith("accuracy")})
    return (f"<p>One collection is one draw. The same study (stratified folds) on each of {seeds} random-gait "
            "collections made with consecutive seeds: the mean over the collections, their standard deviation and "
            "range. Per collection: <code>classification_seeds.csv</code>.</p>" + table_html(table))


def _sequence_null_html(results: pd.DataFrame) -> str:
    """The per-key conditions under stratified folds beside their label-permutation null, as a table (percent)."""
    rows = results[(results["cv"] == "stratified") & results["condition"].str.startswith("ground|sensors+gait")]

    def band(what: str) -> list[str]:
        return [f"{100 * lo:.1f}-{100 * hi:.1f}" for lo, hi in zip(rows[f"null_{what}_low"], rows[f"null_{what}_high"])]
    table = pd.DataFrame({
        "condition": rows["condition"], "folds": rows["folds"], "used": rows["n_groups"], "skipped": rows["n_skipped"],
        "mean (%)": 100 * rows["accuracy_mean"], "weighted (%)": 100 * rows["accuracy_weighted"],
        "null mean 95% (%)": band("mean"),
        "best": rows["best_group"], "best (%)": 100 * rows["best_accuracy"], "best n": rows["best_n_examples"],
        "best n with reflex": rows["best_n_reflex"],
        "null best 95% (%)": band("best"),
        "p mean": rows["p_mean"], "p best": rows["p_best"],
        "examples with reflex": rows["n_reflex_examples"], "examples": rows["n_examples"]})
    n = int(rows["n_permutations"].max()) if len(rows) else 0
    return ("<p>One classifier per gait (pair, triple), each folded at its own sample size (k = the smaller of "
            "the folds and its smallest per-ground count; at least two examples per ground). <i>mean</i> is the "
            "paper's average over gaits (sequences), <i>weighted</i> the average over examples. The null is the "
            f"same study with the grounds shuffled within each gait (sequence), {n} times: the best of many small "
            "classifiers is high by chance alone. p: the share of shuffles at least as high (one-sided, "
            "1/(n+1) at least). Examples with reflex: sequences holding a wall-reflex epoch, whose gait the "
            "reflex chose.</p>" + table_html(table, floatfmt="{:.3g}"))


def _classification_table(results: pd.DataFrame) -> pd.DataFrame:
    table = results[["condition", "cv", "accuracy_mean", "accuracy_std", "best_group", "best_accuracy", "chance",
                     "n_examples", "paper_accuracy_mean", "paper_best_accuracy"]].copy()
    for c in ("accuracy_mean", "accuracy_std", "best_accuracy", "chance", "paper_accuracy_mean", "paper_best_accuracy"):
        table[c] = 100 * table[c]
    return table.rename(columns={c: c + " (%)" for c in table.columns if "accuracy" in c or c == "chance"})


def _adaptation_table(summary: dict, preferences: pd.DataFrame) -> pd.DataFrame:
    paper = preferences.set_index("ground")["gaits"].to_dict()
    rows = []
    for ground, entry in summary["grounds"].items():
        above = entry.get("above_random", {})
        for arm in entry["runs"]:
            e = entry[arm]
            agent = f"{arm} (valued again)" if arm in entry.get("revalued", {}) else arm
            rows.append({"ground": ground, "agent": agent, "irregularity": e.get("irregularity_reading", ""),
                         "epochs": e["n_epochs"], "window": e["window_epochs"],
                         "first mean value": e["first_mean_value"],
                         "first 95% CI": "[{:.3f}, {:.3f}]".format(*e["first_ci95"]),
                         "last mean value": e["last_mean_value"],
                         "last 95% CI": "[{:.3f}, {:.3f}]".format(*e["last_ci95"]),
                         "most selected (last window)": ", ".join(e["most_selected_gaits"]),
                         "chosen random-valued, last window": e.get("last_random_valued_share"),
                         "paper prefers": ", ".join(paper.get(ground, [])) if arm in entry["learning"] else "",
                         "above random": ("yes" if above[arm] else "no") if arm in above else ""})
    return pd.DataFrame(rows)


def _comparison_table(comparison: dict) -> pd.DataFrame:
    rows = []
    for ground, entry in comparison["grounds"].items():
        for rank in entry["ranking"]:
            e = entry[rank["arm"]]
            rows.append({"ground": ground, "agent": rank["arm"], "irregularity": rank.get("irregularity_reading", ""),
                         "last mean value": rank["last_mean_value"],
                         "last 95% CI": "[{:.3f}, {:.3f}]".format(*rank["last_ci95"]),
                         "above the next": "" if rank["above_next"] is None else
                         ("yes" if rank["above_next"] else "no"),
                         "epochs to 90%": e["epochs_to_90"] if e["epochs_to_90"] is not None else "",
                         "most selected (last window)": ", ".join(e["most_selected_gaits"])})
    return pd.DataFrame(rows)


def _summary_html(s: dict, scale: str, runs: pd.DataFrame, results: pd.DataFrame, summary: dict) -> str:
    lines = [f"<p>Scale <code>{scale}</code>: {s['random_epochs']} random-gait epochs and {s['esmc_epochs']} "
             f"closed-loop epochs of the eSMC agent (each reading) and of each learning baseline on each ground ({len(runs)} runs, "
             f"{runs['duration_s'].sum() / 3600:.2f} simulated hours), seed {s['seed']}. The value's irregularity "
             "is 1 for identical gait periods, the postprint's words, except in the arms named "
             "<code>:dissimilarity</code>.</p><ul>"]
    strat = results[results["cv"] == "stratified"].set_index("condition")
    for condition in ("gait|sensors", "ground|sensors", "ground|sensors+gait", "ground|sensors+gait2"):
        if condition in strat.index:
            r = strat.loc[condition]
            paper = r["paper_accuracy_mean"]
            lines.append(f"<li><code>{condition}</code>: {100 * r['accuracy_mean']:.1f}%"
                         + ("" if isinstance(paper, float) and math.isnan(paper) else f" (paper {100 * paper:.1f}%)")
                         + "</li>")
    for ground, entry in summary["grounds"].items():
        for arm, ok in entry.get("above_random", {}).items():
            baseline = entry["baselines"][arm]  # valued by the arm's reading
            lines.append(f"<li>{ground}: the eSMC agent's ({arm_variant(arm)}) last-window value "
                         f"{entry[arm]['last_mean_value']:.3f} vs {baseline} "
                         f"{entry[baseline]['last_mean_value']:.3f}: "
                         f"<span class=\"{'pass' if ok else 'fail'}\">{'above, intervals apart' if ok else 'not above'}"
                         "</span></li>")
    lines.append("</ul><p class=\"note\">Accuracies: naive Bayes, stratified 10-fold (the paper's scheme) unless "
                 "the scale says otherwise; grouped folds in the tables. Values: the paper's v(t), "
                 "docs/esmc.md.</p>")
    return "\n".join(lines)


def _diagnostics_html(diagnostics: dict) -> str:
    """The gait diagnostics (:func:`analyses.classification.gait_diagnostics`) as a paragraph and two tables."""
    per_ground = diagnostics["per_ground"].assign(accuracy=lambda t: 100 * t["accuracy"],
                                                  chance=lambda t: 100 * t["chance"])
    merged = pd.DataFrame([{"merged": pair, "gait accuracy (%)": 100 * acc}
                           for pair, acc in diagnostics["mirrors_merged"].items()])
    return (f"<p>Diagnostics of the gait classes, beside the paper's conditions: gait|sensors is "
            f"{100 * diagnostics['accuracy']:.1f}% over all grounds (its confusion matrix is the first panel "
            "above). Within one ground (a gait classifier trained and tested on that ground's epochs):</p>"
            + table_html(per_ground.rename(columns={"accuracy": "gait accuracy (%)", "chance": "chance (%)"}),
                         floatfmt="{:.1f}")
            + ("<p>With the mirror images (left/right) of a pair counted as one gait:</p>"
               + table_html(merged, floatfmt="{:.1f}") if len(merged) else ""))


def _run_versions_html(dataset: Dataset) -> str:
    """The software the runs were simulated with and where, as each run records it: one row per set
    of versions and platform."""
    recorded = dataset.software_versions()
    if not recorded:
        return "<p>The runs record no software versions.</p>"
    table = pd.DataFrame([{**entry["versions"], **(entry["platform"] or {}), "runs": entry["n_runs"]}
                          for entry in recorded]).fillna("not recorded")
    table = table[[c for c in table.columns if c != "runs"] + ["runs"]]  # the count last, whichever row came first
    return ("<p>The runs were simulated with these releases, on these platforms (as each run records them):</p>"
            + table_html(table))


def _flags_html(dataset: Dataset) -> str:
    epochs = dataset.epochs(derived=[EPOCH_VALUES])
    flags = epochs.groupby("run_id")[["tumbled", "reflex", "discarded"]].sum().reset_index()
    values = epochs.groupby("run_id")["value"].mean().rename("mean value").reset_index()
    return table_html(flags.merge(values, on="run_id"))


__all__ = ["ReproduceError", "load_scales", "reproduce"]
