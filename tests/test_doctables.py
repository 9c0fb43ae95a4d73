"""The docs' generated tables agree with their results files (reproduce.doctables)."""

import json
import shutil
from pathlib import Path

import pytest

from reproduce.doctables import ROOT, TABLES, main, render

DOCS = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md")])


def test_every_generated_table_of_the_docs_is_its_results_file():
    stale = [line for path in DOCS for line in render(path.read_text(), where=path.name)[1]]
    assert not stale, "run python -m reproduce.doctables on: " + "; ".join(stale)


def test_every_results_file_is_listed_and_made_into_a_table():
    files = sorted(p.name for p in (ROOT / "docs/results").iterdir() if p.suffix in (".json", ".csv"))
    listed = (ROOT / "docs/results/README.md").read_text()
    used = "".join(path.read_text() for path in DOCS)
    assert [f for f in files if f"`{f}`" not in listed] == []
    assert [f for f in files if f"docs/results/{f} -->" not in used] == []


def test_a_changed_figure_is_found_and_rewritten(tmp_path: Path):
    results = ROOT / "docs/results/closed-loop-3-seeds-3000.json"
    (tmp_path / "docs/results").mkdir(parents=True)
    copy = tmp_path / "docs/results" / results.name
    shutil.copy(results, copy)
    page = tmp_path / "page.md"
    page.write_text(f"before\n<!-- table closed-loop-seeds docs/results/{results.name} -->\n<!-- end table -->\nafter\n")
    text, changed = render(page.read_text(), root=tmp_path)
    assert len(changed) == 1 and "+0." in text and text.startswith("before\n") and text.endswith("after\n")
    assert render(text, root=tmp_path)[1] == []
    summary = json.loads(copy.read_text())
    ground = next(iter(summary["grounds"].values()))
    next(iter(ground["difference"].values()))["over_seeds"]["mean"] = 9.0
    copy.write_text(json.dumps(summary))
    again, changed = render(text, root=tmp_path)
    assert changed and "+9.000" in again


def test_a_block_of_an_unknown_kind_or_file_is_named(tmp_path: Path, capsys):
    page = tmp_path / "page.md"
    page.write_text("<!-- table nonsense docs/x.json -->\n<!-- end table -->\n")
    with pytest.raises(ValueError, match="unknown table kind 'nonsense'"):
        render(page.read_text(), root=tmp_path)
    page.write_text("<!-- table closed-loop-seeds docs/missing.json -->\n<!-- end table -->\n")
    assert main([str(page), "--check"]) == 2
    assert "no results file docs/missing.json" in capsys.readouterr().err


def test_the_search_table_lists_every_setting_best_first():
    results = {"ucb": {"best": {"c": 0.1}, "converged": True, "rounds": 2, "ladders": {"c": "interior"},
                       "settings": [{"setting": {"c": 0.1}, "last_mean_value": -0.1, "last_ci95": [-0.11, -0.09]},
                                    {"setting": {"c": 0.03}, "last_mean_value": -0.2, "last_ci95": [-0.21, -0.19]}]}}
    lines = TABLES["baseline-search"](results)
    assert lines[0] == "**ucb**: best c 0.1 (the centre beat its neighbours; c interior; 2 settings)"
    assert lines[-2:] == ["| 0.1 | -0.100 [-0.110, -0.090] |", "| 0.03 | -0.200 [-0.210, -0.190] |"]


