"""The docs' tables made from results files, so that a figure is written once, by the command that measured it.

A generated table in a Markdown file sits between two comments naming the
table's kind and its results file (relative to the repository's root)::

    <!-- table closed-loop-seeds docs/results/closed-loop-3-seeds-3000.json -->
    | ground | ... |
    <!-- end table -->

``python -m reproduce.doctables FILE...`` rewrites every such block from its
file; with ``--check`` it rewrites nothing and exits 1, naming the block,
when one differs (``tests/test_doctables.py`` runs the check on the docs).
The kinds are :data:`TABLES`: a function from the loaded results (a JSON
file's object, or a CSV file's rows as a list of dicts) to the table's lines.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"(<!-- table (\S+) (\S+) -->\n)(.*?)(<!-- end table -->)", re.S)


def _signed(x: float) -> str:
    return f"{x:+.3f}"


def _interval(ci: list[float] | None) -> str:
    return "-" if ci is None else f"[{_signed(ci[0])}, {_signed(ci[1])}]"


def closed_loop_seeds(summary: dict[str, Any]) -> list[str]:
    """Per ground and learning arm of an adaptation study's summary (``adaptation.json``): the last
    window's difference from the baseline on each seed, over seeds and within the first seed's run."""
    lines = ["| ground | arm | baseline | differences by seed | over seeds: mean [95%] | verdict "
             "| within run (first seed) [95%] | most selected (first seed, last window) |",
             "|---|---|---|---|---|---|---|---|"]
    for ground, entry in sorted(summary["grounds"].items()):
        for arm, d in entry.get("difference", {}).items():
            over, within = d["over_seeds"], d["within_run"]
            lines.append(
                f"| {ground} | {arm} | {d['baseline']} | {', '.join(map(_signed, over['differences']))} "
                f"| {_signed(over['mean'])} {_interval(over['ci95'])} | {over['verdict']} "
                f"| {_signed(within['mean'])} {_interval(within['ci95'])} "
                f"| {', '.join(entry[arm]['most_selected_gaits'])} |")
    return lines


def agent_ranking(comparison: dict[str, Any]) -> list[str]:
    """``puppy analyze compare-agents``' ``compare_agents.json``: per ground the arms of each reading by
    their last window over the seeds, each with its difference from the next over the seeds and within
    the first seed's runs."""
    lines = ["| ground | arm | last window, by seed | minus the next, over seeds: mean [95%] | verdict "
             "| within run (first seed) [95%] |", "|---|---|---|---|---|---|"]
    for ground, entry in sorted(comparison["grounds"].items()):
        for rank in entry["ranking"]:
            by_seed = ", ".join(f"{v:.3f}" for v in entry["seeds"][rank["arm"]]["last_mean_values"])
            over, within = rank["to_next_over_seeds"], rank["to_next"]
            lines.append(f"| {ground} | {rank['arm']} | {by_seed} | "
                         + ("- | - | - |" if over is None else
                            f"{_signed(over['mean'])} {_interval(over['ci95'])} | {over['verdict']} "
                            f"| {_signed(within['mean'])} {_interval(within['ci95'])} |"))
    return lines


def baseline_search(results: dict[str, Any]) -> list[str]:
    """Per agent of ``scripts/search-baselines``' ``search.json``: its best setting, where it lies on each
    ladder, and every setting tried, best first."""
    lines: list[str] = []
    for agent, r in results.items():
        names = list(r["best"])
        verdict = "the centre beat its neighbours" if r["converged"] else f"still moving after {r['rounds']} rounds"
        where = "; ".join(f"{name} {w}" for name, w in r["ladders"].items())
        best = ", ".join(f"{k} {v:g}" for k, v in r["best"].items())
        lines += [f"**{agent}**: best {best} ({verdict}; {where}; {len(r['settings'])} settings)", "",
                  "| " + " | ".join(names) + " | last window [95%] |", "|" + "---|" * (len(names) + 1)]
        for t in r["settings"]:
            low, high = t["last_ci95"]
            lines.append("| " + " | ".join(f"{t['setting'][n]:g}" for n in names)
                         + f" | {t['last_mean_value']:.3f} [{low:.3f}, {high:.3f}] |")
        lines.append("")
    return lines[:-1]


