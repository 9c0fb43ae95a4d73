"""``puppy analyze ground-aware``: the ground-aware eSMC agent against the paper's on mixed arenas."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from puppy_data.dataset import Dataset

from ..study import Section, Study, at_least


@dataclass(frozen=True)
class GroundAwareOptions:
    """Windows in epochs, and the bootstrap."""

    window: int = 2500  #: epochs per window of the value over time
    last: int = 5000  #: epochs of the last window
    span: int = 5000  #: smoothing window of the curves
    block: int = 100  #: bootstrap block for 5,000 epochs, scaled as the cube root
    bootstrap: int = 2000
    seed: int = 0


@dataclass
class GroundAwareResult:
    """The study's JSON summary and its tables (:func:`analyses.ground_aware.ground_aware_study`)."""

    summary: dict[str, Any]
    tables: dict


class GroundAware(Study):
    name = "ground-aware"
    help = ("the ground-aware eSMC agent against the paper's on mixed arenas, paired by seed: value over time, "
            "per ground, gaits (beyond the paper)")
    files = ("ground_aware.json", "ground_aware.png")

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        p.add_argument("--window", type=int, default=2500, metavar="N",
                       help="epochs per window of the value over time (default 2500)")
        p.add_argument("--last", type=int, default=5000, metavar="N", help="epochs of the last window (default 5000)")
        p.add_argument("--span", type=int, default=5000, metavar="N",
                       help="smoothing window of the curves (default 5000)")
        p.add_argument("--block", type=int, default=100, metavar="N",
                       help="bootstrap block for 5,000 epochs, scaled as the cube root (default 100)")
        p.add_argument("--bootstrap", type=int, default=2000, metavar="B", help="bootstrap resamples (default 2000)")
        p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the bootstrap (default 0)")

    def options(self, args: argparse.Namespace) -> GroundAwareOptions:
        at_least(args, 1, "window", "last", "span", "block", "bootstrap")
        return GroundAwareOptions(window=args.window, last=args.last, span=args.span, block=args.block,
                                  bootstrap=args.bootstrap, seed=args.seed)

    def run(self, dataset: Dataset, options: GroundAwareOptions) -> GroundAwareResult:
        from ..ground_aware import ground_aware_study

        summary, tables = ground_aware_study(dataset, window=options.window, last=options.last, span=options.span,
                                             block=options.block, n_boot=options.bootstrap, seed=options.seed)
        return GroundAwareResult(summary, tables)

    def write(self, result: GroundAwareResult, out: Path, *, figures: Path | None = None) -> list[Path]:
        from ..figures import plot_ground_aware
        from ..report import write_json

        figures = figures or out
        write_json(out / "ground_aware.json", result.summary)
        plot_ground_aware(result.summary, result.tables, figures / "ground_aware.png")
        return [out / "ground_aware.json", figures / "ground_aware.png"]

    def summary(self, result: GroundAwareResult) -> list[str]:
        lines = []
        for arena, entry in result.summary["arenas"].items():
            last = entry["last"]
            for agent in ("blind", "aware"):
                s = last[agent]
                lines.append(f"{arena:>12} {agent:>5}: last-window value {s['mean']:.3f} "
                             f"[{s['ci95'][0]:.3f}, {s['ci95'][1]:.3f}] over {len(entry['pairs'])} seed(s)")
            for d in last["per_seed"]:
                lines.append(f"{arena:>12} seed {d['seed']}: aware - blind {d['difference']:+.3f} "
                             f"[{d['ci95'][0]:+.3f}, {d['ci95'][1]:+.3f}]")
            rec = entry["recognition"]["belief_right"]
            if rec is not None:
                lines.append(f"{arena:>12}: the aware agent's belief was the ground under it in {100 * rec:.1f}% "
                             "of its epochs")
        return lines

    def report(self, result: GroundAwareResult, figures: Path) -> list[Section]:
        from ..report import image_tag, table_html

        sections = []
        for arena, entry in result.summary["arenas"].items():
            last = entry["last"]
            rows = [{"agent": "eSMC (the paper's)" if a == "blind" else "eSMC, a model per recognised ground",
                     "last-window value": last[a]["mean"], "95% CI": "[{:.3f}, {:.3f}]".format(*last[a]["ci95"])}
                    for a in ("blind", "aware")]
            seeds = pd.DataFrame([{"seed": d["seed"], "aware - blind": d["difference"],
                                   "95% CI": "[{:+.3f}, {:+.3f}]".format(*d["ci95"])} for d in last["per_seed"]])
            by_ground = pd.DataFrame([{"ground under the robot": g, "blind": r["blind"]["mean"],
                                       "aware": r["aware"]["mean"], "aware - blind": r.get("difference"),
                                       "share of epochs (aware)": r["aware"]["share_of_epochs"]}
                                      for g, r in entry["by_ground"].items()])
            sections.append(Section(
                f"The ground-aware eSMC agent on {arena} (beyond the paper)",
                f"<p>The ground-aware eSMC agent keeps one model and value table per ground and acts with the one "
                f"the recogniser believes; the paper's agent keeps one. Both on the arena, {entry['n_epochs']} "
                f"epochs, paired by seed (same terrain, start and learner seed). The aware agent's belief was the "
                f"ground under it in {100 * entry['recognition']['belief_right']:.1f}% of its epochs. Last "
                f"{result.summary['parameters']['last_epochs']} epochs:</p>"
                + table_html(pd.DataFrame(rows), floatfmt="{:.3f}") + table_html(seeds, floatfmt="{:+.3f}")
                + "<p>By the ground under the robot:</p>" + table_html(by_ground, floatfmt="{:.3f}")
                + image_tag(figures / "ground_aware.png", "ground-aware")))
        return sections


STUDY = GroundAware()
