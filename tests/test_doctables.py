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