def _code(name: str) -> str:
    """A condition's name as code in a table cell (its pipe escaped, as GitHub's tables need)."""
    return "`" + name.replace("|", "\\|") + "`"


def _percent(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f}"


def _band(row: dict[str, Any] | None, prefix: str = "block_null_mean") -> str:
    if row is None or row.get(f"{prefix}_low") is None:
        return "-"
    return f"{_percent(row[f'{prefix}_low'])}-{_percent(row[f'{prefix}_high'])}"


def classification(rows: list[dict[str, Any]]) -> list[str]:
    """``puppy analyze classify``'s ``classification.json``: per condition the paper's figure, then the
    mean under each scheme beside its block null's 95% band, and the best key (stratified), in percent."""
    by = {(r["condition"], r["cv"]): r for r in rows}
    lines = ["| condition | paper (sim) | stratified | block null | best key (stratified) | grouped | block null |",
             "|---|---|---|---|---|---|---|"]
    for condition in dict.fromkeys(r["condition"] for r in rows):
        s, g = by.get((condition, "stratified")), by.get((condition, "grouped"))
        first = s or g
        best = "-" if s is None or s["best_group"] in ("", "all") else \
            f"{s['best_group']} {_percent(s['best_accuracy'])} (n={s['best_n_examples']})"
        lines.append(f"| {_code(condition)} | {_percent(first.get('paper_accuracy_mean'))} "
                     f"| {_percent(s and s['accuracy_mean'])} | {_band(s)} | {best} "
                     f"| {_percent(g and g['accuracy_mean'])} | {_band(g)} |")
    return lines


def context_gains(found: dict[str, Any]) -> list[str]:
    """``puppy analyze classify --collections``' ``collections.json``: per reading, the gain of each step of
    action context on each collection and over them (points)."""
    lines = ["| reading | longer minus shorter | by collection | over collections: mean [95%] | verdict |",
             "|---|---|---|---|---|"]
    for g in found["context_gains"]:
        low, high = g["ci_low"], g["ci_high"]
        interval = "" if low is None else f" [{100 * low:+.1f}, {100 * high:+.1f}]"
        lines.append(f"| {g['reading']} | {_code(g['longer'])} minus {_code(g['shorter'])} "
                     f"| {', '.join(f'{100 * d:+.1f}' for d in g['differences'])} "
                     f"| {100 * g['mean']:+.1f}{interval} | {g['verdict']} |")
    return lines


def best_keys(found: dict[str, Any]) -> list[str]:
    """``collections.json``'s best keys: chosen on one collection, read on the others (percent)."""
    lines = ["| condition | chosen on seed | best key | chosen | elsewhere | all keys elsewhere | optimism |",
             "|---|---|---|---|---|---|---|"]
    for b in found["best_keys"]:
        lines.append(f"| {_code(b['condition'])} | {b['chosen_on']} | {b['best_group']} | {_percent(b['accuracy_chosen'])} "
                     f"| {_percent(b['accuracy_elsewhere_mean'])} | {_percent(b['mean_over_keys_elsewhere'])} "
                     f"| {_percent(b['optimism'])} |")
    return lines


def walker(result: dict[str, Any]) -> list[str]:
    """``scripts/train-walker``'s ``walker.json``: the learned policy beside every stored gait played open
    loop, on the same evaluation episodes, fastest first."""
    lines = ["| policy | mean speed (m/s) | tumbled episodes | mean return | mean length (steps) |",
             "|---|---|---|---|---|"]
    rows = [(f"PPO, {result['steps']:,} steps (seed {result['seed']})", result["learned"])]
    rows += sorted(((f"gait `{g}`", r) for g, r in result["gaits"].items()), key=lambda x: -x[1]["speed_m_s"])
    for name, r in rows:
        lines.append(f"| {name} | {_signed(r['speed_m_s'])} | {r['tumbles']} of {r['episodes']} "
                     f"| {r['return']:.1f} | {r['length']:.0f} |")
    return lines


