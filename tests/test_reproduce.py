"""``puppy reproduce``: collect, run both studies, one self-contained report page."""

import json
import platform
import re

import mujoco
import numpy
import pytest

from collect.collector import _platform
from conftest import puppy
from puppy_data import __version__ as puppy_version
from puppy_data.dataset import Dataset

TINY = """
[tiny]
random_epochs = 40
esmc_epochs = 20
calibration_epochs = 10
seed = 0
jobs = 1  # collection in workers is tested in test_collect.py; beside the tests' own, they would only contend
folds = 3
block_epochs = 10
span_epochs = 11
window_epochs = 10
arena_random_epochs = 20
arena_esmc_epochs = 20
arena_seeds = 1
"""


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    root = tmp_path_factory.mktemp("reproduce")
    scales = root / "scales.toml"
    scales.write_text(TINY)
    result = puppy("reproduce", "--scale", "tiny", "--scales", scales, "--out", root / "out", "--quiet")
    assert result.returncode == 0, result.stderr
    return root, scales, result


def test_the_report_is_one_self_contained_page_with_both_figures_and_the_papers_numbers(reproduced):
    root, _, result = reproduced
    page = (root / "out" / "report.html").read_text()
    for heading in ("Fig. 2", "Fig. 3", "Confusion matrices", "Feature distributions", "Trajectories",
                    "Parameters and seeds", "Software", "Wall times", "Dataset",
                    "Diagnostics (not in the paper): the gait classes", "bound_left+bound_right",
                    "sensor statistics beside the lab&#x27;s Webots simulations", "webots_std",
                    "Gait (sequence) conditions against chance", "null best 95% (%)", "per-context", "per-action",
                    "Every agent against the others", "qlearning", "ucb",
                    "Beyond the paper: recognising the ground while walking a mixed arena (checkerboard)",
                    "true (rows), recognised (columns)", "a model per recognised ground"):
        assert heading in page
    sources = re.findall(r'<img src="([^"]*)"', page)
    assert len(sources) == 10 and all(s.startswith("data:image/png;base64,") for s in sources)
    assert "81.6" in page and "43.1" in page  # the paper's simulator accuracies beside ours
    assert "mujoco" in page and "calibration_epochs" in page
    # the versions the runs were simulated with and where, as the runs record them: one set for all 27 runs
    recorded = page[page.index("The runs were simulated with"):]
    row = re.search(r"<tbody>\s*<tr>(.*?)</tr>\s*</tbody>", recorded, re.S).group(1)
    assert re.findall(r"<td>([^<]*)</td>", row) == [mujoco.__version__, numpy.__version__, puppy_version,
                                                    platform.python_version(),
                                                    *(v for _, v in sorted(_platform().items())), "27"]
    assert "report.html" in result.stdout
    for name in ("classification.csv", "adaptation.json", "compare_agents.json", "recognition.json",
                 "ground_aware.json", "recognizer.json.gz"):
        assert (root / "out" / name).stat().st_size > 0
    # both readings of the action selection beside random, on every ground (the mixed arena has its own
    # section), and the default selection under the other reading of the irregularity beside random valued so
    summary = json.loads((root / "out" / "adaptation.json").read_text())
    assert set(summary["grounds"]) == {"foil", "styrofoam", "cardboard", "rubber"}
    other = "esmc:per-context:dissimilarity"
    for entry in summary["grounds"].values():
        assert list(entry["runs"]) == ["esmc:per-context", "esmc:per-action", other, "random", "random:dissimilarity"]
        assert set(entry["above_random"]) == {"esmc:per-context", "esmc:per-action", other}
        assert entry["baselines"][other] == "random:dissimilarity" and entry["revalued"] == {
            "random:dissimilarity": "random"}
        assert 0 <= entry[other]["last_random_valued_share"] <= 1
        assert 0 <= entry["esmc:per-context"]["last_random_valued_share"] <= 1
    assert "esmc:per-context:dissimilarity" in page and "random:dissimilarity (valued again)" in page
    # one seed and 20-epoch windows: neither reading of "above random" can decide, and the report says
    # what would, not "not above"
    for entry in summary["grounds"].values():
        assert set(entry["verdict"].values()) == {"undecided"}
        assert {d["within_run"]["verdict"] for d in entry["difference"].values()} == {"undecided"}
    assert "too few runs to decide: <code>--seeds 3</code> does" in page
    assert "too few epochs to decide; <code>--scale paper</code> does" in page
    assert "not above" not in page
    assert "runs too short and too few to test the paper's claims" in page  # what this scale can show
    # every agent, the baselines included, ranked on every ground
    comparison = json.loads((root / "out" / "compare_agents.json").read_text())
    for entry in comparison["grounds"].values():
        assert {r["arm"] for r in entry["ranking"]} == {"esmc:per-context", "esmc:per-action", "random",
                                                         "qlearning", "ucb", other, "random:dissimilarity"}


