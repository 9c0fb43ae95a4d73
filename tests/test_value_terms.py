"""Each gait's mean value per ground split into its terms, under each reading (analyses.value_terms)."""

import numpy as np
import pytest

from analyses.value_terms import format_markdown, term_spreads, value_terms
from puppy_data.dataset import Dataset

from conftest import puppy
from test_adaptation import adaptation_run


@pytest.fixture
def random_run(tmp_path):
    """A random run whose pace epochs move at 0.2 m/s and walk epochs at 0.05, knees alike in both halves."""
    gaits = ["pace", "walk"] * 50
    dataset = Dataset(tmp_path / "ds", create=True)
    dataset.add_run(adaptation_run("sim-foil-random", "random", [0.2 if g == "pace" else 0.05 for g in gaits], gaits))
    dataset.add_run(adaptation_run("sim-foil-esmc", "esmc", np.full(10, 0.1), ["walk"] * 10, learner={}))
    return dataset


def test_the_terms_add_up_to_the_value_and_each_reading_has_its_irregularity(random_run):
    table = value_terms(random_run)
    assert set(table["reading"]) == {"similarity", "dissimilarity"} and set(table["gait"]) == {"pace", "walk"}
    assert (table["n_epochs"] == 50).all()  # the eSMC run is not a random one
    parts = table[["tumble_term", "irregularity_term", "speed_term", "offset"]].sum(axis=1)
    np.testing.assert_allclose(parts, table["value"], atol=1e-12)
    by = table.set_index(["reading", "gait"])
    # identical halves: irregularity 1 under the postprint's reading, 0 under the other
    assert by.loc[("similarity", "pace"), "irregularity_term"] == pytest.approx(-0.4)
    assert by.loc[("dissimilarity", "pace"), "irregularity_term"] == pytest.approx(0.0, abs=1e-9)
    # speed as a share of 0.25 m/s, weighted 0.1 (the trunk moves for 99 of the 100 samples' spacings)
    assert by.loc[("similarity", "pace"), "speed_term"] == pytest.approx(0.1 * 0.2 / 0.25, rel=0.02)
    assert list(table.loc[table["reading"] == "similarity", "gait"]) == ["pace", "walk"]  # by rank
    assert "| foil | 1 | pace |" in format_markdown(table, "similarity")
    spreads = term_spreads(table).set_index("reading")
    assert spreads.loc["similarity", "best_gaits"] == "pace, walk"
    assert spreads.loc["similarity", "speed_term_spread"] == pytest.approx(0.1 * 0.15 / 0.25, rel=0.02)
    assert spreads.loc["similarity", "irregularity_term_spread"] == pytest.approx(0.0, abs=1e-9)


def test_puppy_analyze_value_terms_prints_both_readings_and_writes_the_table(random_run, tmp_path):
    result = puppy("analyze", "value-terms", random_run.path, "--out", tmp_path / "out")
    assert result.returncode == 0, result.stderr
    assert "similarity" in result.stdout and "dissimilarity" in result.stdout
    assert (tmp_path / "out" / "value_terms.csv").read_text().startswith("reading,ground,gait,n_epochs,value")


def test_a_dataset_without_random_runs_gets_one_clear_line(tmp_path):
    Dataset(tmp_path / "ds", create=True)
    result = puppy("analyze", "value-terms", tmp_path / "ds", "--out", tmp_path / "out")
    assert result.returncode != 0 and "no agent 'random'" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