#: What each benchmark figure measures, and the project's target for it where it has one.
BENCH_FIGURES = {
    "bench_run_samples": ("samples of the data layer's run", ""),
    "mcap_write_samples_per_s": ("writing a 7,200-epoch run file (samples/s)", ">= 200,000"),
    "ingest_samples_per_s": ("ingesting it into the dataset's tables (samples/s)", ">= 300,000"),
    "read_samples_per_s": ("reading its samples table back (samples/s)", ""),
    "mcap_bytes_per_sample": ("run file size (bytes per sample)", ""),
    "features_epochs_per_s": ("epoch features of 4 x 7,200 epochs, no cache (epochs/s)", ">= 28,800"),
    "classify_study_s": ("the classification study, both schemes, 4 x 7,200 epochs (s)", "<= 60"),
    "classify_study_epochs": ("epochs the study was timed on", ""),
    "collect_vs_rollout_ratio": ("collection over bare `mujoco.rollout` of the same trajectory", ">= 0.8"),
    "collect_realtime_factor": ("simulated over wall time, one process", ""),
    "collect_bench_epochs": ("epochs of the collection benchmark's run, on foil", ""),
    "collect_speedup_2_workers": ("two equal runs in two workers over one after the other", ">= 1.8"),
    "collect_speedup_epochs_per_run": ("epochs of each of those runs", ""),
    "gym_vs_collect_ratio": ("`GaitSelection.step` over the collector's epoch loop", ">= 0.9"),
    "esmc_step_us": ("one eSMC update and action selection after 30,000 epochs (us)", "<= 50"),
    "esmc_full_gc_us_per_epoch": ("Python's full garbage collections over those epochs (us per epoch)", ""),
    "esmc_contexts": ("contexts the model holds after them", ""),
}


def bench(record: dict[str, Any]) -> list[str]:
    """``puppy bench --out``'s file: each figure with what it measures and its target, and where it was
    measured."""
    m, v = record["machine"], record["versions"]
    lines = [f"Measured {record['measured_utc']} on {m['cpus']} CPUs ({m['machine']}, {m['libc']}, Python "
             f"{m['python']}), share {record['share']:g} of the work, under "
             + ", ".join(f"{name} {release}" for name, release in v.items()) + ".", "",
             "| figure | what | measured | target |", "|---|---|---|---|"]
    for name, value in record["figures"].items():
        what, target = BENCH_FIGURES.get(name, ("", ""))
        shown = f"{value:,.0f}" if abs(value) >= 1000 else f"{value:.3g}"
        lines.append(f"| `{name}` | {what} | {shown} | {target} |")
    return lines


def value_terms(rows: list[dict[str, Any]]) -> list[str]:
    """``puppy analyze value-terms``' ``value_terms.csv``: per ground and gait its mean value's terms and
    the value under both readings of the irregularity with its rank, the default reading's order."""
    by = {(r["reading"], r["ground"], r["gait"]): r for r in rows}
    lines = ["| ground | gait | tumbles | speed | irregularity, postprint | irregularity, dissimilarity "
             "| value, postprint (rank) | value, dissimilarity (rank) |", "|---|---|---|---|---|---|---|---|"]
    default = sorted((r for r in rows if r["reading"] == "similarity"), key=lambda r: (r["ground"], r["rank"]))
    for r in default:
        other = by[("dissimilarity", r["ground"], r["gait"])]
        lines.append(f"| {r['ground']} | {r['gait']} | {_signed(r['tumble_term'])} | {_signed(r['speed_term'])} "
                     f"| {_signed(r['irregularity_term'])} | {_signed(other['irregularity_term'])} "
                     f"| {r['value']:.3f} ({r['rank']}) | {other['value']:.3f} ({other['rank']}) |")
    return lines


def sensor_stats(rows: list[dict[str, Any]]) -> list[str]:
    """``puppy analyze sensor-stats``' ``sensor_stats.csv``: each channel's mean and standard deviation
    beside the lab's Webots runs', and the ratio of the deviations."""
    lines = ["| channel | mean | std | Webots mean | Webots std | std, ours over Webots' |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['channel']} | {r['mean']:#.3g} | {r['std']:#.3g} | {r['webots_mean']:#.3g} "
                     f"| {r['webots_std']:#.3g} | {r['std_ratio']:.2f} |")
    return lines


