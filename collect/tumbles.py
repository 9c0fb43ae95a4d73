"""How often each gait tips the robot over on each ground.

Runs the paper's data collection (random gaits, Section 4.1) on every ground
of the catalog and counts, per gait, the epochs run and the tumbles (as the
runner detects them, from acc_z). Run as a module for a table::

    python -m collect.tumbles [EPOCHS_PER_GROUND] [SEED]
"""

from __future__ import annotations

import sys
from typing import Iterable

from puppy_data.schema import EventKind

from collect.agents import RandomAgent
from collect.grounds import load_grounds
from collect.runner import PuppySim, run_epochs


def tumble_table(grounds: Iterable[str] | None = None, *, n_epochs: int = 900, seed: int = 0,
                 agent_seed: int = 0) -> dict[str, dict[str, tuple[int, int]]]:
    """ground -> gait -> (tumbles, epochs run) over a random-gait run of ``n_epochs``.

    Discarded epochs count too (the robot walks them all the same). Two more
    rows: ``"(truth disagrees)"``, epochs where the acc_z test and the trunk's
    up axis disagree, and ``"(wall reflex)"``, epochs the reflex chose; both
    as (count, epochs).
    """
    table: dict[str, dict[str, tuple[int, int]]] = {}
    for ground in grounds if grounds is not None else load_grounds():
        sim = PuppySim(ground, seed=seed)
        counts = {gait: [0, 0] for gait in sim.gaits}
        disagree = reflexes = 0
        for result in run_epochs(sim, RandomAgent(list(sim.gaits), seed=agent_seed), n_epochs):
            counts[result.gait][1] += 1
            counts[result.gait][0] += result.has(EventKind.TUMBLE)
            _, info = sim.tumbled(result)
            disagree += not info["truth_agrees"]
            reflexes += result.has(EventKind.REFLEX)
        table[ground] = {gait: (t, n) for gait, (t, n) in counts.items()}
        table[ground]["(truth disagrees)"] = (disagree, n_epochs)
        table[ground]["(wall reflex)"] = (reflexes, n_epochs)
    return table


def format_table(table: dict[str, dict[str, tuple[int, int]]]) -> str:
    """A plain-text table: one row per gait, one column per ground, 'tumbles/epochs'."""
    grounds = list(table)
    rows = list(dict.fromkeys(g for per in table.values() for g in per))
    width = max(len(r) for r in rows)
    lines = [" " * width + "".join(f"{g:>12}" for g in grounds)]
    for row in rows:
        cells = "".join(f"{'%d/%d' % table[g].get(row, (0, 0)):>12}" for g in grounds)
        lines.append(f"{row:<{width}}{cells}")
    return "\n".join(lines)


if __name__ == "__main__":
    epochs = int(sys.argv[1]) if len(sys.argv) > 1 else 900
    run_seed = int(sys.argv[2]) if len(sys.argv) > 2 else 0
    print(format_table(tumble_table(n_epochs=epochs, seed=run_seed)))
