"""The ``puppy`` command.

The data-layer commands live here (ingest, info, validate, bench). Other
packages add theirs through the ``puppy.commands`` entry-point group: each
entry point names a function ``register(subparsers)`` that adds a subparser
and sets ``func`` on it. That way this package never imports the simulator
or the analyses, and a lab can add its own commands the same way.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import sys
import warnings
from importlib.metadata import entry_points
from pathlib import Path

from . import __version__
from .errors import PuppyError, one_line

ENTRY_POINT_GROUP = "puppy.commands"


def _one_line_warnings() -> None:
    """Each distinct warning once, as one line naming no source line: what a user can act on."""
    shown: set[str] = set()

    def show(message, category, filename, lineno, file=None, line=None):
        text = one_line(message)
        if text not in shown:
            shown.add(text)
            print(f"puppy: warning: {text}", file=file or sys.stderr)

    warnings.showwarning = show


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not args.debug:
        _one_line_warnings()
    if not hasattr(args, "func"):
        parser.print_help(sys.stderr)
        return 2
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # so that a closed pipe shows here, not at exit
        return code
    except PuppyError as err:
        if args.debug:
            raise
        print(f"puppy: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("puppy: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (`puppy info DATASET | head -1`): end quietly, as
        # Unix tools do on SIGPIPE. Output still buffered for stdout goes to
        # /dev/null, so that flushing it at exit raises nothing more.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + int(signal.SIGPIPE)
    except Exception as err:  # a bug, not bad input: say so in one line
        if args.debug:
            raise
        print(f"puppy: internal error: {type(err).__name__}: {err} (rerun with --debug for the traceback)",
              file=sys.stderr)
        return 2


class ExampleFormatter(argparse.HelpFormatter):
    """argparse's help, but a text of several lines or an example is shown as written, so that an example
    command stays on one line to copy."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if "\n" in text or text.startswith("example"):
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


