"""``puppy analyze ...``: the analyses' subcommands (entry point ``puppy.commands``)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from puppy_data.errors import PuppyError


class AnalysisError(PuppyError):
    """An analysis command was given input it cannot use."""


def register(subparsers) -> None:
    analyze = subparsers.add_parser("analyze", help="studies over a dataset")
    studies = analyze.add_subparsers(title="studies", metavar="STUDY", required=True)

    p = studies.add_parser("classify", help="gait and ground classification with action context (Fig. 2)")
    p.add_argument("dataset", type=Path, metavar="DATASET")
    p.add_argument("--out", required=True, type=Path, metavar="DIR",
                   help="folder for classification.json, classification.csv and fig2.png")
    p.add_argument("--cv", choices=("stratified", "grouped", "both"), default="both",
                   help="cross-validation: the paper's stratified folds, folds grouped by run or time block, "
                        "or both (default)")
    p.add_argument("--folds", type=int, default=10, metavar="K", help="number of folds (default 10)")
    p.add_argument("--block-epochs", type=int, default=60, metavar="N",
                   help="epochs per time block for grouped folds (default 60, i.e. 2 min)")
    p.add_argument("--seed", type=int, default=0, metavar="S",
                   help="seed of the fold shuffling and of the permutations (default 0)")
    p.add_argument("--per-key-cv", choices=("kfold", "loo"), default="kfold",
                   help="stratified folds of each gait (sequence): k = min(K, its smallest per-ground count), "
                        "the default, or leave-one-out (minutes at paper scale)")
    p.add_argument("--permutations", type=int, default=200, metavar="N",
                   help="label permutations for the chance band of the gait (sequence) conditions, stratified "
                        "folds (default 200; 0 for none)")
    p.add_argument("--jobs", type=int, default=1, metavar="J", help="folds evaluated in parallel (default 1)")
    p.add_argument("--backend", choices=("local", "dask"), default="local",
                   help="local processes (default) or a Dask cluster for the folds (docs/cluster.md)")
    p.add_argument("--address", metavar="tcp://HOST:PORT", help="a running Dask scheduler (with --backend dask)")
    p.add_argument("--agent", metavar="NAME|all",
                   help="study the runs of this agent (puppy info lists them; imported logs are 'imported'), or "
                        "all runs; default random, the random-gait runs, as the paper did")
    p.add_argument("--runs", metavar="ID,...", help="study these runs (comma-separated ids) instead")
    p.set_defaults(func=cmd_classify)

    p = subparsers.add_parser("reproduce", help="collect, run both studies and write report.html (the paper's "
                                                "Figs. 2 and 3)")
    p.add_argument("--scale", default="quick", metavar="quick|paper",
                   help="quick (about 5 minutes on 2 cores) or paper (the paper's scale); default quick")
    p.add_argument("--out", required=True, type=Path, metavar="DIR",
                   help="folder for the dataset, the figures, the tables and report.html")
    p.add_argument("--scales", type=Path, metavar="FILE.toml",
                   help="a scales file of the form of analyses/data/reproduce.toml instead of the built-in one")
    p.add_argument("--seeds", type=int, default=1, metavar="N",
                   help="also collect the random-gait runs of the next N-1 seeds and report the classification "
                        "study's spread over the N collections (default 1)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_reproduce)

    p = studies.add_parser("adaptation", help="value and gait selection of the eSMC agent over time (Fig. 3)")
    p.add_argument("dataset", type=Path, metavar="DATASET")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="folder for adaptation.json and fig3.png")
    _selection_arguments(p)
    _window_arguments(p)
    p.set_defaults(func=cmd_adaptation)

    p = studies.add_parser("value-terms", help="each gait's mean value per ground in random-gait runs, split into "
                                                "its terms, under each reading of the irregularity")
    p.add_argument("dataset", type=Path, metavar="DATASET")
    p.add_argument("--out", required=True, type=Path, metavar="FILE.csv", help="the table, one row per reading, "
                                                                              "ground and gait")
    p.add_argument("--agent", default="random", help="the runs' agent (default random)")
    p.set_defaults(func=cmd_value_terms)

    p = studies.add_parser("compare-agents", help="every agent of the dataset against the others: value over "
                                                  "time per ground, last-window means, time to 90%% (beyond the paper)")
    p.add_argument("dataset", type=Path, metavar="DATASET")
    p.add_argument("--out", required=True, type=Path, metavar="DIR",
                   help="folder for compare_agents.json and compare_agents.png")
    _selection_arguments(p)
    _window_arguments(p)
    p.set_defaults(func=cmd_compare_agents)


    p = studies.add_parser("recognize", help="online ground recognition over runs on mixed arenas: posteriors, "
                                             "accuracy, confusion, latency after crossings (beyond the paper)")
    p.add_argument("dataset", type=Path, metavar="DATASET", help="a dataset holding runs on mixed arenas")
    p.add_argument("--models", required=True, type=Path, metavar="MODELS",
                   help="a dataset of one-ground runs to learn the per-ground models from, or a recognizer file "
                        "an earlier run wrote (recognizer.json.gz)")
    p.add_argument("--out", required=True, type=Path, metavar="DIR",
                   help="folder for recognition.json, posteriors.parquet, crossings.csv, confusion.csv, "
                        "recognizer.json.gz and a path figure per run")
    p.add_argument("--switch-rate", type=float, default=None, metavar="P",
                   help="the persistence prior: probability per epoch that the ground changes (default 0.01; "
                        "with a recognizer file, its own)")
    p.add_argument("--train-agent", metavar="NAME",
                   help="learn from the one-ground runs of this agent only (e.g. random); default all")
    p.add_argument("--runs", type=_names, metavar="ID,...",
                   help="recognise these runs (comma-separated ids); default every run on a mixed arena")
    p.set_defaults(func=cmd_recognize)


    p = studies.add_parser("ground-aware", help="the ground-aware eSMC agent against the paper's on mixed arenas, "
                                                "paired by seed: value over time, per ground, gaits (beyond the paper)")
    p.add_argument("dataset", type=Path, metavar="DATASET")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="folder for ground_aware.json and "
                                                                          "ground_aware.png")
    p.add_argument("--window", type=int, default=2500, metavar="N",
                   help="epochs per window of the value over time (default 2500)")
    p.add_argument("--last", type=int, default=5000, metavar="N", help="epochs of the last window (default 5000)")
    p.add_argument("--span", type=int, default=5000, metavar="N", help="smoothing window of the curves (default 5000)")
    p.add_argument("--block", type=int, default=100, metavar="N",
                   help="bootstrap block for 5,000 epochs, scaled as the cube root (default 100)")
    p.add_argument("--bootstrap", type=int, default=2000, metavar="B", help="bootstrap resamples (default 2000)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the bootstrap (default 0)")
    p.set_defaults(func=cmd_ground_aware)


def _write_into(out: Path, *writers) -> None:
    """Make the folder ``out`` and call each writer with it; a failed write is one line naming the folder."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        for write in writers:
            write(out)
    except OSError as err:
        raise AnalysisError(out, f"cannot write: {err.strerror or err}") from err


