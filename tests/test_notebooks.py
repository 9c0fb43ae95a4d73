"""The notebooks run top to bottom on a small dataset, and are stored without outputs."""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).parent.parent / "notebooks").glob("*.ipynb"))


@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory):
    """Random and eSMC runs of 60 epochs on foil and rubber."""
    from collect.collector import SimRunSpec, collect_sim

    path = tmp_path_factory.mktemp("notebooks") / "ds"
    specs = [SimRunSpec(ground, 60, seed=0, agent=agent, options=options) for ground in ("foil", "rubber")
             for agent, options in (("random", ()), ("esmc", (("calibration_epochs", 15),)))]
    assert all(added for _, added in collect_sim(path, specs, progress=False))
    return path


def test_there_are_the_five_notebooks_and_git_holds_them_without_outputs():
    assert [n.stem for n in NOTEBOOKS] == ["01_collect_and_inspect", "02_terrain_classification",
                                           "03_esmc_and_adaptive_gaits", "04_import_real_logs", "05_gymnasium_agents"]
    for path in NOTEBOOKS:
        for cell in nbformat.read(path, as_version=4).cells:
            if cell.cell_type == "code":
                assert cell.outputs == [] and cell.execution_count is None, path.name


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_the_notebook_runs_top_to_bottom(path, small_dataset, tmp_path):
    book = nbformat.read(path, as_version=4)
    first = next(c for c in book.cells if c.cell_type == "code")
    assert "DATASET" in first.source  # the dataset path is set in the first cell
    first.source = "\n".join(
        f'{line.split("=")[0].strip()} = "{small_dataset}"' if line.split("=")[0].strip().endswith("DATASET")
        else ("SPAN = 21" if line.startswith("SPAN") else line)
        for line in first.source.splitlines())
    # execute() raises at the first cell that fails; beyond that, the notebook must end on a result
    NotebookClient(book, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    code = [c for c in book.cells if c.cell_type == "code"]
    assert any(o.output_type in ("execute_result", "display_data") for o in code[-1].outputs), path.name
