"""``puppy analyze value-terms``: each gait's mean value per ground, split into the value's terms."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from puppy_data.dataset import Dataset

from ..study import AnalysisError, Section, Study


@dataclass(frozen=True)
class ValueTermsOptions:
    agent: str = "random"  #: the one-ground runs of this agent
    runs: tuple[str, ...] | None = None  #: these runs instead


@dataclass
class ValueTermsResult:
    """One row per reading of the irregularity, ground and gait (:func:`analyses.value_terms.value_terms`)."""

    table: pd.DataFrame


class ValueTerms(Study):
    name = "value-terms"
    help = "each gait's mean value per ground in random-gait runs, split into its terms, under each reading " \
           "of the irregularity"
    files = ("value_terms.csv",)

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        p.add_argument("--agent", default="random", help="the runs' agent (default random)")

    def options(self, args: argparse.Namespace) -> ValueTermsOptions:
        return ValueTermsOptions(agent=args.agent)

    def run(self, dataset: Dataset, options: ValueTermsOptions) -> ValueTermsResult:
        from ..value_terms import value_terms

        try:
            return ValueTermsResult(value_terms(dataset, agent=options.agent, runs=options.runs))
        except ValueError as err:
            raise AnalysisError(dataset.path, str(err).split(": ", 1)[-1]) from err

    def write(self, result: ValueTermsResult, out: Path, *, figures: Path | None = None) -> list[Path]:
        from ..report import write_csv

        write_csv(out / "value_terms.csv", result.table, index=False)
        return [out / "value_terms.csv"]

    def summary(self, result: ValueTermsResult) -> list[str]:
        from puppy_models.value import IRREGULARITY_READINGS

        from ..value_terms import format_markdown

        return [f"\nirregularity read as {reading} (terms as they enter the value):\n\n"
                + format_markdown(result.table, reading) for reading in IRREGULARITY_READINGS]

    def report(self, result: ValueTermsResult, figures: Path) -> list[Section]:
        from ..report import table_html
        from ..value_terms import term_spreads

        return [Section("Which term of the value decides the preferred gaits",
                        "<p>Each gait's mean value in the random-gait runs, by ground, split into the value's terms "
                        "as they enter it (tumbles, irregularity, speed; the offset is -0.1 throughout), under "
                        "each reading of the irregularity (docs/esmc.md). Per ground, the three gaits of highest "
                        "mean value and how far each term spreads over the gaits, i.e. how much it can move a gait "
                        "in the ranking (every gait's terms are in value_terms.csv):</p>"
                        + table_html(term_spreads(result.table)))]


STUDY = ValueTerms()
