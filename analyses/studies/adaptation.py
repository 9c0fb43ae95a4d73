"""``puppy analyze adaptation``: value and gait selection of the eSMC agent over time (the paper's Fig. 3)."""

from __future__ import annotations

import argparse
import sys
from abc import abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd

from puppy_data.dataset import Dataset

from ..study import Section, Study, at_least, names


@dataclass(frozen=True)
class WindowOptions:
    """The smoothing and windows of a study of values over time, in epochs, and its bootstrap."""

    span: int = 5000  #: smoothing window (the paper's)
    window: int = 5000  #: epochs of the first and last windows compared
    #: bootstrap block for a 5,000-epoch window, scaled as the cube root; None: chosen from each window's
    #: values (Politis-White)
    block: int | None = None
    bootstrap: int = 2000  #: resamples
    seed: int = 0
    agents: tuple[str, ...] | None = None  #: only these agents or arms
    grounds: tuple[str, ...] | None = None  #: only these grounds
    baseline: str = "random"  #: the arm the learning arms are compared with


def add_window_arguments(p: argparse.ArgumentParser) -> None:
    """The run selection, smoothing and window options the adaptation study and the agents' comparison share."""
    p.add_argument("--agents", type=names, metavar="NAME,...",
                   help="only the runs of these agents, as recorded (puppy info lists them; e.g. random,esmc), "
                        "or arms (e.g. esmc:per-action, one reading); default every agent")
    p.add_argument("--grounds", type=names, metavar="NAME,...", help="only the runs on these grounds; default all")
    p.add_argument("--span", type=int, default=5000, metavar="N",
                   help="smoothing window in epochs (default 5000, the paper's)")
    p.add_argument("--window", type=int, default=5000, metavar="N",
                   help="epochs of the first and last windows compared (default 5000)")
    p.add_argument("--block", type=int, metavar="N",
                   help="block length of the circular block bootstrap for a 5,000-epoch window, epochs; "
                        "scaled as the cube root of shorter or longer windows (default: chosen from each "
                        "window's values, Politis-White)")
    p.add_argument("--bootstrap", type=int, default=2000, metavar="B", help="bootstrap resamples (default 2000)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the bootstrap (default 0)")


def window_options(args: argparse.Namespace) -> WindowOptions:
    at_least(args, 1, "span", "window", "bootstrap")
    if args.block is not None:
        at_least(args, 1, "block")
    return WindowOptions(span=args.span, window=args.window, block=args.block, bootstrap=args.bootstrap,
                         seed=args.seed, agents=None if args.agents is None else tuple(args.agents),
                         grounds=None if args.grounds is None else tuple(args.grounds))


@dataclass
class CurvesResult:
    """A study of values over time: its JSON summary and, per ground and arm, the smoothed curves."""

    summary: dict[str, Any]
    curves: dict[str, dict[str, pd.DataFrame]]


class WindowStudy(Study):
    """A study of values over time over the runs and windows of :class:`WindowOptions`; subclasses name
    the function of ``analyses`` that computes it (``(summary, curves)`` from a dataset)."""

    @abstractmethod
    def study_function(self) -> Callable[..., tuple[dict[str, Any], dict[str, dict[str, pd.DataFrame]]]]:
        """The study's function, imported when the study runs (not with the command line)."""

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        add_window_arguments(p)

    def options(self, args: argparse.Namespace) -> WindowOptions:
        return window_options(args)

    def run(self, dataset: Dataset, options: WindowOptions) -> CurvesResult:
        summary, curves = self.study_function()(dataset, span=options.span, window=options.window,
                                                block=options.block, n_boot=options.bootstrap, seed=options.seed,
                                                baseline=options.baseline, agents=options.agents,
                                                grounds=options.grounds)
        return CurvesResult(summary, curves)