def gait_diagnostics(found: dict[str, Any]) -> list[str]:
    """``puppy analyze classify``'s ``diagnostics.json``: the gait classifier's accuracy over all grounds,
    within each ground and with mirror pairs merged (percent), then each gait's recall and the gait it
    is most often taken for (the confusion matrix's rows)."""
    lines = ["| | gait accuracy | chance |", "|---|---|---|",
             f"| all grounds (`gait\\|sensors`) | {_percent(found['gait_accuracy'])} | |"]
    for g in found["gait_accuracy_per_ground"]:
        lines.append(f"| within {g['ground']} | {_percent(g['accuracy'])} | {_percent(g['chance'])} |")
    for pair, accuracy in found["gait_accuracy_mirrors_merged"].items():
        lines.append(f"| all grounds, {pair.replace('+', ' + ')} merged | {_percent(accuracy)} | |")
    confusion = found["gait_confusion"]
    lines += ["", "| gait | epochs | recognised | most often taken for |", "|---|---|---|---|"]
    for i, (gait, row) in enumerate(zip(confusion["labels"], confusion["counts"])):
        n, other = max(((n, other) for k, (other, n) in enumerate(zip(confusion["labels"], row)) if k != i),
                       default=(0, None))
        taken = "-" if not n else f"{other} ({_percent(n / sum(row))})"
        lines.append(f"| {gait} | {sum(row)} | {_percent(row[i] / sum(row)) if sum(row) else '-'} | {taken} |")
    return lines


def recognition(found: dict[str, Any]) -> list[str]:
    """``puppy analyze recognize``'s ``recognition.json``: the recogniser beside its baselines on the same
    epochs, over all epochs and within tiles (away from the crossings), in percent."""
    b = found["baselines"]
    rows = [(f"majority chance ({b['majority']['ground']})", b["majority"], ""),
            ("eSMC likelihood alone (the same models, no HMM)", b["esmc_memoryless"], ""),
            ("naive Bayes per gait alone", b["naive_bayes_memoryless"], ""),
            ("naive Bayes per gait through the same HMM", b["naive_bayes_hmm"], ""),
            ("**the recogniser** (eSMC likelihood through the HMM)", found,
             f"{_percent(min(found['per_run'].values()))}-{_percent(max(found['per_run'].values()))}")]
    lines = ["| method | accuracy | within tiles | per run |", "|---|---|---|---|"]
    for name, r, per_run in rows:
        lines.append(f"| {name} | {_percent(r['accuracy'])} | {_percent(r['accuracy_within_tiles'])} | {per_run} |")
    c = found["crossings"]
    lines += ["", f"{found['n_usable']:,} of {found['n_epochs']:,} epochs usable, {len(found['runs'])} runs; "
              f"{c['caught']} of {c['n']} crossings caught, median latency {c['median_latency_epochs']:g} epochs."]
    return lines


def context_controls(record: dict[str, Any]) -> list[str]:
    """``python -m analyses.controls``' record: per control and seed the mean accuracy over keys of a
    gait, a pair and a triple under each reading (percent)."""
    lines = ["| control, seed | epochwise: gait, pair, triple | literal: gait, pair, triple |", "|---|---|---|"]
    for c in record["context"]:
        cells = [", ".join(f"{100 * x:.1f}" for x in c[reading]) if c[reading] else ""
                 for reading in ("epochwise", "literal")]
        lines.append(f"| {c['control']}, {c['seed']} | {cells[0]} | {cells[1]} |")
    return lines