def test_a_second_run_reuses_what_it_collected_and_more_seeds_add_collections_and_their_spread(reproduced,
                                                                                                tmp_path):
    import shutil

    import pandas as pd

    root, scales, _ = reproduced
    out = tmp_path / "out"
    shutil.copytree(root / "out", out)
    dataset = Dataset(out / "dataset")
    before = {r: dataset.raw_path(r).stat().st_mtime_ns for r in dataset.run_ids}
    # 4 grounds x (random, eSMC per-context, eSMC per-action, eSMC per-context under the dissimilarity,
    # qlearning, ucb), and on the mixed arena random, eSMC and the ground-aware eSMC agent
    assert len(before) == 27
    result = puppy("reproduce", "--scale", "tiny", "--scales", scales, "--out", out, "--quiet", "--seeds", "2")
    assert result.returncode == 0, result.stderr
    dataset.reload()
    assert {r: dataset.raw_path(r).stat().st_mtime_ns for r in before} == before  # reused, not collected again
    added = dataset.runs().set_index("run_id").drop(index=list(before))
    # the next seed's random runs, closed loops (three readings) and baselines on every ground
    grounds = ("cardboard", "foil", "rubber", "styrofoam")
    assert sorted(zip(added["agent"], added["seed"], added["ground"])) == sorted(
        [(agent, 1, g) for g in grounds for agent in ("random", "esmc", "esmc", "esmc", "qlearning", "ucb")])
    summary = json.loads((out / "adaptation.json").read_text())
    for entry in summary["grounds"].values():
        assert {a: s["seeds"] for a, s in entry["seeds"].items()} == dict.fromkeys(entry["runs"], [0, 1])
        assert {d["over_seeds"]["n_seeds"] for d in entry["difference"].values()} == {2}
        assert set(entry["verdict"].values()) == {"undecided"}  # two seeds do not decide
    per_collection = pd.read_csv(out / "classification_seeds.csv")
    assert sorted(per_collection["collection_seed"].unique()) == [0, 1]
    first = per_collection[per_collection["collection_seed"] == 0].set_index("condition")["accuracy_mean"]
    fig2 = pd.read_csv(out / "classification.csv")
    fig2 = fig2[fig2["cv"] == "stratified"].set_index("condition")["accuracy_mean"]
    pd.testing.assert_series_equal(first, fig2.loc[first.index])  # Fig. 2 is still seed 0's collection
    pd.testing.assert_frame_equal(pd.read_csv(out / "classification.csv"), pd.read_csv(root / "out" / "classification.csv"))
    page = (out / "report.html").read_text()
    assert "Spread over collections (not in the paper)" in page and "accuracy_sd (%)" in page
    best = pd.read_csv(out / "best_keys_elsewhere.csv")  # each collection's best keys, read on the other
    assert set(best["chosen_on"]) == {0, 1} and "optimism" in page
    assert set(pd.read_csv(out / "context_gains.csv")["verdict"]) == {"undecided"}  # two collections


def test_an_unknown_scale_gets_one_clear_line(tmp_path):
    result = puppy("reproduce", "--scale", "huge", "--out", tmp_path / "out")
    assert result.returncode != 0 and len(result.stderr.strip().splitlines()) == 1
    assert "unknown scale 'huge'" in result.stderr and "quick" in result.stderr


#: The screenshot's height, CSS px: taller than the whole report, so that no figure falls below it.
SCREEN_HEIGHT = 32000
#: Device pixels per CSS pixel: half, a quarter of the pixels to paint, enough to tell ink from paper.
SCALE = 0.5


def screenshot(page, png):
    """A headless Chromium screenshot of ``page`` (Debian's chromium, installed by scripts/setup test)."""
    import shutil
    import subprocess

    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    assert browser, "chromium is not installed: run scripts/setup test"
    subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                    f"--window-size=1200,{SCREEN_HEIGHT}", f"--force-device-scale-factor={SCALE}",
                    f"--screenshot={png}", page.as_uri()],
                   check=True, capture_output=True, timeout=120)
    from PIL import Image

    return Image.open(png).convert("L")


def test_the_report_renders_its_images_and_tables_in_a_real_browser(reproduced, tmp_path):
    import numpy as np

    root, _, _ = reproduced
    page = root / "out" / "report.html"
    text = page.read_text()
    bare = tmp_path / "bare.html"  # the same page with every image dropped
    bare.write_text(re.sub(r'<img src="data:[^"]*" alt="[^"]*">', "", text))
    full = np.asarray(screenshot(page, tmp_path / "full.png"))
    empty = np.asarray(screenshot(bare, tmp_path / "bare.png"))
    assert np.flatnonzero((full < 200).any(axis=1)).max() < SCALE * SCREEN_HEIGHT - 100  # the whole page was captured
    ink_full, ink_empty = (full < 200).mean(), (empty < 200).mean()
    # the figures paint a large share of the page: with them it holds far more ink than the tables and
    # text alone; with every image broken (an icon each) about as much
    assert ink_full > 1.5 * ink_empty > 0


def test_below_the_paper_scale_a_reading_of_short_runs_is_no_verdict_in_red():
    from reproduce.sections import _verdict

    reading = {"verdict": "not above", "mean": -0.01, "ci95": [-0.05, 0.03]}
    assert 'class="fail"' in _verdict(reading, "paper")
    quick = _verdict(reading, "quick")
    assert 'class="note"' in quick and "--scale paper</code> tests the claim" in quick
    assert 'class="pass"' in _verdict({**reading, "verdict": "above"}, "quick")
