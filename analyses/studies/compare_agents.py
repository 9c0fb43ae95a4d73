"""``puppy analyze compare-agents``: every agent of a dataset against the others (beyond the paper)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ..study import Section
from .adaptation import CurvesResult, WindowStudy


class CompareAgents(WindowStudy):
    name = "compare-agents"
    help = ("every agent of the dataset against the others: value over time per ground, last-window means, "
            "time to 90%% (beyond the paper)")
    files = ("compare_agents.json", "compare_agents.png")

    def study_function(self):
        from ..compare_agents import compare_agents

        return compare_agents

    def write(self, result: CurvesResult, out: Path, *, figures: Path | None = None) -> list[Path]:
        from ..figures import plot_agents
        from ..report import write_json

        figures = figures or out
        write_json(out / "compare_agents.json", result.summary)
        plot_agents(result.summary, result.curves, figures / "compare_agents.png")
        return [out / "compare_agents.json", figures / "compare_agents.png"]

    def summary(self, result: CurvesResult) -> list[str]:
        lines = []
        for ground, entry in result.summary["grounds"].items():
            for rank in entry["ranking"]:
                s = entry[rank["arm"]]
                low, high = rank["last_ci95"]
                seeds = entry["seeds"][rank["arm"]]["seeds"]
                over = "" if len(seeds) < 2 else f" (over {len(seeds)} seeds {rank['last_mean_over_seeds']:.3f})"
                lines.append(f"{ground:>10} {rank['arm']:>18}: last-window value {rank['last_mean_value']:.3f} "
                             f"[{low:.3f}, {high:.3f}]{over}, 90% of the way after epoch {s['epochs_to_90']}, "
                             f"most selected {', '.join(s['most_selected_gaits'])}"
                             + (" (above the next)" if rank["above_next"] else ""))
        return lines

    def report(self, result: CurvesResult, figures: Path) -> list[Section]:
        from ..report import image_tag, table_html

        return [Section("Every agent against the others (not in the paper)",
                        "<p>The eSMC agent in each reading, random gaits, and two learning baselines that see what "
                        "the eSMC agent sees and earn its value (tabular Q-learning and a UCB bandit over its "
                        "contexts, their parameters chosen by a small search on one ground and one seed, then "
                        "frozen; docs/environments.md), each as long as the eSMC runs; ranked within each reading "
                        "of the irregularity:</p>" + image_tag(figures / "compare_agents.png", "every agent")
                        + table_html(_ranking_table(result.summary)))]


def _ranking_table(comparison: dict) -> pd.DataFrame:
    rows = []
    for ground, entry in comparison["grounds"].items():
        for rank in entry["ranking"]:
            e = entry[rank["arm"]]
            rows.append({"ground": ground, "agent": rank["arm"], "irregularity": rank.get("irregularity_reading", ""),
                         "last mean over seeds": rank["last_mean_over_seeds"],
                         "last mean value (first seed)": rank["last_mean_value"],
                         "last 95% CI (first seed)": "[{:.3f}, {:.3f}]".format(*rank["last_ci95"]),
                         "minus the next [95%]": "" if rank["to_next"] is None else
                         "{:+.3f} [{:+.3f}, {:+.3f}]".format(rank["to_next"]["mean"], *rank["to_next"]["ci95"]),
                         "above the next": "" if rank["above_next"] is None else
                         ("yes" if rank["above_next"] else "no"),
                         "over seeds": "" if rank["to_next_over_seeds"] is None else
                         rank["to_next_over_seeds"]["verdict"],
                         "epochs to 90%": e["epochs_to_90"] if e["epochs_to_90"] is not None else "",
                         "most selected (last window)": ", ".join(e["most_selected_gaits"])})
    return pd.DataFrame(rows)


STUDY = CompareAgents()