def test_the_tables_of_the_studies_read_their_files_fields():
    terms = [{"reading": reading, "ground": "foil", "gait": gait, "value": v, "rank": rank, "tumble_term": -0.01,
              "speed_term": 0.02, "irregularity_term": i}
             for reading, rows in (("similarity", (("walk", -0.2, 1, -0.1), ("pace", -0.3, 2, -0.2))),
                                   ("dissimilarity", (("walk", -0.4, 2, -0.3), ("pace", -0.1, 1, 0.0))))
             for gait, v, rank, i in rows]
    assert TABLES["value-terms"](terms)[2:] == ["| foil | walk | -0.010 | +0.020 | -0.100 | -0.300 | -0.200 (1) | -0.400 (2) |",
                                                "| foil | pace | -0.010 | +0.020 | -0.200 | +0.000 | -0.300 (2) | -0.100 (1) |"]
    stats = [{"channel": "knee_fl", "mean": 1.0, "std": 0.23, "webots_mean": 0.1, "webots_std": 0.2, "std_ratio": 1.15}]
    assert TABLES["sensor-stats"](stats)[2] == "| knee_fl | 1.00 | 0.230 | 0.100 | 0.200 | 1.15 |"
    diagnostics = {"gait_accuracy": 0.5, "gait_accuracy_per_ground": [{"ground": "foil", "accuracy": 0.75, "chance": 0.5}],
                   "gait_accuracy_mirrors_merged": {"turn_left+turn_right": 0.9},
                   "gait_confusion": {"labels": ["turn_left", "turn_right"], "counts": [[1, 3], [0, 4]]}}
    lines = TABLES["diagnostics"](diagnostics)
    assert "| within foil | 75.0 | 50.0 |" in lines and "| all grounds, turn_left + turn_right merged | 90.0 | |" in lines
    assert lines[-2:] == ["| turn_left | 4 | 25.0 | turn_right (75.0) |", "| turn_right | 4 | 100.0 | - |"]
    scores = {"accuracy": 0.7, "accuracy_within_tiles": 0.72, "per_run": {"a": 0.6, "b": 0.8}, "runs": ["a", "b"],
              "n_usable": 90, "n_epochs": 100, "crossings": {"n": 5, "caught": 4, "median_latency_epochs": 2.0},
              "baselines": {"majority": {"ground": "foil", "accuracy": 0.3, "accuracy_within_tiles": 0.31},
                            **{k: {"accuracy": 0.5, "accuracy_within_tiles": 0.5}
                               for k in ("esmc_memoryless", "naive_bayes_memoryless", "naive_bayes_hmm")}}}
    lines = TABLES["recognition"](scores)
    assert lines[2] == "| majority chance (foil) | 30.0 | 31.0 |  |"
    assert lines[6] == "| **the recogniser** (eSMC likelihood through the HMM) | 70.0 | 72.0 | 60.0-80.0 |"
    assert lines[-1] == "90 of 100 epochs usable, 2 runs; 4 of 5 crossings caught, median latency 2 epochs."


def test_the_control_tables_read_the_controls_record():
    record = {"context": [{"control": "positive", "seed": 0, "epochwise": [0.5, 0.6, 0.7], "literal": [0.5, 0.6, 0.4]},
                          {"control": "negative", "seed": 0, "epochwise": [0.61, 0.61, 0.612], "literal": None}],
              "null": [{"accuracy": 0.35, "p_shuffled": 0.01, "p_block": 0.05, "block_epochs": 90,
                        "band_shuffled": [0.23, 0.27], "band_block": [0.3, 0.36]},
                       {"accuracy": 0.4, "p_shuffled": 0.01, "p_block": 0.3, "block_epochs": 95,
                        "band_shuffled": [0.24, 0.26], "band_block": [0.33, 0.41]}],
              "trial": {"24": [{"accuracy": 0.37, "p_block": 0.01, "block_epochs": 24, "band_block": [0.3, 0.35]}]}}
    assert TABLES["context-controls"](record)[2:] == ["| positive, 0 | 50.0, 60.0, 70.0 | 50.0, 60.0, 40.0 |",
                                                      "| negative, 0 | 61.0, 61.0, 61.2 |  |"]
    assert TABLES["null-controls"](record)[2:] == ["| 1,200 epochs | shuffled |  | 35.0-40.0 | 23.0-27.0 | 2 of 2 |",
                                                   "| 1,200 epochs | block, `auto` | 90-95 | 35.0-40.0 | 30.0-41.0 | 1 of 2 |",
                                                   "| 600 epochs | block, fixed | 24 | 37.0 | 30.0-35.0 | 1 of 1 |"]
