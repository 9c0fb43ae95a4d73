"""Synthetic controls of the classification protocol: features whose ground information is known.

Two questions a real collection cannot answer, because its truth is not
known: does a reading of the sequence conditions find the gain of longer
context where there is one, and none where there is none (the context
controls); and does the label-permutation null call drifting, ground-blind
features information (the null controls). docs/classification.md shows
this module's record; ``tests/test_classification.py`` asserts on the same
functions.

``python -m analyses.controls --out docs/results/controls.json`` measures
them all.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from puppy_models.features import FEATURE_NAMES

from .classification import CONDITIONS, EPOCHWISE, classification_study, evaluate_condition, sequence_examples
from .report import write_json

CONTROL_GAITS = tuple(f"gait{i}" for i in range(9))
CONTROL_GROUNDS = ("foil", "cardboard", "rubber", "styrofoam")
#: Epochs of the negative control's shared-noise blocks, and of the time blocks its sequences stay in.
NEGATIVE_BLOCK_EPOCHS = 60
_BY_NAME = {c.name: c for c in CONDITIONS}
_SINGLE, _PAIR, _TRIPLE = "ground|sensors+gait", "ground|sensors+gait2", "ground|sensors+gait3"


def _feature_frame(values: np.ndarray, gaits: np.ndarray, ground: str) -> pd.DataFrame:
    """One run's feature table, as ``Dataset.epochs(derived=[EPOCH_FEATURES])`` gives it."""
    part = pd.DataFrame(values, columns=list(FEATURE_NAMES))
    part.insert(0, "run_id", f"run-{ground}")
    part.insert(1, "epoch", np.arange(len(values)))
    part.insert(2, "gait", gaits)
    part.insert(3, "ground", ground)
    part.insert(4, "discarded", False)
    return part