def _split_names(text: str) -> list[str]:
    """The names of a comma-separated list, stripped, empty ones left out."""
    return [name.strip() for name in text.split(",") if name.strip()]


def _names(text: str) -> list[str]:
    """A comma-separated list of names, as an argparse type."""
    names = _split_names(text)
    if not names:
        raise argparse.ArgumentTypeError("expected NAME,... (comma-separated)")
    return names


def _selection_arguments(p) -> None:
    """Which runs the adaptation study and the agents' comparison take."""
    p.add_argument("--agents", type=_names, metavar="NAME,...",
                   help="only the runs of these agents, as recorded (puppy info lists them; e.g. random,esmc), "
                        "or arms (e.g. esmc:per-action, one reading); default every agent")
    p.add_argument("--grounds", type=_names, metavar="NAME,...", help="only the runs on these grounds; default all")


def _window_arguments(p) -> None:
    """The smoothing and window options the adaptation study and the agents' comparison share."""
    p.add_argument("--span", type=int, default=5000, metavar="N",
                   help="smoothing window in epochs (default 5000, the paper's)")
    p.add_argument("--window", type=int, default=5000, metavar="N",
                   help="epochs of the first and last windows compared (default 5000)")
    p.add_argument("--block", type=int, default=100, metavar="N",
                   help="block length of the circular block bootstrap for a 5,000-epoch window, epochs; "
                        "scaled as the cube root of shorter or longer windows (default 100)")
    p.add_argument("--bootstrap", type=int, default=2000, metavar="B", help="bootstrap resamples (default 2000)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the bootstrap (default 0)")


