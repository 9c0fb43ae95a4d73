"""The repertoire's adaptation rule (collect/data/gaits.toml), as a command anyone can rerun.

A row of PuPy's table is adapted only where it falls (more than 10 tumbles
per 100 epochs on a flat ground) or does not move as named on both
engines, MuJoCo and the ODE cross-check (docs/gaits.md); this command
finds the adapted row in MuJoCo. The rule,
stated before any search and kept: scale the front and the hind
amplitudes (1, 0.9 ... 0.5; 1, 0.9, 0.8, 0.7), shift the front and the
hind offsets (0, -0.1, +0.1; 0, +0.15, +0.3 rad), and take, of the
candidates in order of total change (the sum of 1 - scale and |shift|),
the first that on each flat ground, from the gait table's six starts x 8
epochs from rest, tumbles in at most 10 epochs of 100 and moves as named
overall and from all but at most one start, by ``tests/test_sim_gaits.py``'s
thresholds (forward more than 5 mm per epoch and more than it drifts
sideways; a turn more than 2 degrees per epoch the named way)::

    python -m collect.adapt_gait walk_1Hz forward+ [--gaits collect/data/pupy_gaits.toml]

prints the first candidate that passes as a row of gaits.toml, and on
stderr why each smaller candidate failed.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path
from typing import Callable

import numpy as np

from collect.gait_table import STARTS, start_motions
from collect.gaits import GAITS_FILE, Gait, load_gaits, read_gait_file
from collect.runner import PuppySim

FLAT_GROUNDS = ("foil", "cardboard", "rubber")
FRONT_SCALES = (1.0, 0.9, 0.8, 0.7, 0.6, 0.5)
HIND_SCALES = (1.0, 0.9, 0.8, 0.7)
FRONT_SHIFTS_RAD = (0.0, -0.1, 0.1)
HIND_SHIFTS_RAD = (0.0, 0.15, 0.3)
MAX_TUMBLES_PER_100 = 10.0
MIN_FORWARD_M = 0.005  # per epoch
MIN_TURN_RAD = np.radians(2.0)  # per epoch
#: what a name promises: (which motion, sign)
MOTIONS = {"forward+": ("forward", 1), "forward-": ("forward", -1), "turn+": ("turn", 1), "turn-": ("turn", -1)}


def candidates(gait: Gait) -> list[tuple[float, Gait]]:
    """Every candidate of the rule for ``gait``, with its total change, smallest change first (stable)."""
    out = []
    for fs, hs, fd, hd in itertools.product(FRONT_SCALES, HIND_SCALES, FRONT_SHIFTS_RAD, HIND_SHIFTS_RAD):
        change = (1 - fs) + (1 - hs) + abs(fd) + abs(hd)
        a = tuple(round(x * s, 6) for x, s in zip(gait.A, (fs, fs, hs, hs)))
        b = tuple(round(x + d, 6) for x, d in zip(gait.B, (fd, fd, hd, hd)))
        out.append((round(change, 6), gait._replace(A=a, B=b)))
    return sorted(out, key=lambda c: c[0])


def why_not(gait: Gait, motion: str, ground: str, n_epochs: int = 8) -> str:
    """Why ``gait`` fails the rule on ``ground`` ('' when it passes): tumbles, or not the named motion."""
    kind, sign = MOTIONS[motion]
    sim = PuppySim(ground, seed=0, gaits={**load_gaits(), gait.name: gait})  # the reflexes need the repertoire
    tumbles, per_start = 0, []
    for moved, tumbled in start_motions(sim, gait.name, n_epochs=n_epochs):
        tumbles += tumbled
        per_start.append(np.array(moved).reshape(-1, 3))
        if 100.0 * tumbles / (n_epochs * len(STARTS)) > MAX_TUMBLES_PER_100:
            return f"{tumbles} tumbles in the first {n_epochs * len(per_start)} epochs"

    def named(m: np.ndarray) -> bool:
        if not len(m):
            return False
        if kind == "turn":
            return sign * m[:, 2].mean() > MIN_TURN_RAD
        forward = sign * m[:, 0].mean()
        return forward > MIN_FORWARD_M and forward > abs(m[:, 1].mean())

    if not named(np.vstack(per_start)):
        return "does not move as named overall"
    failed = sum(not named(m) for m in per_start)
    return f"does not move as named from {failed} starts" if failed > 1 else ""


def adapt(gait: Gait, motion: str, *, n_epochs: int = 8,
          progress: Callable[[str], None] = print) -> tuple[float, Gait] | None:
    """The rule's first passing candidate for ``gait`` (its change, the row), or None when none passes;
    ``progress`` is told why each candidate before it failed."""
    for change, candidate in candidates(gait):
        for ground in FLAT_GROUNDS:
            reason = why_not(candidate, motion, ground, n_epochs)
            if reason:
                progress(f"change {change:.2f} A={candidate.A} B={candidate.B}: {ground}: {reason}")
                break
        else:
            return change, candidate
    return None


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m collect.adapt_gait", description=__doc__.split("\n\n")[0])
    parser.add_argument("row", help="the row to adapt")
    parser.add_argument("motion", choices=sorted(MOTIONS), help="what its name promises")
    parser.add_argument("--gaits", type=Path, default=GAITS_FILE.parent / "pupy_gaits.toml",
                        help="the table the row is read from (default: PuPy's as stored)")
    args = parser.parse_args(argv)
    table = read_gait_file(args.gaits)
    if args.row not in table:
        parser.error(f"{args.gaits}: no row {args.row!r}")
    found = adapt(table[args.row], args.motion, progress=lambda line: print(line, file=sys.stderr))
    if found is None:
        raise SystemExit(f"{args.gaits}: no candidate of the rule passes for {args.row}")
    change, gait = found
    print(f"# change {change:.2f}\n[gaits.{gait.name}]\nf = {gait.f}\nA = {list(gait.A)}\nB = {list(gait.B)}\n"
          f"phi = {list(gait.phi)}")


if __name__ == "__main__":
    main()
