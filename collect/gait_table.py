"""How each gait moves on each ground: forward speed, turn rate and tumbles.

Each gait is run on its own, from rest, from a few start poses away from the
walls; the first epoch of each start (the one that starts from rest) is left
out of the speeds. Speeds come from the truth channels, in the trunk's
heading frame at each epoch's start. Run as a module for a Markdown table
(``--out`` also writes it as JSON, the results file of docs/gaits.md's tables)::

    python -m collect.gait_table [--epochs N] [--gaits FILE.toml] [--grounds FILE.toml] [--out FILE.json]

``--gaits`` merges a user's gait table over the built-in one (to measure
candidate rows); only the user's gaits are then measured.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Iterable, NamedTuple

import numpy as np

from puppy_data.schema import EPOCH_DURATION_NS, EventKind
from puppy_data.tempfiles import atomic_write

from collect.agents import FixedAgent
from collect.gaits import load_gaits, read_gait_file
from collect.grounds import load_grounds
from collect.runner import PuppySim, run_epochs

#: Start poses (x m, y m, heading rad, roll rad, pitch rad), away from the walls. Each is tilted
#: a little: on a flat ground the place and the heading change nothing, and without the tilts
#: every start would be the same trajectory.
STARTS = ((0.0, 0.0, 0.0, 0.0, 0.0), (3.0, -2.0, 2.1, 0.02, -0.01), (-4.0, 5.0, -2.2, -0.02, 0.01),
          (1.0, 4.0, 0.7, 0.01, 0.02), (-3.0, -3.0, 2.8, -0.01, -0.02), (5.0, 1.0, -1.0, 0.03, 0.0))


class GaitMotion(NamedTuple):
    """How one gait moved on one ground: means over the measured epochs."""

    forward_m_s: float  #: forward speed, m/s (backwards negative)
    turn_deg_s: float  #: turn rate, deg/s (counter-clockwise, i.e. left, positive)
    tumbles_per_100: float  #: tumbles per 100 epochs run (the first epochs included)
    n_epochs: int  #: epochs run

    @classmethod
    def of(cls, motion: list[tuple[float, float, float]], tumbles: int, run: int) -> "GaitMotion":
        """From the measured epochs' motion (forward m, left m, turn rad each; ``EpochResult.motion``)
        and the tumbles among the ``run`` epochs run."""
        epoch_s = EPOCH_DURATION_NS * 1e-9
        forward, _, turn = np.mean(motion, axis=0) if motion else (np.nan, np.nan, np.nan)
        return cls(float(forward / epoch_s), float(np.degrees(turn) / epoch_s), 100.0 * tumbles / run, run)


def gait_motion(ground: str, gait: str, *, n_epochs: int = 8, gaits_file: str | Path | None = None,
                grounds_file: str | Path | None = None,
                starts: Iterable[tuple[float, float, float, float, float]] = STARTS,
                seed: int = 0) -> GaitMotion:
    """Run ``gait`` for ``n_epochs`` epochs from each start on ``ground`` and measure how it moved.

    Epochs after a tumble (the robot is put upright, two epochs discarded)
    and epochs the wall reflex took over are left out of the speeds.
    """
    sim = PuppySim(ground, seed=seed, gaits=load_gaits(gaits_file), grounds_file=grounds_file)
    motion, tumbles, run = [], 0, 0
    for moved, tumbled in start_motions(sim, gait, n_epochs=n_epochs, starts=starts):
        motion += moved
        tumbles += tumbled
        run += n_epochs
    return GaitMotion.of(motion, tumbles, run)


def start_motions(sim: PuppySim, gait: str, *, n_epochs: int,
                  starts: Iterable[tuple[float, float, float, float, float]] = STARTS):
    """For each start in turn: the motion of its measured epochs (forward m, left m, turn rad each;
    ``EpochResult.motion``) and its tumbles, ``gait`` run for ``n_epochs`` epochs from rest.

    The first epoch of a start, epochs after a tumble and reflex epochs are not measured.
    """
    for x, y, yaw, roll, pitch in starts:
        sim.put_down(x, y, yaw, roll=roll, pitch=pitch)
        moved, tumbles = [], 0
        for result in run_epochs(sim, FixedAgent(gait), n_epochs):
            tumbles += result.has(EventKind.TUMBLE)
            if result.epoch > 0 and not (result.has(EventKind.DISCARDED) or result.has(EventKind.REFLEX)
                                         or result.has(EventKind.TUMBLE)):
                moved.append(result.motion())
        yield moved, tumbles


def gait_motion_table(*, n_epochs: int = 8, gaits_file: str | Path | None = None,
                      grounds_file: str | Path | None = None) -> dict[str, dict[str, GaitMotion]]:
    """gait -> ground -> :class:`GaitMotion`, for every gait (or, with ``gaits_file``, the file's) and ground."""
    gaits = list(read_gait_file(gaits_file) if gaits_file else load_gaits())
    grounds = list(load_grounds(grounds_file))
    return {gait: {ground: gait_motion(ground, gait, n_epochs=n_epochs, gaits_file=gaits_file,
                                       grounds_file=grounds_file) for ground in grounds} for gait in gaits}


def format_markdown(table: dict[str, dict[str, GaitMotion]]) -> str:
    """One row per gait, one column per ground: 'forward m/s, turn deg/s, tumbles per 100 epochs'.

    A cell without an upright epoch to measure reads 'no upright epoch, <tumbles per 100>'.
    """
    grounds = list(next(iter(table.values())))
    lines = ["| gait | " + " | ".join(grounds) + " |", "|---|" + "---|" * len(grounds)]
    for gait, row in table.items():
        # no speed where no epoch was measured (every one tumbled or followed a tumble)
        cells = (f"{m.forward_m_s:+.3f} m/s, {m.turn_deg_s:+.1f} deg/s, {m.tumbles_per_100:.0f}"
                 if np.isfinite(m.forward_m_s) else f"no upright epoch, {m.tumbles_per_100:.0f}"
                 for m in row.values())
        lines.append(f"| {gait} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def describe(engine: str, n_epochs: int, n_starts: int = len(STARTS)) -> str:
    """The sentence above a gait table: how it was measured."""
    return (f"{engine}: fixed gaits from rest, {n_starts} starts x {n_epochs} epochs on each ground; "
            "cells: forward speed, turn rate (left positive), tumbles per 100 epochs.")


def table_record(table: dict[str, dict[str, GaitMotion]], engine: str, n_epochs: int) -> dict:
    """A gait table as JSON (a speed without an upright epoch as null); :func:`record_table` reads it."""
    return {"engine": engine, "epochs": n_epochs, "starts": len(STARTS),
            "table": {gait: {ground: {k: None if isinstance(v, float) and math.isnan(v) else v
                                      for k, v in m._asdict().items()} for ground, m in row.items()}
                      for gait, row in table.items()}}


def record_table(record: dict) -> dict[str, dict[str, GaitMotion]]:
    """The table of a :func:`table_record`."""
    return {gait: {ground: GaitMotion(**{k: math.nan if v is None else v for k, v in m.items()})
                   for ground, m in row.items()} for gait, row in record["table"].items()}


def print_table(table: dict[str, dict[str, GaitMotion]], engine: str, args: argparse.Namespace) -> None:
    """A table as the command prints it, and into ``args.out`` as JSON if given."""
    print(describe(engine, args.epochs) + "\n")
    print(format_markdown(table))
    if args.out:
        with atomic_write(args.out) as f:  # a results file in docs/results: never left half-written
            f.write((json.dumps(table_record(table, engine, args.epochs), indent=1) + "\n").encode())


def table_parser(prog: str, description: str) -> argparse.ArgumentParser:
    """The command line of a gait table (``--epochs``, ``--gaits``, ``--grounds``), for this module and
    ``collect.ode_crosscheck``; :func:`parse_table_args` reads it."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    parser.add_argument("--epochs", type=int, default=8, help="epochs per start pose (default 8)")
    parser.add_argument("--gaits", type=Path, help="measure this file's gaits (merged over the built-in table)")
    parser.add_argument("--grounds", type=Path, help="a ground catalog merged over the built-in one")
    parser.add_argument("--out", type=Path, help="also write the table as JSON into this file")
    return parser


def parse_table_args(parser: argparse.ArgumentParser, argv: list[str] | None) -> argparse.Namespace:
    """The arguments of a :func:`table_parser` command line, checked."""
    args = parser.parse_args(argv)
    if args.epochs < 2:
        parser.error("--epochs must be at least 2 (the first epoch of each start is left out)")
    if args.out and not args.out.parent.is_dir():
        parser.error(f"--out {args.out}: its folder does not exist")
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse_table_args(table_parser("python -m collect.gait_table", __doc__.split("\n\n")[0]), argv)
    table = gait_motion_table(n_epochs=args.epochs, gaits_file=args.gaits, grounds_file=args.grounds)
    print_table(table, "MuJoCo", args)


if __name__ == "__main__":
    main()