def _check_window_arguments(args: argparse.Namespace) -> None:
    for name in ("span", "window", "block", "bootstrap"):
        if getattr(args, name) < 1:
            raise AnalysisError(None, f"--{name} must be at least 1, got {getattr(args, name)}")
    if args.out.exists() and not args.out.is_dir():
        raise AnalysisError(args.out, "is a file; --out names a folder")


def cmd_classify(args: argparse.Namespace) -> int:
    from puppy_data.dataset import Dataset
    from puppy_data.executor import joblib_backend
    from puppy_models.features import EPOCH_FEATURES

    from .classification import StudyError, classification_study, gait_diagnostics
    from .figures import plot_fig2
    from .paper_results import load_paper_results
    from .report import write_csv, write_json

    if args.folds < 2:
        raise AnalysisError(None, f"--folds must be at least 2, got {args.folds}")
    if args.block_epochs < 1:
        raise AnalysisError(None, f"--block-epochs must be at least 1, got {args.block_epochs}")
    if args.out.exists() and not args.out.is_dir():
        raise AnalysisError(args.out, "is a file; --out names a folder")
    if args.jobs < 1:
        raise AnalysisError(None, f"--jobs must be at least 1, got {args.jobs}")
    if args.permutations < 0:
        raise AnalysisError(None, f"--permutations must be at least 0, got {args.permutations}")
    if args.address is not None and args.backend != "dask":
        raise AnalysisError(None, "--address names a Dask scheduler: use it with --backend dask")
    dataset = Dataset(args.dataset)
    if not dataset.run_ids:
        raise AnalysisError(args.dataset, "the dataset holds no runs")
    runs, agent = study_runs(dataset, args.agent, args.runs)
    features = dataset.epochs(run=list(runs["run_id"]), derived=[EPOCH_FEATURES])
    try:
        with joblib_backend(args.backend, workers=args.jobs, address=args.address) as n_jobs:
            results = classification_study(features, args.cv, n_splits=args.folds, seed=args.seed,
                                           block_epochs=args.block_epochs, per_key_cv=args.per_key_cv,
                                           n_permutations=args.permutations, progress=True,
                                           n_jobs=None if n_jobs == 1 else n_jobs)
        diagnostics = gait_diagnostics(features, n_splits=args.folds, seed=args.seed)
    except StudyError as err:  # about the chosen runs' epochs, i.e. the dataset
        if err.path is not None:
            raise
        raise StudyError(args.dataset, err.problem) from err
    paper = load_paper_results("sim")
    # The paper's simulator figures beside ours, for the reader of the files.
    results = results.merge(paper.drop(columns="robot").rename(columns={"accuracy_mean": "paper_accuracy_mean",
                                                                        "best_accuracy": "paper_best_accuracy"}),
                            on="condition", how="left")
    try:
        args.out.mkdir(parents=True, exist_ok=True)
        rows = json_records(results)
        write_json(args.out / "classification.json", rows)
        write_csv(args.out / "classification.csv", results, index=False)
        plot_fig2(results, paper, args.out / "fig2.png")
        write_json(args.out / "diagnostics.json", diagnostics_record(diagnostics))
        write_csv(args.out / "gait_confusion.csv", diagnostics["confusion"], index_label="true gait")
        # which runs the figures rest on: the agent asked for (none with --runs alone) and each run
        used = {"agent": agent, "runs": json_records(runs[["run_id", "agent", "ground", "source", "n_epochs"]])}
        write_json(args.out / "runs.json", used)
    except OSError as err:
        raise AnalysisError(args.out, f"cannot write: {err.strerror or err}") from err
    for r in results.itertuples():
        best = "" if r.best_group == "all" else \
            f", best {r.best_group} {100 * r.best_accuracy:.1f}% (n={r.best_n_examples})"
        groups = "" if r.best_group == "all" else f", {r.n_groups} groups used, {r.n_skipped} skipped"
        null = "" if not r.n_permutations else \
            (f"; shuffled grounds, 95%: mean {100 * r.null_mean_low:.1f}-{100 * r.null_mean_high:.1f}, "
             f"best {100 * r.null_best_low:.1f}-{100 * r.null_best_high:.1f}")
        print(f"{r.cv:>10}  {r.condition:<26} {100 * r.accuracy_mean:5.1f}% +- {100 * r.accuracy_std:4.1f} "
              f"(chance {100 * r.chance:.1f}%{groups}{best}{null})")
    print(f"diagnostics (not in the paper): gait|sensors {100 * diagnostics['accuracy']:.1f}%; within one ground: "
          + ", ".join(f"{r.ground} {100 * r.accuracy:.1f}%" for r in diagnostics["per_ground"].itertuples())
          + "".join(f"; {pair} merged {100 * acc:.1f}%" for pair, acc in diagnostics["mirrors_merged"].items()))
    print(f"{args.out}: classification.json, classification.csv, fig2.png, diagnostics.json, gait_confusion.csv, "
          "runs.json")
    return 0


