"""The layers import only what they may: puppy_data at the bottom, the models (puppy_models) above it,
collect and analyses above both and never each other, reproduce above all; analyses never import MuJoCo; the
data layer and the collector (what its worker processes import) no scikit-learn."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent


def modules(package: str) -> list[str]:
    """Every module of a top-level package, by dotted name."""
    return sorted(".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
                  for p in (ROOT / package).rglob("*.py"))


def imported_by(names: list[str]) -> set[str]:
    """The top-level packages in sys.modules after a fresh interpreter imports ``names``."""
    code = ("import sys\n" + "".join(f"import {n}\n" for n in names)
            + "print('\\n'.join(sorted({m.split('.')[0] for m in sys.modules})))")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    return set(done.stdout.split())


@pytest.mark.parametrize("package, forbidden", [
    ("puppy_data", {"puppy_models", "collect", "analyses", "reproduce", "mujoco", "sklearn"}),
    ("puppy_models", {"collect", "analyses", "reproduce", "mujoco"}),
    ("collect", {"analyses", "reproduce"}),
    ("analyses", {"collect", "reproduce", "mujoco"}),
])
def test_a_package_imports_no_layer_above_it_nor_beside_it(package, forbidden):
    assert imported_by(modules(package)) & forbidden == set()


def test_the_collector_and_its_workers_import_no_scikit_learn():
    # what a worker process imports to simulate a run; scikit-learn belongs to the studies (and to the eSMC
    # agent's calibration, which imports it only when calibration ends)
    found = imported_by(["collect.collector", "collect.runner", "collect.agents"])
    assert "sklearn" not in found and "mujoco" in found
