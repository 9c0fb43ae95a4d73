"""``puppy collect ...``: the collect package's subcommands (entry point ``puppy.commands``)."""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from puppy_data.errors import PuppyError
from puppy_data.executor import BACKENDS, backend_from
from puppy_models.value import DEFAULT_IRREGULARITY_READING, IRREGULARITY_READINGS

from collect.agents import AGENTS, AgentFlag
from collect.exporters import EXPORTERS
from collect.importers import IMPORTERS

if TYPE_CHECKING:
    from puppy_data.dataset import Dataset


class CollectError(PuppyError):
    """A collection was asked for something the simulator cannot do."""


#: The most common use of ``collect sim``, shown by its --help and ``collect``'s (each import and export
#: format declares its own).
SIM_EXAMPLE = "puppy collect sim --ground all --epochs 1000 --agent esmc --seed 0 --out my-dataset"


def register(subparsers) -> None:
    """Add ``collect``, ``import``, ``export`` and ``render`` to the ``puppy`` command's subparsers."""
    collect = subparsers.add_parser("collect", help="produce runs into a dataset", epilog=f"example: {SIM_EXAMPLE}")
    sources = collect.add_subparsers(title="sources", metavar="SOURCE", required=True)
    _register_sim(sources)
    _register_imports(subparsers)
    _register_exports(subparsers)
    _register_render(subparsers)