class OneLineParser(argparse.ArgumentParser):
    """A parser whose usage errors are one line, naming where the options are listed, and whose examples
    show as written (its subcommands' parsers are of its class too)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", ExampleFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} ({self.prog} --help lists the options)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="puppy",
        description="Sensorimotor research on logged runs of Puppy. Start with:\n"
                    "  puppy reproduce --scale quick --out results/quick   the paper, small: report.html\n"
                    "  puppy info results/quick/dataset                    what a dataset holds\n"
                    "  puppy analyze classify results/quick/dataset --out results/fig2   one study",
        epilog="examples:\n"
               "  puppy collect sim --ground all --epochs 1000 --out my-dataset\n"
               "  puppy import pupy logs/*.h5 --into my-dataset --ground foil\n"
               "  puppy validate my-dataset\n"
               "every command's --help shows its most common use; docs/cli.md lists them all")
    parser.add_argument("--version", action="version", version=f"puppy-smc {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = parser.add_subparsers(title="commands", metavar="COMMAND")

    p = sub.add_parser("ingest", help="add canonical MCAP run files to a dataset",
                       epilog="example: puppy ingest run.mcap --into my-dataset")
    p.add_argument("files", nargs="+", type=Path, metavar="FILE.mcap")
    p.add_argument("--into", required=True, type=Path, metavar="DATASET")
    p.set_defaults(func=cmd_ingest)

    p = sub.add_parser("info", help="summarise a dataset or a run file", epilog="example: puppy info my-dataset")
    p.add_argument("path", type=Path, metavar="DATASET|FILE")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("validate", help="check a dataset or a run file against the data contract",
                       description="Check a dataset: raw files against the manifest's checksums, each table's "
                                   "rows, columns, types and units against the data contract and against the raw "
                                   "file it was made from, and the derived caches. One line per problem, exit 1.",
                       epilog="example: puppy validate my-dataset --deep")
    p.add_argument("path", type=Path, metavar="DATASET|FILE")
    p.add_argument("--deep", action="store_true",
                   help="also make each run's tables again from its raw file and compare them, column by column "
                        "(reads every sample: about as long as the ingest)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("bench", help="measure throughput; print named figures",
                       epilog="example: puppy bench --quick --json")
    p.add_argument("--quick", action="store_true",
                   help="a quarter of each benchmark's work, one repetition per figure instead of three")
    p.add_argument("--share", type=_share, metavar="FRACTION",
                   help="this part (0 to 1) of each benchmark's work, one repetition below 1 (--quick: 0.25)")
    p.add_argument("--only", type=_benchmarks, metavar="NAME[,NAME...]",
                   help="run only these benchmarks, named as the progress lines name them "
                        "(an unknown name is refused with the list)")
    p.add_argument("--json", action="store_true", help="print a JSON object of figures")
    p.add_argument("--out", type=Path, metavar="FILE.json",
                   help="also write the figures with the share, the date, the machine and the package releases "
                        "they were measured on (docs/provenance.md's table is made from docs/results/bench.json)")
    p.set_defaults(func=cmd_bench)

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        ep.load()(sub)
    return parser


def cmd_ingest(args: argparse.Namespace) -> int:
    from .dataset import Dataset
    from .progress import progress_bar

    new = not args.into.exists()
    dataset = Dataset(args.into, create=True)
    failed = 0
    bar = progress_bar(len(args.files), desc="ingest", unit="run", leave=False)
    try:
        for path in args.files:
            stored = set(dataset.run_ids)
            try:
                run_id, added = dataset.ingest(path)
            except PuppyError as err:
                if args.debug:
                    raise
                print(f"puppy: error: {err}", file=sys.stderr)
                failed += 1
            else:
                done = ("restored" if run_id in stored else "added") if added else "already in the dataset, unchanged:"
                print(f"{path}: {done} run {run_id}")
            bar.update()
    finally:
        bar.close()
        if new and not dataset.run_ids:
            shutil.rmtree(dataset.path, ignore_errors=True)  # every file refused: leave no empty dataset behind
    return 1 if failed else 0



def cmd_info(args: argparse.Namespace) -> int:
    from .dataset import Dataset
    from .runfile import open_run_file

    if args.path.is_dir():
        info = Dataset(args.path).summary()
        text = format_dataset_info
    else:
        info = _run_file_info(open_run_file(args.path))
        text = _format_run_info
    print(json.dumps(info, indent=2) if args.json else text(info))
    return 0


def _run_file_info(run_file) -> dict:
    run = run_file.run
    epochs = run.epochs()
    return {
        "path": str(run_file.path),
        "complete": run_file.complete,
        "meta": run.meta.to_dict(),
        "n_samples": run.n_samples,
        "n_epochs": len(epochs),
        "duration_s": run.duration_s,
        "has_truth": run.has_truth,
        "epochs_per_gait": {k: int(v) for k, v in epochs["gait"].value_counts().sort_index().items()},
        "flags": {flag: int(epochs[flag].sum()) for flag in ("tumbled", "reset", "reflex", "discarded")},
    }


def _format_run_info(info: dict) -> str:
    m = info["meta"]
    lines = [
        f"{info['path']}: run {m['run_id']} ({m['source']}, robot {m['robot']}, ground {m['ground']}, "
        f"seed {m['seed']})" + ("" if info["complete"] else "  [TRUNCATED: cut off mid-write]"),
        f"  {info['n_samples']} samples, {info['n_epochs']} epochs, {info['duration_s']:.1f} s"
        + (", with truth channels" if info["has_truth"] else ""),
        "  epochs per gait: " + ", ".join(f"{g} {n}" for g, n in info["epochs_per_gait"].items()),
        "  flagged epochs: " + ", ".join(f"{k} {v}" for k, v in info["flags"].items()),
    ]
    # Provenance and parameters, one line each: a flat table (the versions of the
    # simulation stack, say) inline, deeper ones left to --json.
    for key, value in m["parameters"].items():
        if isinstance(value, dict) and value and all(isinstance(v, (str, int, float, bool)) for v in value.values()):
            shown = ", ".join(f"{k} {v}" for k, v in value.items())
        elif isinstance(value, (dict, list)) and value:
            shown = "{...} (see --json)"
        else:
            shown = repr(value)
        lines.append(f"  {key}: {shown}")
    return "\n".join(lines)


def partial_lines(partials: dict[str, list[dict]]) -> list[str]:
    """What ``Dataset.summary()["partial_files"]`` holds, and what to do with it."""
    if not partials:
        return []
    lines = [f"  {len(partials)} interrupted run{'s' * (len(partials) != 1)}, not in the dataset (their files "
             "are complete up to their last epoch): the same 'puppy collect sim ... --resume' continues them, "
             "or delete the files"]
    for run_id, files in partials.items():
        lines += [f"    {run_id}: {f['path']} ({f['bytes'] / 1e6:.1f} MB)" for f in files]
    return lines


def format_dataset_info(info: dict) -> str:
    lines = [f"{info['path']}: {info['n_runs']} runs, {info['n_epochs']} epochs, {info['n_samples']} samples, "
             f"{info['duration_s'] / 3600:.2f} h"]
    for r in info["runs"]:
        lines.append(f"  {r['run_id']}: {r['source']}, agent {r['agent']}, {r['ground']}, seed {r['seed']}, "
                     f"{r['n_epochs']} epochs, {r['duration_s']:.0f} s")
    lines += partial_lines(info.get("partial_files", {}))
    for run_id, damage in info.get("damaged_raw", {}).items():
        lines.append(f"  damaged: run {run_id}'s raw file is {damage}; puppy validate lists every problem, and "
                     "collecting or ingesting the run again restores it")
    table, tumbles = info["epochs_per_ground_gait"], info["tumbles_per_ground_gait"]
    if table:
        gaits = sorted({g for row in table.values() for g in row})
        width = max(len(g) for g in gaits)
        lines.append("  epochs (tumbles) per ground x gait:")
        lines.append("    " + " " * width + "".join(f"{ground:>16}" for ground in table))
        for gait in gaits:
            cells = (f"{table[g].get(gait, 0)} ({tumbles[g].get(gait, 0)})" for g in table)
            lines.append(f"    {gait:<{width}}" + "".join(f"{c:>16}" for c in cells))
        flagged = info["flagged_epochs_per_ground"]
        lines.append("    " + "flagged".ljust(width) + "".join(
            f"{'%d/%d/%d' % (f['tumbled'], f['reflex'], f['discarded']):>16}" for f in flagged.values()))
        lines.append("    (flagged: tumbled/reflex/discarded epochs)")
    for entry in info.get("software_versions", []):
        where = entry.get("platform")
        lines.append("  simulated under " + ", ".join(f"{k} {v}" for k, v in entry["versions"].items())
                     + (f" on {where.get('machine')}, {where.get('libc')}, CPU features {where.get('cpu_features')}"
                        if where else "")
                     + f" ({entry['n_runs']} run{'s' if entry['n_runs'] != 1 else ''})")
    return "\n".join(lines)


def cmd_validate(args: argparse.Namespace) -> int:
    from .dataset import Dataset
    from .runfile import describe_contents, open_run_file

    if args.path.is_dir():
        from .progress import progress_bar

        dataset = Dataset(args.path)
        # the derived quantities' current definitions, which the models layer above declares
        derivations = [ep.load() for ep in entry_points(group="puppy.derivations")]
        with progress_bar(len(dataset.run_ids), desc="validate", unit="run", enabled=not args.quiet) as bar:
            problems = dataset.problems(deep=args.deep, progress=lambda _: bar.update(1), derivations=derivations)
        for line in partial_lines(dataset.partial_summary()):  # not problems: what to do with them
            print(line[2:])
        for line in dataset.stale_caches(derivations):
            print(f"note: {line}")
        n = len(dataset.run_ids)
        ok = f"{args.path}: ok ({n} run{'s' * (n != 1)}{', tables made again from raw/ and equal' if args.deep else ''})"
    else:
        run_file = open_run_file(args.path)
        problems = [] if run_file.complete else [
            f"truncated: the file was cut off mid-write; {describe_contents(run_file.run)} are readable"]
        problems += run_file.run.problems()
        problems = [f"{args.path}: {p}" for p in problems]
        ok = f"{args.path}: ok ({describe_contents(run_file.run)})"
    for line in problems:
        print(f"puppy: error: {line}", file=sys.stderr)
    if not problems:
        print(ok)
    return 1 if problems else 0


def _share(text: str) -> float:
    try:
        share = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not 0 < share <= 1:
        raise argparse.ArgumentTypeError(f"must be above 0 and at most 1, got {text}")
    return share


def _benchmarks(text: str) -> list[str]:
    from .bench import check_benchmarks  # here: the module imports numpy, which most commands need not

    try:
        return check_benchmarks(text.split(","))
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import QUICK_SHARE, bench_record, format_figures, run_benchmarks
    from .tempfiles import atomic_path

    if args.out is not None and not args.out.parent.is_dir():
        raise PuppyError(args.out, "cannot be written: its folder does not exist")
    share = args.share or (QUICK_SHARE if args.quick else 1.0)
    figures = run_benchmarks(share, say=lambda line: print(line, file=sys.stderr, flush=True), only=args.only)
    if args.out is not None:
        with atomic_path(args.out) as tmp:
            tmp.write_text(json.dumps(bench_record(figures, share), indent=2) + "\n")
    print(json.dumps(figures, indent=2) if args.json else format_figures(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