def null_controls(record: dict[str, Any]) -> list[str]:
    """``python -m analyses.controls``' record: on ground-blind AR(1) runs, the single-gait condition's
    accuracy (its range over the seeds, percent), where each null's 95% bands of it lie (lowest low to
    highest high) and how often the null calls it information (p <= 0.05), with the block length."""
    def span(values, fmt="{:.1f}") -> str:
        low, high = min(values), max(values)
        return fmt.format(low) if low == high else f"{fmt.format(low)}-{fmt.format(high)}"

    def row(runs: str, null: str, rows: list[dict], key: str, block: str) -> str:
        hits = sum(r[f"p_{key}"] <= 0.05 for r in rows)
        return (f"| {runs} | {null} | {block} | {span([100 * r['accuracy'] for r in rows])} | "
                f"{min(100 * r[f'band_{key}'][0] for r in rows):.1f}-{max(100 * r[f'band_{key}'][1] for r in rows):.1f}"
                f" | {hits} of {len(rows)} |")

    auto = record["null"]
    lines = ["| runs per ground | null | block (epochs) | accuracy (%) | null's 95% bands (%) | seeds with p <= 0.05 |",
             "|---|---|---|---|---|---|", row("1,200 epochs", "shuffled", auto, "shuffled", ""),
             row("1,200 epochs", "block, `auto`", auto, "block", span([r["block_epochs"] for r in auto], "{}"))]
    lines += [row("600 epochs", "block, fixed", rows, "block", b) for b, rows in record["trial"].items()]
    return lines


def gait_motion(record: dict[str, Any]) -> list[str]:
    """``python -m collect.gait_table --out`` (or ``collect.ode_crosscheck --out``): the table as the
    command prints it, per gait and ground forward speed, turn rate and tumbles per 100 epochs."""
    from collect.gait_table import describe, format_markdown, record_table

    return [describe(record["engine"], record["epochs"], record["starts"]), "",
            *format_markdown(record_table(record)).splitlines()]


#: Table kind -> renderer of the loaded results file.
TABLES: dict[str, Callable[[Any], list[str]]] = {
    "closed-loop-seeds": closed_loop_seeds, "agent-ranking": agent_ranking, "baseline-search": baseline_search,
    "classification": classification, "context-gains": context_gains, "best-keys": best_keys, "walker": walker,
    "bench": bench, "value-terms": value_terms, "sensor-stats": sensor_stats, "diagnostics": gait_diagnostics,
    "recognition": recognition, "gait-motion": gait_motion, "context-controls": context_controls,
    "null-controls": null_controls}


def load(path: Path) -> Any:
    """A results file: a JSON file's object, or a CSV file's rows as dicts of typed values."""
    if path.suffix == ".csv":
        import pandas as pd

        return pd.read_csv(path).to_dict("records")
    return json.loads(path.read_text())


def render(text: str, *, root: Path = ROOT, where: str = "") -> tuple[str, list[str]]:
    """``text`` with every generated block made again from its results file, and the blocks that changed
    (``where``: the file's name, for the messages). ValueError for an unknown kind or a missing file."""
    changed: list[str] = []

    def one(match: re.Match) -> str:
        head, kind, results, body, tail = match.groups()
        if kind not in TABLES:
            raise ValueError(f"{where}: unknown table kind {kind!r} (known: {', '.join(TABLES)})")
        path = root / results
        if not path.is_file():
            raise ValueError(f"{where}: table {kind}: no results file {results}")
        made = "\n".join(TABLES[kind](load(path))) + "\n"
        if made != body:
            changed.append(f"{where}: table {kind} from {results}")
        return head + made + tail

    return BLOCK.sub(one, text), changed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m reproduce.doctables", description=__doc__.split("\n")[0])
    parser.add_argument("files", nargs="+", type=Path, metavar="FILE")
    parser.add_argument("--check", action="store_true", help="change nothing; exit 1 if a table is out of date")
    args = parser.parse_args(argv)
    stale = []
    for path in args.files:
        try:
            text, changed = render(path.read_text(), where=str(path))
        except (OSError, ValueError) as err:
            print(f"doctables: {err}", file=sys.stderr)
            return 2
        stale += changed
        if changed and not args.check:
            path.write_text(text)
    for line in stale:
        print(("out of date: " if args.check else "rewrote: ") + line)
    return 1 if stale and args.check else 0


if __name__ == "__main__":
    sys.exit(main())