def _register_sim(sources) -> None:
    p = sources.add_parser("sim", help="simulate Puppy in MuJoCo, one run per ground or mixed arena",
                           epilog=f"example: {SIM_EXAMPLE}")
    floor = p.add_mutually_exclusive_group(required=True)
    floor.add_argument("--ground", metavar="NAME|all",
                       help="a ground of the catalog, a comma-separated list, or 'all'")
    floor.add_argument("--arena", metavar="NAME|all",
                       help="a mixed arena of patches of grounds (collect/data/arenas.toml: quadrants, "
                            "checkerboard), a comma-separated list, or 'all'")
    p.add_argument("--epochs", required=True, type=int, metavar="N", help="2-s epochs per run")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="collection seed (default 0)")
    p.add_argument("--jobs", type=int, default=1, metavar="J",
                   help="runs simulated in parallel (default 1): local processes, or local Dask workers")
    p.add_argument("--backend", choices=tuple(BACKENDS), default="local",
                   help="where runs go: local processes (default) or a Dask cluster (docs/cluster.md)")
    p.add_argument("--address", metavar="tcp://HOST:PORT",
                   help="a running Dask scheduler (with --backend dask; default: a local cluster of --jobs workers)")
    p.add_argument("--agent", default="random", choices=tuple(AGENTS),
                   help="; ".join(f"{name}: {cls.description}" for name, cls in AGENTS.items())
                        + " (default random)")
    for flag in agent_flags():
        p.add_argument(flag.flag, dest=flag.option, type=flag.type, choices=flag.choices, default=None,
                       metavar=flag.metavar, help=flag.help)
    p.add_argument("--irregularity", choices=IRREGULARITY_READINGS, default=DEFAULT_IRREGULARITY_READING,
                   help="the value's irregularity term (docs/esmc.md): 1 for identical gait periods, as the "
                        "postprint's corrected text says (similarity, the default), or 0 for them (dissimilarity, "
                        "the only reading before the option); every run records it, a learning agent earns it, "
                        "and a run of the other reading is named so in its id")
    p.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                   help="any option of the agent, repeatable (e.g. --agent qlearning --option alpha=0.3); the "
                        "options of each agent: docs/environments.md")
    p.add_argument("--grid", action="append", default=[], metavar="NAME=V1,V2,...",
                   help="one run per value of an option, repeatable: the runs cover every combination, on every "
                        "--ground (a hyper-parameter search, e.g. --grid alpha=0.05,0.1,0.3 --grid epsilon=0.02,0.1)")
    p.add_argument("--gaits", type=Path, metavar="FILE.toml", help="extra gaits merged over the built-in table")
    p.add_argument("--grounds", type=Path, metavar="FILE.toml", help="extra grounds merged over the catalog")
    p.add_argument("--noise", default="", metavar="PREFIX=STD,...",
                   help="Gaussian sensor noise per channel or channel prefix, std in the channel's unit, "
                        "e.g. knee=0.005,foot=0.05,acc=0.1 (rad, N, m/s^2); default none")
    p.add_argument("--out", required=True, type=Path, metavar="DATASET")
    p.add_argument("--resume", action="store_true",
                   help="continue runs an interrupted collection left in the dataset, from their last complete "
                        "epoch (the result equals an uninterrupted run)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_collect_sim)


def _register_imports(subparsers) -> None:
    imports = subparsers.add_parser("import", help="import logs of a real (or another) robot into a dataset",
                                    epilog=f"example: {IMPORTERS['pupy'].example}")
    formats = imports.add_subparsers(title="formats", metavar="FORMAT", required=True)
    for importer in IMPORTERS.values():
        p = formats.add_parser(importer.name, help=importer.help, epilog=f"example: {importer.example}")
        p.add_argument("files", nargs="+", type=Path, metavar=importer.files)
        if importer.needs_map:
            p.add_argument("--map", required=True, type=Path, metavar="MAP.toml",
                           help="which columns/topics hold which channels (see docs/importing.md)")
        p.add_argument("--into", required=True, type=Path, metavar="DATASET")
        p.add_argument("--ground", metavar="NAME", help="the ground, for logs without ground labels")
        p.add_argument("--gait", metavar="NAME", help="the gait of every epoch, for logs without gait labels "
                                                      "(replaces a PuPy log's or a bag's own)")
        p.add_argument("--labels", type=Path, metavar="FILE.csv",
                       help="labels, one row per epoch: gait[,ground,tumble,reset,run]")
        if importer.matches_gaits:
            p.add_argument("--gait-table", type=Path, metavar="FILE.toml",
                           help="match logged gait parameters to this gait table's rows alone, instead of the "
                                "repertoire's and then PuPy's whole table (collect/data/pupy_gait_table.toml)")
        p.add_argument("--source", choices=("real", "sim"), default="real",
                       help="where the log comes from (default real)")
        p.add_argument("--new", metavar="NAME,...", default="",
                       help="ground or gait names of your own that no catalog holds (others are refused as "
                            "likely typos)")
        p.set_defaults(func=cmd_import, format=importer.name)


def _register_exports(subparsers) -> None:
    export = subparsers.add_parser("export", help="write a dataset in another tool's format",
                                   epilog=f"example: {EXPORTERS['foxglove'].example}")
    formats = export.add_subparsers(title="formats", metavar="FORMAT", required=True)
    for exporter in EXPORTERS.values():
        p = formats.add_parser(exporter.name, help=exporter.help, epilog=f"example: {exporter.example}")
        p.add_argument("source", type=Path, metavar="DATASET|FILE.mcap", help="a dataset, or one run's file")
        p.add_argument("--out", required=True, type=exporter.out_type, metavar=exporter.out)
        if exporter.one_run:
            p.add_argument("--run", metavar="RUN_ID", help="which run of the dataset (default: the first)")
        else:
            p.add_argument("--run", action="append", metavar="RUN_ID",
                           help="only these runs (repeatable; default all)")
        for option in exporter.options:
            p.add_argument(option.flag, type=option.type, metavar=option.metavar, help=option.help)
        p.set_defaults(func=cmd_export, format=exporter.name)


def _register_render(subparsers) -> None:
    p = subparsers.add_parser("render", help="render a simulated run as a GIF (or a PNG still) with MuJoCo",
                              epilog="example: puppy render my-dataset --run sim-foil-random-s0-e1000 --out walk.gif")
    p.add_argument("source", type=Path, metavar="DATASET|FILE.mcap")
    p.add_argument("--run", metavar="RUN_ID", help="which run of the dataset (default: the first)")
    p.add_argument("--start", type=float, default=0.0, metavar="S", help="start time in s (default 0)")
    p.add_argument("--seconds", type=float, default=6.0, metavar="T",
                   help="length in s of a GIF (default 6); a PNG is the one frame at --start")
    p.add_argument("--fps", type=float, default=20.0,
                   help="frames per s, at most the 50 Hz sample rate (default 20)")
    p.add_argument("--size", default="480x360", metavar="WxH", help="image size in pixels (default 480x360)")
    p.add_argument("--out", required=True, type=Path, metavar="FILE.gif|FILE.png")
    p.set_defaults(func=cmd_render)


def agent_flags() -> list[AgentFlag]:
    """The flags the registered agents declare, each once, in the order of :data:`AGENTS`."""
    flags: dict[str, AgentFlag] = {}
    for cls in AGENTS.values():
        for flag in cls.flags:
            flags.setdefault(flag.flag, flag)
    return list(flags.values())


def agent_options(args: argparse.Namespace) -> list[dict]:
    """The options of ``--agent`` given on the command line, one mapping per run of each ground (several
    with ``--grid``); CollectError for one the agent does not take."""
    agent = AGENTS[args.agent]
    options = {}
    for flag in agent_flags():
        given = getattr(args, flag.option)
        if given is None:
            continue
        if flag not in agent.flags:
            takers = [a for a, cls in AGENTS.items() if flag in cls.flags]
            raise CollectError(None, f"{flag.flag} applies to --agent {' or '.join(takers)} only")
        try:
            options[flag.option] = given if flag.parse is None else flag.parse(given)
        except ValueError as err:
            raise CollectError(None, f"{flag.flag} {given!r}: {err}") from None
    for text in args.option:
        name, value = _name_value(text, "--option", "NAME=VALUE")
        if name in options:
            raise CollectError(None, f"--option {name}: given twice")
        options[name] = parse_option_value(value)
    grid: dict[str, list] = {}
    for text in args.grid:
        name, values = _name_value(text, "--grid", "NAME=V1,V2,...")
        if name in options or name in grid:
            raise CollectError(None, f"--grid {name}: given twice (or also as an option)")
        grid[name] = [parse_option_value(v) for v in values.split(",")]
    combinations = [dict(zip(grid, values)) for values in itertools.product(*grid.values())]
    try:
        for combination in combinations:
            agent.check_options({**options, **combination})
    except ValueError as err:
        raise CollectError(None, f"--agent {args.agent}: {err}") from None
    return [{**options, **combination} for combination in combinations]


def _name_value(text: str, flag: str, form: str) -> tuple[str, str]:
    name, equals, value = text.partition("=")
    if not equals or not name or not value:
        raise CollectError(None, f"{flag} {text!r}: write {form}")
    return name, value


def cmd_collect_sim(args: argparse.Namespace) -> int:
    from puppy_data.dataset import Dataset

    from collect.collector import SimRunSpec, collect_sim, plan
    from collect.gaits import load_gaits
    from collect.grounds import load_arenas, load_grounds

    load_gaits(args.gaits)
    kind, asked = ("ground", args.ground) if args.arena is None else ("arena", args.arena)
    catalog = load_grounds(args.grounds) if args.arena is None else load_arenas(args.grounds)
    grounds = list(catalog) if asked == "all" else asked.split(",")
    unknown = [g for g in grounds if g not in catalog]
    if unknown:
        raise CollectError(None, f"unknown {kind} {', '.join(unknown)}; the catalog has {', '.join(catalog)}")
    if args.epochs < 1:
        raise CollectError(None, f"--epochs must be at least 1, got {args.epochs}")
    if args.jobs < 1:
        raise CollectError(None, f"--jobs must be at least 1, got {args.jobs}")
    if args.seed < 0:
        raise CollectError(None, f"--seed must be 0 or more, got {args.seed}")
    backend = backend_from(args.backend, workers=args.jobs, address=args.address)
    per_ground = agent_options(args)
    noise = parse_noise(args.noise)
    try:
        specs = [SimRunSpec(g, args.epochs, args.seed, args.agent, options=options, noise=noise,
                            irregularity_reading=args.irregularity,
                            gaits_file=None if args.gaits is None else str(args.gaits.resolve()),
                            grounds_file=None if args.grounds is None else str(args.grounds.resolve()))
                 for g in grounds for options in per_ground]
    except ValueError as err:  # the agent cannot walk a floor asked for
        raise CollectError(None, f"--agent {args.agent}: {err}") from None
    Dataset(args.out, create=True)  # refuse a bad --out before simulating anything
    about = plan(args.out, specs, jobs=args.jobs)
    if about["disk_bytes"] > about["free_bytes"]:
        raise CollectError(args.out, f"collecting {about['epochs']:,} epochs needs about {_size(about['disk_bytes'])}"
                                     f" and {_size(about['free_bytes'])} are free: free some, or collect fewer "
                                     "epochs or grounds")
    for line in plan_lines(args.out, about):
        print(line, file=sys.stderr)
    before = set(Dataset(args.out).run_ids)
    try:
        results = collect_sim(args.out, specs, progress=not args.quiet, backend=backend, resume=args.resume)
    except BaseException as err:
        report = stopped_report(args.out, specs, before)
        # a refusal before anything ran is said by its own one line
        if isinstance(err, KeyboardInterrupt) or (isinstance(err, (PuppyError, OSError)) and report[1:]):
            for line in report:
                print(line, file=sys.stderr)
        raise
    for run_id, added in results:
        print(f"{args.out}: {'added' if added else 'already in the dataset, unchanged:'} run {run_id}")
    summary = Dataset(args.out).summary()
    from puppy_data.cli import format_dataset_info

    print(format_dataset_info(summary))
    return 0


def plan_lines(out, about: dict) -> list[str]:
    """:func:`collect.collector.plan` as a line (none when nothing is to be simulated)."""
    if not about["runs"]:
        return []
    wall = "" if about["wall_s"] is None else f", about {_minutes(about['wall_s'])} here"
    return [f"{out}: collecting {about['runs']} run{'s' * (about['runs'] != 1)}, {about['epochs']:,} epochs "
            f"({about['simulated_h']:.1f} simulated hours{wall}), about {_size(about['disk_bytes'])} of "
            f"{_size(about['free_bytes'])} free"]


def _size(n: float) -> str:
    return f"{n / 1e9:.1f} GB" if n >= 1e9 else f"{n / 1e6:.1f} MB"


def _minutes(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 90 else f"{seconds / 60:.0f} min" if seconds < 5400 \
        else f"{seconds / 3600:.1f} h"


def stopped_report(out, specs, before: set[str] = frozenset()) -> list[str]:
    """After a collection stopped early: which of ``specs``' runs are in the dataset, which can be resumed
    (an interrupted attempt's file, its complete epochs) and the command that continues them; only the
    first line when nothing was added since ``before`` (the run ids the dataset held) nor can be resumed."""
    import shlex

    from puppy_data.dataset import Dataset
    from puppy_data.runfile import open_run_file

    dataset = Dataset(out)
    kept = [s.run_id for s in specs if s.run_id in dataset.run_ids]
    resumable, fresh = [], []
    for spec in specs:
        if spec.run_id in kept:
            continue
        epochs = 0
        for path in dataset.partial_files(spec.run_id):
            try:
                epochs = max(epochs, len(open_run_file(path).run.epoch_starts()))
            except PuppyError:
                continue
        (resumable if epochs else fresh).append(f"{spec.run_id} ({epochs} of {spec.n_epochs} epochs)"
                                                if epochs else spec.run_id)
    again = ["puppy", *sys.argv[1:]] + ([] if "--resume" in sys.argv else ["--resume"])
    lines = [f"{out}: {len(kept)} of {len(specs)} runs are in the dataset" + (f": {', '.join(kept)}" if kept else "")]
    if resumable:
        lines.append(f"{out}: resumable from their last complete epoch: {', '.join(resumable)}")
    if fresh:
        lines.append(f"{out}: not started: {', '.join(fresh)}")
    if not resumable and not set(kept) - set(before):
        return lines[:1]
    if resumable or fresh:
        lines.append(f"{out}: to continue: {shlex.join(again)}")
    return lines


def cmd_import(args: argparse.Namespace) -> int:
    from collect.importers import import_files

    for imported in import_files(args.format, args.files, args.into, ground=args.ground, gait=args.gait,
                                 labels=args.labels, source=args.source, mapping=getattr(args, "map", None),
                                 gait_table=getattr(args, "gait_table", None),
                                 new=[n for n in args.new.split(",") if n]):
        print(f"{imported.path}: {'added' if imported.added else 'already in the dataset, unchanged:'} "
              f"run {imported.run_id}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from puppy_data.dataset import Dataset
    from puppy_data.runfile import read_run

    exporter = EXPORTERS[args.format]
    wanted = [args.run] if isinstance(args.run, str) else args.run
    options = {option.keyword: getattr(args, option.keyword) for option in exporter.options}
    if exporter.check is not None:
        exporter.check(args.out, **options)
    if not args.source.exists():
        raise CollectError(args.source, "no such dataset or run file")
    if not args.source.is_dir():
        runs = [read_run(args.source)]
        other = sorted(set(wanted or ()) - {runs[0].meta.run_id})
        if other:
            raise CollectError(args.source, f"holds run {runs[0].meta.run_id} only, not {', '.join(other)}")
    else:
        dataset = Dataset(args.source)
        if not dataset.run_ids:
            raise CollectError(args.source, "the dataset holds no runs")
        unknown = [r for r in wanted or () if r not in dataset.run_ids]
        if unknown:
            raise CollectError(args.source, f"no run {unknown[0]} in the dataset")
        run_ids = wanted or (dataset.run_ids[:1] if exporter.one_run else dataset.run_ids)
        runs = DatasetRuns(dataset, run_ids)
    try:
        print(exporter.write(runs, args.out, **options))
    except OSError as err:
        raise CollectError(args.out, f"cannot write: {err.strerror or err}") from err
    except PuppyError as err:
        if err.path is not None:
            raise
        raise CollectError(args.source, err.problem) from err  # about the runs: name where they came from
    return 0


class DatasetRuns(Sequence):
    """Runs of a dataset, each read from its raw file when reached: an export of long runs holds one
    run's samples at a time rather than all of them."""

    def __init__(self, dataset: Dataset, run_ids: Sequence[str]):
        self.dataset, self.run_ids = dataset, list(run_ids)

    def __len__(self) -> int:
        return len(self.run_ids)

    def __getitem__(self, index):
        if isinstance(index, slice):
            return DatasetRuns(self.dataset, self.run_ids[index])
        return self.dataset.read_run(self.run_ids[index])


def parse_option_value(text: str) -> Any:
    """An option's value from the command line: a JSON number, true/false, null or list, else the text."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def parse_noise(text: str) -> tuple[tuple[str, float], ...]:
    """``'knee=0.005,acc_z=0.1'`` -> per sensor channel (name, std); a prefix covers its channels."""
    from puppy_data.schema import SENSOR_NAMES

    noise: dict[str, float] = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        prefix, _, value = item.partition("=")
        channels = [n for n in SENSOR_NAMES if n == prefix or n.startswith(prefix + "_")]
        try:
            std = float(value)
        except ValueError:
            std = -1.0
        if not channels or not std >= 0:
            raise CollectError(None, f"--noise {item!r}: expected CHANNEL=STD with STD >= 0 and CHANNEL one of "
                                     f"{', '.join(SENSOR_NAMES)} or a prefix (knee, foot, acc)")
        noise.update({n: std for n in channels})
    return tuple(sorted(noise.items()))


def cmd_render(args: argparse.Namespace) -> int:
    from puppy_data.dataset import Dataset
    from puppy_data.runfile import read_run
    from puppy_data.schema import SAMPLE_RATE_HZ

    from collect.render import RenderError, render_frames, save_frames

    if args.out.suffix.lower() not in (".gif", ".png"):
        raise CollectError(args.out, "write .gif (animation) or .png (still)")
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        raise CollectError(None, f"--size must look like 480x360, got {args.size!r}") from None
    if args.source.is_dir():
        dataset = Dataset(args.source)
        if not dataset.run_ids:
            raise CollectError(args.source, "the dataset holds no runs")
        run = dataset.read_run(args.run or dataset.run_ids[0])
    else:
        run = read_run(args.source)
    if not args.fps > 0:
        raise CollectError(None, f"--fps must be above 0, got {args.fps:g}")
    if args.fps > SAMPLE_RATE_HZ:
        print(f"note: --fps {args.fps:g} is above the run's {SAMPLE_RATE_HZ} samples per s: rendering every sample, "
              f"at {SAMPLE_RATE_HZ} fps", file=sys.stderr)
    try:
        # a still shows one frame: rendering a GIF's worth of them only to keep the first cost a minute
        seconds = 0.0 if args.out.suffix.lower() == ".png" else args.seconds
        frames = render_frames(run, start_s=args.start, seconds=seconds, fps=args.fps, width=width,
                               height=height)
        save_frames(frames, args.out, args.fps)
    except RenderError as err:
        raise CollectError(err.path or args.source, err.problem) from err
    print(f"{args.out}: {len(frames)} frame(s) of run {run.meta.run_id} from {args.start:g} s")
    return 0
