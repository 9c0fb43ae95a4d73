"""``puppy analyze recognize``: online ground recognition over runs on mixed arenas (beyond the paper)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from puppy_data.dataset import Dataset

from ..study import AnalysisError, Section, Study, names


@dataclass(frozen=True)
class RecognizeOptions:
    """Where the per-ground models come from, and which runs are recognised."""

    models: Path | None = None  #: a dataset of one-ground runs, or a recognizer file
    recognizer: Any = None  #: a fitted :class:`~puppy_models.recognition.GroundRecognizer` instead
    switch_rate: float | None = None  #: per epoch; default 0.01, or the recognizer file's own
    train_agent: str | None = None  #: learn from this agent's one-ground runs only
    runs: tuple[str, ...] | None = None  #: default every run on a mixed arena


@dataclass
class RecognizeResult:
    """:func:`analyses.recognition.recognize`'s tables and summary, the recognizer and each mixed run's arena."""

    summary: dict[str, Any]
    epochs: pd.DataFrame
    crossings: pd.DataFrame
    confusion: pd.DataFrame
    recognizer: Any
    arenas: dict[str, dict]  #: run id -> its ground parameters (the arena's tiles), for the path figures


class Recognize(Study):
    name = "recognize"
    help = ("online ground recognition over runs on mixed arenas: posteriors, accuracy, confusion, latency "
            "after crossings (beyond the paper)")
    files = ("recognition.json", "posteriors.parquet", "crossings.csv", "confusion.csv", "recognizer.json.gz",
             "path_<run>.png")

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        p.add_argument("--models", required=True, type=Path, metavar="MODELS",
                       help="a dataset of one-ground runs to learn the per-ground models from, or a recognizer "
                            "file an earlier run wrote (recognizer.json.gz)")
        p.add_argument("--switch-rate", type=float, default=None, metavar="P",
                       help="the persistence prior: probability per epoch that the ground changes (default 0.01; "
                            "with a recognizer file, its own)")
        p.add_argument("--train-agent", metavar="NAME",
                       help="learn from the one-ground runs of this agent only (e.g. random); default all")
        p.add_argument("--runs", type=names, metavar="ID,...",
                       help="recognise these runs (comma-separated ids); default every run on a mixed arena")

    def options(self, args: argparse.Namespace) -> RecognizeOptions:
        if args.switch_rate is not None and not 0 <= args.switch_rate < 1:
            raise AnalysisError(None, f"--switch-rate must lie in [0, 1), got {args.switch_rate}")
        return RecognizeOptions(models=args.models, switch_rate=args.switch_rate, train_agent=args.train_agent,
                                runs=None if args.runs is None else tuple(args.runs))

    def run(self, dataset: Dataset, options: RecognizeOptions) -> RecognizeResult:
        from ..recognition import is_mixed, recognize

        recognizer = options.recognizer or _recognizer(options)
        result = recognize(dataset, recognizer, runs=None if options.runs is None else list(options.runs))
        run_ids = result["epochs"]["run_id"].unique()
        arenas = {r: dataset.run_meta(r).parameters["ground"] for r in sorted(run_ids)
                  if is_mixed(dataset.run_meta(r))}
        return RecognizeResult(result["summary"], result["epochs"], result["crossings"], result["confusion"],
                               recognizer, arenas)

    def write(self, result: RecognizeResult, out: Path, *, figures: Path | None = None) -> list[Path]:
        from puppy_data.tempfiles import atomic_path

        from ..figures import plot_recognition_path
        from ..report import write_csv, write_json

        figures = figures or out
        written = [result.recognizer.save(out / "recognizer.json.gz")]
        write_json(out / "recognition.json", result.summary)
        with atomic_path(out / "posteriors.parquet") as tmp:
            result.epochs.to_parquet(tmp, index=False)
        write_csv(out / "crossings.csv", result.crossings, index=False)
        write_csv(out / "confusion.csv", result.confusion)
        written += [out / f for f in ("recognition.json", "posteriors.parquet", "crossings.csv", "confusion.csv")]
        for run_id, ground in result.arenas.items():
            path = figures / f"path_{run_id}.png"
            plot_recognition_path(result.epochs[result.epochs["run_id"] == run_id], ground, path,
                                  title=f"{run_id}: the robot's path, one dot per epoch (tiles shaded by ground; "
                                        "star: start)")
            written.append(path)
        return written

    def summary(self, result: RecognizeResult) -> list[str]:
        s = result.summary
        crossings = s["crossings"]
        lines = [f"recognised {s['n_usable']} usable epochs of {len(s['runs'])} run(s): accuracy "
                 f"{100 * s['accuracy']:.1f}% (within tiles {100 * s['accuracy_within_tiles']:.1f}%, chance "
                 f"{100 * s['chance']:.1f}%), switch rate {result.recognizer.switch_rate:g} per epoch"]
        if crossings["n"]:
            lines.append(f"{crossings['n']} boundary crossings, {crossings['caught']} caught before the next; median "
                         f"latency {crossings['median_latency_epochs']:g} epochs (mean "
                         f"{crossings['mean_latency_epochs']:.1f})" if crossings["caught"] else
                         f"{crossings['n']} boundary crossings, none caught before the next")
        return lines

    def report(self, result: RecognizeResult, figures: Path) -> list[Section]:
        from ..report import image_tag, table_html

        rec, crossings = result.summary, result.summary["crossings"]
        latency = ("none caught" if not crossings["caught"] else
                   f"{crossings['caught']} caught before the robot moved on, median latency "
                   f"{crossings['median_latency_epochs']:g} epochs (mean {crossings['mean_latency_epochs']:.1f}; 90% "
                   f"within {crossings['latency_quantiles_epochs']['0.9']:g})")
        confusion = pd.DataFrame(rec["confusion"]).T.rename_axis("true (rows), recognised (columns)").reset_index()
        first = next(iter(result.arenas), None)
        html = (f"<p>A recogniser (docs/recognition.md) holds a posterior over the grounds after every epoch: one "
                f"eSMC model per ground, learned from the random-gait runs on one ground, and a hidden Markov model "
                f"with a switch rate of {result.recognizer.switch_rate:g} per epoch. Over {len(rec['runs'])} run(s), "
                f"{rec['n_epochs']} epochs, the most probable ground was the one under the robot in "
                f"<b>{100 * rec['accuracy']:.1f}%</b> of the {rec['n_usable']} usable epochs (chance, the most "
                f"frequent ground: {100 * rec['chance']:.1f}%; epochs that did not cross an edge: "
                f"{100 * rec['accuracy_within_tiles']:.1f}%). The robot crossed {crossings['n']} edges between "
                f"grounds, {latency}.</p>" + table_html(confusion)
                + ("" if first is None else
                   image_tag(figures / f"path_{first}.png", "the path by true and recognised ground")))
        return [Section("Recognising the ground while walking a mixed arena (beyond the paper)", html)]


def _recognizer(options: RecognizeOptions):
    """The recognizer of ``options.models``: learned from a dataset, or loaded from a recognizer file."""
    from puppy_data.dataset import MANIFEST
    from puppy_models.recognition import DEFAULT_SWITCH_RATE, GroundRecognizer

    from ..recognition import train_recognizer

    if options.models is None:
        raise AnalysisError(None, "recognition needs models: a dataset of one-ground runs or a recognizer file")
    if (options.models / MANIFEST).is_file():
        rate = DEFAULT_SWITCH_RATE if options.switch_rate is None else options.switch_rate
        return train_recognizer(Dataset(options.models), agent=options.train_agent, switch_rate=rate)
    if options.train_agent is not None:
        raise AnalysisError(options.models, "is a recognizer file, already trained: --train-agent needs a dataset")
    recognizer = GroundRecognizer.load(options.models)
    if options.switch_rate is not None:
        recognizer.switch_rate = options.switch_rate
    return recognizer


STUDY = Recognize()