#: Up to this many runs, the study prints their ids; beyond, counts per agent and ground.
MAX_RUNS_LISTED = 12


def study_runs(dataset, agent: str | None, run_ids: str | None):
    """The runs a study uses, as :meth:`Dataset.runs` rows, and the agent they were chosen by.

    ``run_ids`` (comma-separated) if given, narrowed to ``agent`` if that is
    given too; else the runs of ``agent``, by default ``random``; ``all``
    takes every run. Runs on a mixed arena are left out: their ``ground`` names
    the arena, not a ground to classify. Prints which runs on stdout, and a
    note on stderr when they mix agents.
    """
    from .recognition import is_mixed

    known = dataset.runs()
    known = known[[not is_mixed(dataset.run_meta(r)) for r in known["run_id"]]]
    if run_ids is None:
        agent = agent or "random"
        chosen = known
    else:
        ids = _split_names(run_ids)
        if not ids:
            raise AnalysisError(None, "--runs names no run")
        chosen = dataset.runs(run=ids)  # an unknown id is a one-line DatasetError naming the known ones
    if agent not in (None, "all"):
        chosen = chosen[chosen["agent"] == agent]
    if chosen.empty:
        counts = ", ".join(f"{a} ({n})" for a, n in known["agent"].value_counts().sort_index().items())
        raise AnalysisError(dataset.path, f"no runs of agent {agent!r} among those chosen; the "
                                          f"dataset's runs are of {counts}: choose with --agent NAME or --agent all")
    agents = ", ".join(f"{a}: {n}" for a, n in chosen["agent"].value_counts().sort_index().items())
    if len(chosen) <= MAX_RUNS_LISTED:
        print(f"studying {len(chosen)} runs ({agents}): " + ", ".join(chosen["run_id"]))
    else:  # hundreds of ids on one line say less than a count per ground; runs.json lists them
        grounds = ", ".join(f"{g}: {n}" for g, n in chosen["ground"].value_counts().sort_index().items())
        print(f"studying {len(chosen)} runs ({agents}; per ground {grounds}), listed in runs.json")
    if chosen["agent"].nunique() > 1:
        print(f"note: the runs mix agents ({agents}); their gaits follow different policies, so the figures are "
              "not the paper's random-gait protocol", file=sys.stderr)
    return chosen.reset_index(drop=True), agent


def json_records(table) -> list[dict]:
    """A DataFrame's rows as JSON-ready dicts, NaN as null."""
    return [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}
            for row in table.to_dict("records")]


def diagnostics_record(diagnostics: dict) -> dict:
    """:func:`analyses.classification.gait_diagnostics` as plain JSON data (NaN as null)."""
    confusion = diagnostics["confusion"]
    return {"note": "diagnostics of the gait classes, not conditions of the paper",
            "gait_accuracy": diagnostics["accuracy"],
            "gait_accuracy_per_ground": json_records(diagnostics["per_ground"]),
            "gait_accuracy_mirrors_merged": diagnostics["mirrors_merged"],
            "gait_confusion": {"labels": list(confusion.index), "counts": confusion.to_numpy().tolist()}}


def cmd_value_terms(args: argparse.Namespace) -> int:
    from puppy_data.dataset import Dataset
    from puppy_models.value import IRREGULARITY_READINGS

    from .report import write_csv
    from .value_terms import format_markdown, value_terms

    try:
        table = value_terms(Dataset(args.dataset), agent=args.agent)
    except ValueError as err:
        raise AnalysisError(args.dataset, str(err).split(": ", 1)[-1]) from err
    _write_into(args.out.parent, lambda _: write_csv(args.out, table, index=False))
    for reading in IRREGULARITY_READINGS:
        print(f"\nirregularity read as {reading} (terms as they enter the value):\n")
        print(format_markdown(table, reading))
    return 0


