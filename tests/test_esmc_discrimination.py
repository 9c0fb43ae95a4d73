"""Ground discrimination by the eSMC model's own likelihood (beyond the paper)."""

import math

import numpy as np
import pandas as pd
import pytest

from analyses.esmc_discrimination import esmc_ground_discrimination
from puppy_models.esmc.smoothed import SmoothedEsmc
from puppy_models.esmc import AO, EsmcModel
from puppy_models.features import FEATURE_NAMES


def test_the_smoothed_probabilities_of_all_next_pairs_sum_to_one():
    pairs = [AO(g, b) for g in ("x", "y") for b in range(4)]  # 2 gaits x 2 bits: K = 8
    rng = np.random.default_rng(0)
    model = EsmcModel(max_history=2, n_features=2).fit([pairs[i] for i in rng.integers(0, 5, 300)])
    smoothed = SmoothedEsmc(model, n_pairs=len(pairs), alpha=2.0)
    for history in [(), (pairs[0],), (pairs[1], pairs[0]), (pairs[7], pairs[6]), tuple(pairs[:4])]:
        total = sum(math.exp(smoothed.log_prob(ao, history)) for ao in pairs)
        assert total == pytest.approx(1.0)
    seen, unseen = pairs[0], pairs[7]
    assert smoothed.log_prob(seen, ()) > smoothed.log_prob(unseen, ())
    seq = (pairs[0], pairs[1], pairs[2])
    assert smoothed.log_likelihood(seq) == pytest.approx(sum(smoothed.log_prob(a, seq[:i]) for i, a in enumerate(seq)))


def feature_table(shift, n=1800, seed=0):
    """Two grounds, three gaits; ground b's features are shifted by ``shift`` (in units of their spread)."""
    rng = np.random.default_rng(seed)
    rows = []
    for ground, offset in (("a", 0.0), ("b", shift)):
        gaits = rng.choice(["g1", "g2", "g3"], size=n)
        gait_mean = {"g1": -1.0, "g2": 0.0, "g3": 1.0}
        x = np.array([gait_mean[g] for g in gaits])[:, None] + offset + rng.normal(size=(n, len(FEATURE_NAMES)))
        frame = pd.DataFrame(x, columns=list(FEATURE_NAMES))
        frame.insert(0, "run_id", f"run-{ground}")
        frame.insert(1, "epoch", np.arange(n))
        frame.insert(2, "ground", ground)
        frame.insert(3, "gait", gaits)
        frame.insert(4, "discarded", np.arange(n) % 97 == 5)
        rows.append(frame)
    return pd.concat(rows, ignore_index=True)


def test_distinct_grounds_are_told_apart_better_with_longer_sequences():
    found = esmc_ground_discrimination(feature_table(0.6), lengths=(1, 3, 6), n_splits=5, block_epochs=60)
    acc = found.set_index("n_epochs")["accuracy_mean"]
    assert acc[1] > 0.6 and acc[6] > acc[3] + 0.03 > acc[1] + 0.06
    assert (found["chance"] < 0.55).all() and (found["n_examples"] > 0).all()
    assert list(found["condition"]) == ["ground|esmc-likelihood 1", "ground|esmc-likelihood 3",
                                        "ground|esmc-likelihood 6"]


def test_grounds_that_feel_the_same_stay_at_chance():
    found = esmc_ground_discrimination(feature_table(0.0), lengths=(1, 3), n_splits=5, block_epochs=60)
    assert (abs(found["accuracy_mean"] - 0.5) < 0.08).all()