def control_features(kind: str, seed: int, *, n_epochs: int = 7200, effect: float = 0.35,
                     block: int = NEGATIVE_BLOCK_EPOCHS) -> pd.DataFrame:
    """The paper's design (4 grounds x 7,200 epochs, 9 random gaits; about 800, 89 and 9.9 examples per
    ground of a gait, pair and triple) with the gait shown plainly (means 3 noise SDs apart) and the ground
    by effects of SD ``effect`` noise SDs per feature.

    ``positive``: the ground's effect depends on the epoch's gait and every epoch has independent noise, so
    each epoch adds independent ground information given its own gait. ``negative``: the ground's effect is
    the same under every gait and the noise is shared by the ``block`` epochs of a time block, so that a
    sequence within one block holds no more ground information than its first epoch."""
    if kind not in ("positive", "negative"):
        raise ValueError(f"control kind {kind!r}: positive or negative")
    rng = np.random.default_rng([seed, 37])
    d = len(FEATURE_NAMES)
    gait_mean = rng.normal(0, 3, (len(CONTROL_GAITS), d))
    effects = rng.normal(0, effect, (len(CONTROL_GROUNDS), len(CONTROL_GAITS) if kind == "positive" else 1, d))
    parts = []
    for k, ground in enumerate(CONTROL_GROUNDS):
        g = rng.integers(0, len(CONTROL_GAITS), n_epochs)
        noise = (rng.standard_normal((n_epochs, d)) if kind == "positive" else
                 rng.standard_normal((n_epochs // block + 1, d))[np.arange(n_epochs) // block])
        parts.append(_feature_frame(gait_mean[g] + effects[k, g if kind == "positive" else 0] + noise,
                                    np.array(CONTROL_GAITS)[g], ground))
    return pd.concat(parts, ignore_index=True)


def ar1_features(seed: int, *, n_epochs: int = 1200, phi: float = 0.9) -> pd.DataFrame:
    """Ground-blind features: AR(1) noise (``phi`` per epoch; tau = (1 + phi) / (1 - phi) epochs, 19 by
    default) of one run per ground, three gaits shown plainly."""
    rng = np.random.default_rng([seed, 2])
    gaits = np.array(["crawl", "pace", "walk"])
    parts = []
    for ground in CONTROL_GROUNDS:
        e = np.empty((n_epochs, len(FEATURE_NAMES)))
        e[0] = rng.standard_normal(len(FEATURE_NAMES))
        for t in range(1, n_epochs):
            e[t] = phi * e[t - 1] + np.sqrt(1 - phi ** 2) * rng.standard_normal(len(FEATURE_NAMES))
        g = rng.integers(0, 3, n_epochs)
        parts.append(_feature_frame(e + 3.0 * g[:, None], gaits[g], ground))
    return pd.concat(parts, ignore_index=True)


def epochwise_readings(feats: pd.DataFrame, seed: int, *, block_epochs: int | None = None) -> list[float]:
    """The epochwise mean accuracy over keys (0..1) of single gaits, pairs and triples (5 stratified folds:
    with some 25,000 examples, 10 would change little but the time); ``block_epochs``: sequences kept
    within time blocks of this many epochs."""
    found = []
    for n, name in ((1, _SINGLE), (2, _PAIR), (3, _TRIPLE)):
        examples = sequence_examples(feats, n, block_epochs=block_epochs)
        found.append(evaluate_condition(examples, _BY_NAME[name + EPOCHWISE], scheme="stratified",
                                        groups=np.arange(len(examples)), n_splits=5, seed=seed)["accuracy_mean"])
    return found


def literal_reading(feats: pd.DataFrame, n: int, seed: int, n_keys: int) -> float:
    """The literal per-key mean accuracy (0..1) of sequences of ``n`` epochs, over a random ``n_keys`` of
    the keys.

    Each key is fitted and folded on its own (10 folds, or its smallest per-ground count), so the mean
    over a random subset estimates the mean over all keys at a fraction of the time."""
    examples = sequence_examples(feats, n)
    keys = np.unique(examples["key"])
    some = examples[examples["key"].isin(np.random.default_rng(seed).choice(keys, n_keys, replace=False))]
    some = some.reset_index(drop=True)
    return evaluate_condition(some, _BY_NAME[(_SINGLE, _PAIR, _TRIPLE)[n - 1]], scheme="stratified",
                              groups=np.arange(len(some)), n_splits=10, seed=seed)["accuracy_mean"]


#: Keys the literal reading is read on: all 9 gaits, a random 20 of 81 pairs and 60 of 729 triples.
LITERAL_KEYS = (9, 20, 60)


def block_null(seed: int, *, n_epochs: int, null_block_epochs: int | str, n_permutations: int = 100) -> dict:
    """The single-gait condition on :func:`ar1_features`: its accuracy (0..1), each null's 95% band of
    the mean accuracy and p-value (``shuffled``, ``block``), and the block length used, epochs."""
    row = classification_study(ar1_features(seed, n_epochs=n_epochs), "stratified", conditions=[_SINGLE],
                               n_splits=5, n_permutations=n_permutations, seed=seed, esmc_lengths=(),
                               null_block_epochs=null_block_epochs).iloc[0]
    return {"accuracy": float(row["accuracy_mean"]), "block_epochs": int(row["null_block_epochs"]),
            "p_shuffled": float(row["p_mean"]), "p_block": float(row["block_p_mean"]),
            "band_shuffled": [float(row["null_mean_low"]), float(row["null_mean_high"])],
            "band_block": [float(row["block_null_mean_low"]), float(row["block_null_mean_high"])]}


def controls_record(*, seeds: int = 3, literal_seeds: int = 2, null_seeds: int = 10,
                    trial_blocks: tuple[int, ...] = (24, 48, 96)) -> dict[str, Any]:
    """Every control, as docs/classification.md shows it.

    ``context``: per control and seed the epochwise (and, for the first
    ``literal_seeds`` positive seeds, the literal) accuracy of a gait, a pair
    and a triple. ``null``: per seed of 1,200-epoch AR(1) runs the shuffled
    and the automatic block null; ``trial``: per fixed block length the block
    null on 600-epoch runs."""
    if min(seeds, null_seeds) < 1:
        raise ValueError(f"seeds={seeds}, null_seeds={null_seeds}: each control needs at least one seed")
    context = []
    for kind in ("positive", "negative"):
        for seed in range(seeds):
            feats = control_features(kind, seed)
            entry = {"control": kind, "seed": seed, "epochwise": epochwise_readings(
                feats, seed, block_epochs=NEGATIVE_BLOCK_EPOCHS if kind == "negative" else None), "literal": None}
            if kind == "positive" and seed < literal_seeds:
                entry["literal"] = [literal_reading(feats, n, seed, k) for n, k in zip((1, 2, 3), LITERAL_KEYS)]
            context.append(entry)
    return {"context": context,
            "null": [block_null(s, n_epochs=1200, null_block_epochs="auto") for s in range(null_seeds)],
            "trial": {str(b): [block_null(s, n_epochs=600, null_block_epochs=b) for s in range(null_seeds)]
                      for b in trial_blocks}}


__all__ = ["CONTROL_GAITS", "CONTROL_GROUNDS", "LITERAL_KEYS", "NEGATIVE_BLOCK_EPOCHS", "ar1_features", "block_null",
           "control_features", "controls_record", "epochwise_readings", "literal_reading"]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m analyses.controls", description=__doc__.split("\n")[0],
                                     epilog="example: python -m analyses.controls --out docs/results/controls.json")
    parser.add_argument("--out", type=Path, required=True, metavar="FILE", help="write the record as JSON into this file")
    args = parser.parse_args(argv)
    if not args.out.parent.is_dir():
        parser.error(f"--out {args.out}: its folder does not exist")
    write_json(args.out, controls_record())
    print(f"{args.out}: written")


if __name__ == "__main__":
    main()
