"""The paper's published figures, read from ``analyses/data/paper_results.toml``."""

from __future__ import annotations

import tomllib
from importlib.resources import files

import pandas as pd

PAPER_RESULTS_FILE = "paper_results.toml"


def load_paper_results(robot: str | None = "sim") -> pd.DataFrame:
    """The paper's accuracies as fractions in [0, 1].

    Parameters
    ----------
    robot : {"sim", "real"} or None
        Which robot's figures; None for both.

    Returns
    -------
    DataFrame
        Columns ``robot``, ``condition``, ``accuracy_mean``, ``best_accuracy``
        (NaN where the paper states no figure).
    """
    text = files("analyses").joinpath("data", PAPER_RESULTS_FILE).read_text(encoding="utf-8")
    rows = tomllib.loads(text)["result"]
    table = pd.DataFrame(rows).reindex(columns=["robot", "condition", "accuracy_mean", "best_accuracy"])
    table[["accuracy_mean", "best_accuracy"]] = table[["accuracy_mean", "best_accuracy"]].astype(float) / 100.0
    if robot is not None:
        table = table[table["robot"] == robot].reset_index(drop=True)
    return table


def load_paper_preferences() -> pd.DataFrame:
    """The gaits the paper's adaptive robot preferred per ground (Sec. 4.2): ``ground``, ``gaits``, ``text``."""
    text = files("analyses").joinpath("data", PAPER_RESULTS_FILE).read_text(encoding="utf-8")
    return pd.DataFrame(tomllib.loads(text)["preference"]).reindex(columns=["ground", "gaits", "text"])


__all__ = ["load_paper_preferences", "load_paper_results"]