def cmd_adaptation(args: argparse.Namespace) -> int:
    from puppy_data.dataset import Dataset

    from .adaptation import adaptation_study
    from .figures import plot_fig3, plot_random_valued
    from .report import write_json

    _check_window_arguments(args)
    dataset = Dataset(args.dataset)
    summary, curves = adaptation_study(dataset, span=args.span, window=args.window, block=args.block,
                                       n_boot=args.bootstrap, seed=args.seed, agents=args.agents,
                                       grounds=args.grounds)
    _write_into(args.out, lambda out: write_json(out / "adaptation.json", summary),
                lambda out: plot_fig3(summary, curves, out / "fig3.png"),
                lambda out: plot_random_valued(summary, curves, out / "random_valued.png"))
    for ground, entry in summary["grounds"].items():
        for arm, run_id in entry["runs"].items():
            s = entry[arm]
            if s["span_epochs"] < args.span:
                print(f"note: {run_id} has {s['n_epochs']} epochs, fewer than --span {args.span}: "
                      "smoothed over the whole run", file=sys.stderr)
            share = "" if "last_random_valued_share" not in s else \
                f"; chosen action random-valued in {100 * s['last_random_valued_share']:.0f}% of the last window"
            print(f"{ground:>10} {arm:>16}: {s['n_epochs']:6d} epochs, value first {s['first_mean_value']:.3f} "
                  f"[{s['first_ci95'][0]:.3f}, {s['first_ci95'][1]:.3f}], last {s['last_mean_value']:.3f} "
                  f"[{s['last_ci95'][0]:.3f}, {s['last_ci95'][1]:.3f}] (windows of {s['window_epochs']}); "
                  f"most selected: {', '.join(s['most_selected_gaits'])}{share}")
        for arm, above in entry.get("above_random", {}).items():
            print(f"{ground:>10}: {arm} above random in the last window: {'yes' if above else 'NO'}")
    print(f"{args.out}: adaptation.json, fig3.png, random_valued.png")
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    from .reproduce import reproduce

    if args.out.exists() and not args.out.is_dir():
        raise AnalysisError(args.out, "is a file; --out names a folder")
    if args.seeds < 1:
        raise AnalysisError(None, f"--seeds must be at least 1, got {args.seeds}")
    reproduce(args.scale, args.out, scales_file=args.scales, seeds=args.seeds, progress=not args.quiet)
    return 0


def cmd_compare_agents(args: argparse.Namespace) -> int:
    from puppy_data.dataset import Dataset

    from .compare_agents import compare_agents
    from .figures import plot_agents
    from .report import write_json

    _check_window_arguments(args)
    summary, curves = compare_agents(Dataset(args.dataset), span=args.span, window=args.window, block=args.block,
                                     n_boot=args.bootstrap, seed=args.seed, agents=args.agents,
                                     grounds=args.grounds)
    _write_into(args.out, lambda out: write_json(out / "compare_agents.json", summary),
                lambda out: plot_agents(summary, curves, out / "compare_agents.png"))
    for ground, entry in summary["grounds"].items():
        for rank in entry["ranking"]:
            s = entry[rank["arm"]]
            low, high = rank["last_ci95"]
            print(f"{ground:>10} {rank['arm']:>18}: last-window value {rank['last_mean_value']:.3f} "
                  f"[{low:.3f}, {high:.3f}], 90% of the way after epoch {s['epochs_to_90']}, "
                  f"most selected {', '.join(s['most_selected_gaits'])}"
                  + (" (above the next)" if rank["above_next"] else ""))
    print(f"{args.out}: compare_agents.json, compare_agents.png")
    return 0


