"""The classification and adaptation studies on a small fixed dataset equal a committed reference.

A refactoring must leave both studies' numbers as they were. The dataset is
synthetic (``tests/signals.py``), so the reference depends on numpy, pandas
and scikit-learn only, pinned by the lock. After a change of the studies'
results made on purpose, rewrite the reference with
``PUPPY_UPDATE_REFERENCE=1 pytest tests/test_reference_outputs.py`` and say
why in the commit.
"""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from analyses.adaptation import adaptation_study
from analyses.classification import classification_study, gait_diagnostics
from puppy_data.dataset import Dataset
from puppy_models.features import EPOCH_FEATURES
from puppy_models.value import ValueFunction
from signals import make_run
from test_adaptation import adaptation_run

REFERENCE = Path(__file__).parent / "data" / "reference"
UPDATE = os.environ.get("PUPPY_UPDATE_REFERENCE") == "1"
GROUNDS = ("foil", "rubber", "styrofoam")


def _ground_run(ground: str, k: int):
    """A random-gait run whose knees swing wider on each further ground, so the grounds differ."""
    run = make_run(90, run_id=f"sim-{ground}-random", ground=ground, seed=k, tumble_every=11, agent="random")
    for leg in ("fl", "fr", "hl", "hr"):
        run.channels[f"knee_{leg}"] = run.channels[f"knee_{leg}"] * (1 + 0.002 * k)
    return run


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    ds = Dataset(tmp_path_factory.mktemp("reference") / "ds", create=True)
    for k, ground in enumerate(GROUNDS):
        ds.add_run(_ground_run(ground, k))
    n = 300
    gaits = ["pace" if (k * 7919) % n < k else "walk" for k in range(n)]
    ds.add_run(adaptation_run("sim-foil-esmc", "esmc", np.linspace(0.0, 0.25, n), gaits, reflex_at=10, learner={}))
    ds.add_run(adaptation_run("sim-foil-esmc-context", "esmc", np.linspace(0.05, 0.2, n), gaits[::-1],
                              learner={"selection": "per-context"}))
    other = ValueFunction(irregularity_reading="dissimilarity")
    ds.add_run(adaptation_run("sim-foil-random-other", "random", np.full(200, 0.1), ["pace", "walk"] * 100,
                              value_function=other))
    ds.add_run(adaptation_run("sim-foil-random-paced", "random", np.full(220, 0.12), ["walk", "pace"] * 110))
    return ds


def _check(name: str, text: str) -> None:
    """``text`` equals the committed reference ``name`` (rewritten instead under PUPPY_UPDATE_REFERENCE=1)."""
    path = REFERENCE / name
    if UPDATE:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    assert path.is_file(), f"{path} missing: write it with PUPPY_UPDATE_REFERENCE=1"
    assert text == path.read_text(encoding="utf-8"), f"{name} differs from the committed reference"


def _rounded(value):
    """Floats rounded to 12 significant digits, so the last bits of a sum's order do not count."""
    if isinstance(value, float):
        return float(f"{value:.12g}")
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_rounded(v) for v in value]
    return value


def test_the_classification_study_equals_its_reference(dataset):
    feats = dataset.epochs(run=[f"sim-{g}-random" for g in GROUNDS], derived=[EPOCH_FEATURES])
    assert sorted(feats["ground"].unique()) == ["foil", "rubber", "styrofoam"]
    results = classification_study(feats, "both", n_splits=5, seed=0, block_epochs=10, n_permutations=20)
    _check("classification.csv", results.to_csv(index=False, float_format="%.12g"))
    diagnostics = gait_diagnostics(feats, n_splits=5, seed=0)
    record = {"accuracy": diagnostics["accuracy"], "per_ground": diagnostics["per_ground"].to_dict("records"),
              "mirrors_merged": diagnostics["mirrors_merged"],
              "confusion": diagnostics["confusion"].to_numpy().tolist()}
    _check("gait_diagnostics.json", json.dumps(_rounded(record), indent=1, sort_keys=True) + "\n")


def test_the_adaptation_study_equals_its_reference(dataset):
    summary, curves = adaptation_study(dataset, span=51, window=50, block=5, n_boot=300, seed=0,
                                       grounds=["foil"])
    _check("adaptation.json", json.dumps(_rounded(summary), indent=1, sort_keys=True) + "\n")
    tables = {f"{ground}/{arm}": table for ground, by_arm in curves.items() for arm, table in by_arm.items()}
    text = "".join(f"# {name}\n" + table.to_csv(index=False, float_format="%.12g") for name, table in
                   sorted(tables.items()))
    _check("adaptation_curves.csv", text)