class Adaptation(WindowStudy):
    name = "adaptation"
    help = "value and gait selection of the eSMC agent over time (Fig. 3)"
    files = ("adaptation.json", "fig3.png", "random_valued.png")

    def study_function(self):
        from ..adaptation import adaptation_study

        return adaptation_study

    def write(self, result: CurvesResult, out: Path, *, figures: Path | None = None) -> list[Path]:
        from ..figures import plot_fig3, plot_random_valued
        from ..report import write_json

        figures = figures or out
        write_json(out / "adaptation.json", result.summary)
        plot_fig3(result.summary, result.curves, figures / "fig3.png")
        plot_random_valued(result.summary, result.curves, figures / "random_valued.png")
        return [out / "adaptation.json", figures / "fig3.png", figures / "random_valued.png"]

    def summary(self, result: CurvesResult) -> list[str]:
        lines = []
        span = result.summary["parameters"]["span_epochs"]
        for ground, entry in result.summary["grounds"].items():
            for arm, run_id in entry["runs"].items():
                s = entry[arm]
                if s["span_epochs"] < span:
                    print(f"note: {run_id} has {s['n_epochs']} epochs, fewer than --span {span}: "
                          "smoothed over the whole run", file=sys.stderr)
                share = "" if "last_random_valued_share" not in s else \
                    f"; chosen action random-valued in {100 * s['last_random_valued_share']:.0f}% of the last window"
                lines.append(f"{ground:>10} {arm:>16}: {s['n_epochs']:6d} epochs, value first "
                             f"{s['first_mean_value']:.3f} [{s['first_ci95'][0]:.3f}, {s['first_ci95'][1]:.3f}], "
                             f"last {s['last_mean_value']:.3f} [{s['last_ci95'][0]:.3f}, {s['last_ci95'][1]:.3f}] "
                             f"(windows of {s['window_epochs']}); most selected: "
                             f"{', '.join(s['most_selected_gaits'])}{share}")
            for arm, difference in entry.get("difference", {}).items():
                lines.append(f"{ground:>10}: {arm} minus {difference['baseline']}, last window: "
                             + "; ".join(f"{reading} {_reading_text(difference[key])}" for key, reading in
                                         (("over_seeds", "over seeds"), ("within_run", "within the run"))))
        return lines

    def report(self, result: CurvesResult, figures: Path) -> list[Section]:
        from ..paper_results import load_paper_preferences
        from ..report import image_tag, table_html

        return [Section("Fig. 3: value and gait selection of the eSMC agent",
                        image_tag(figures / "fig3.png", "Fig. 3")
                        + _DIFFERENCE_HTML.format(**result.summary["parameters"])
                        + table_html(_fig3_table(result.summary, load_paper_preferences()))
                        + _READINGS_HTML + image_tag(figures / "random_valued.png", "random-valued decisions"))]


_DIFFERENCE_HTML = (
    "<p>\"Above random\" is the arm's last-window mean value minus its random baseline's (valued by the arm's "
    "reading), read twice: over the seeds, one independent run of each per seed, with a paired t interval "
    "(the claim's reading; it decides with at least {min_seeds} seeds); and within the one run of each, with "
    "a circular block bootstrap whose blocks are chosen from the data (it decides when each last window holds "
    "at least {min_blocks} blocks). A reading that cannot decide says so instead of giving a verdict "
    "(docs/adaptation.md).</p>")

_READINGS_HTML = (
    "<p>Both readings of the paper's action selection (docs/esmc.md): <i>per-context</i>, the longest matching "
    "context decides alone and its untried actions get random values; <i>per-action</i>, each action takes its "
    "value from the longest context that tried it. Both under the postprint's reading of the value's "
    "irregularity, 1 for identical gait periods; the default selection also under the other, "
    "<i>dissimilarity</i>, 0 for identical periods (arms <code>:dissimilarity</code>). The two readings' values "
    "lie on other scales: each arm is compared with the random runs valued by its own reading (the same runs, "
    "valued again: <code>random:dissimilarity</code>). How often the chosen gait had a random value:</p>")


def _interval(ci: list | None) -> str:
    return "" if ci is None or not all(np.isfinite(ci)) else "[{:+.3f}, {:+.3f}]".format(*ci)


def _reading_text(reading: dict) -> str:
    """One reading of the difference (:func:`analyses.adaptation.seeds_difference` or
    ``window_difference``) in words: the mean difference, its interval and its verdict, or why none."""
    from ..adaptation import UNDECIDED

    if reading["mean"] is None:
        return reading.get("reason", "")
    text = f"{reading['mean']:+.3f} {_interval(reading['ci95'])}".rstrip()
    if "n_seeds" in reading:
        text += f" ({reading['n_seeds']} seed{'s' * (reading['n_seeds'] != 1)})"
    return f"{text}: {reading['reason'] if reading['verdict'] == UNDECIDED else reading['verdict']}"


def _reading_cell(reading: dict) -> str:
    """:func:`_reading_text` short enough for a table cell: the reason cut to its first clause."""
    from ..adaptation import UNDECIDED

    interval = "" if reading["mean"] is None else f"{reading['mean']:+.3f} {_interval(reading['ci95'])}".rstrip()
    verdict = reading["reason"].split(":")[0] if reading["verdict"] == UNDECIDED else reading["verdict"]
    return f"{interval}: {verdict}" if interval else verdict


def _fig3_table(summary: dict, preferences: pd.DataFrame) -> pd.DataFrame:
    paper = preferences.set_index("ground")["gaits"].to_dict()
    rows = []
    for ground, entry in summary["grounds"].items():
        differences = entry.get("difference", {})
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
                         "seeds": len(entry.get("seeds", {}).get(arm, {}).get("seeds", [])) or "",
                         "paper prefers": ", ".join(paper.get(ground, [])) if arm in entry["learning"] else "",
                         "last minus random, over seeds": _reading_cell(differences[arm]["over_seeds"])
                         if arm in differences else "",
                         "last minus random, within the run": _reading_cell(differences[arm]["within_run"])
                         if arm in differences else ""})
    return pd.DataFrame(rows)


STUDY = Adaptation()