def cmd_recognize(args: argparse.Namespace) -> int:
    from puppy_data.dataset import MANIFEST, Dataset
    from puppy_models.recognition import DEFAULT_SWITCH_RATE, GroundRecognizer

    from .figures import plot_recognition_path
    from .recognition import RecognitionError, is_mixed, recognize, train_recognizer
    from .report import write_json

    if args.out.exists() and not args.out.is_dir():
        raise AnalysisError(args.out, "is a file; --out names a folder")
    if args.switch_rate is not None and not 0 <= args.switch_rate < 1:
        raise AnalysisError(None, f"--switch-rate must lie in [0, 1), got {args.switch_rate}")
    dataset = Dataset(args.dataset)
    try:
        if (args.models / MANIFEST).is_file():
            rate = DEFAULT_SWITCH_RATE if args.switch_rate is None else args.switch_rate
            recognizer = train_recognizer(Dataset(args.models), agent=args.train_agent, switch_rate=rate)
        else:
            if args.train_agent is not None:
                raise AnalysisError(args.models, "is a recognizer file, already trained: --train-agent needs a dataset")
            recognizer = GroundRecognizer.load(args.models)
            if args.switch_rate is not None:
                recognizer.switch_rate = args.switch_rate
        result = recognize(dataset, recognizer, runs=args.runs)
    except RecognitionError as err:
        raise AnalysisError(None, str(err)) from err
    summary = result["summary"]
    try:
        args.out.mkdir(parents=True, exist_ok=True)
        recognizer.save(args.out / "recognizer.json.gz")
        write_json(args.out / "recognition.json", summary)
        result["epochs"].to_parquet(args.out / "posteriors.parquet", index=False)
        result["crossings"].to_csv(args.out / "crossings.csv", index=False)
        result["confusion"].to_csv(args.out / "confusion.csv")
        for run_id, epochs in result["epochs"].groupby("run_id", sort=True):
            if not is_mixed(dataset.run_meta(run_id)):
                continue  # one ground: no arena to draw
            plot_recognition_path(epochs, dataset.run_meta(run_id).parameters["ground"],
                                  args.out / f"path_{run_id}.png", title=f"{run_id}: the robot's path, one dot per "
                                                                       "epoch (tiles shaded by ground; star: start)")
    except OSError as err:
        raise AnalysisError(args.out, f"cannot write: {err.strerror or err}") from err
    crossings = summary["crossings"]
    print(f"recognised {summary['n_usable']} usable epochs of {len(summary['runs'])} run(s): accuracy "
          f"{100 * summary['accuracy']:.1f}% (within tiles {100 * summary['accuracy_within_tiles']:.1f}%, chance "
          f"{100 * summary['chance']:.1f}%), switch rate {recognizer.switch_rate:g} per epoch")
    if crossings["n"]:
        print(f"{crossings['n']} boundary crossings, {crossings['caught']} caught before the next; median latency "
              f"{crossings['median_latency_epochs']:g} epochs (mean {crossings['mean_latency_epochs']:.1f})"
              if crossings["caught"] else f"{crossings['n']} boundary crossings, none caught before the next")
    print(f"{args.out}: recognition.json, posteriors.parquet, crossings.csv, confusion.csv, recognizer.json.gz, "
          "path_<run>.png")
    return 0


def cmd_ground_aware(args: argparse.Namespace) -> int:
    from puppy_data.dataset import Dataset

    from .figures import plot_ground_aware
    from .ground_aware import ground_aware_study
    from .report import write_json

    for name in ("window", "last", "span", "block", "bootstrap"):
        if getattr(args, name) < 1:
            raise AnalysisError(None, f"--{name} must be at least 1, got {getattr(args, name)}")
    if args.out.exists() and not args.out.is_dir():
        raise AnalysisError(args.out, "is a file; --out names a folder")
    summary, tables = ground_aware_study(Dataset(args.dataset), window=args.window, last=args.last, span=args.span,
                                         block=args.block, n_boot=args.bootstrap, seed=args.seed)
    _write_into(args.out, lambda out: write_json(out / "ground_aware.json", summary),
                lambda out: plot_ground_aware(summary, tables, out / "ground_aware.png"))
    for arena, entry in summary["arenas"].items():
        last = entry["last"]
        for agent in ("blind", "aware"):
            s = last[agent]
            print(f"{arena:>12} {agent:>5}: last-window value {s['mean']:.3f} [{s['ci95'][0]:.3f}, {s['ci95'][1]:.3f}] "
                  f"over {len(entry['pairs'])} seed(s)")
        for d in last["per_seed"]:
            print(f"{arena:>12} seed {d['seed']}: aware - blind {d['difference']:+.3f} "
                  f"[{d['ci95'][0]:+.3f}, {d['ci95'][1]:+.3f}]")
        rec = entry["recognition"]["belief_right"]
        if rec is not None:
            print(f"{arena:>12}: the aware agent's belief was the ground under it in {100 * rec:.1f}% of its epochs")
    print(f"{args.out}: ground_aware.json, ground_aware.png")
    return 0
