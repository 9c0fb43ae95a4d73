"""Every registered study keeps the study contract (analyses.study), on one small simulated dataset.

The dataset has what each study needs: random gaits on two grounds, an eSMC
run beside them, and on a mixed arena random gaits and the paper's and the
ground-aware eSMC agent. A new study runs here by being registered; one with
a required option of its own adds it to :data:`REQUIRED`.
"""

import argparse
import re

import pytest

from analyses.study import AnalysisError, Section, Study, write_result
from analyses.studies import MODULES, STUDIES
from conftest import assert_one_line_error, puppy
from puppy_data.dataset import Dataset
from puppy_data.errors import PuppyError
from test_recognition import STRIPES

#: The command-line options a study requires, given the dataset's folder.
REQUIRED = {"recognize": lambda data: ["--models", str(data)]}
#: Options that fit the small dataset (short runs: short windows).
SMALL = {"classify": ["--folds", "3", "--block-epochs", "5", "--permutations", "5"],
         "adaptation": ["--span", "11", "--window", "10", "--bootstrap", "50"],
         "compare-agents": ["--span", "11", "--window", "10", "--bootstrap", "50"],
         "ground-aware": ["--window", "10", "--last", "10", "--span", "11", "--bootstrap", "50"]}


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    from collect.collector import SimRunSpec, collect_sim
    from puppy_models.features import EPOCH_FEATURES
    from puppy_models.recognition import GroundRecognizer

    root = tmp_path_factory.mktemp("studies")
    grounds = root / "stripes.toml"
    grounds.write_text(STRIPES)
    path = root / "ds"
    one_ground = [SimRunSpec(g, 40, 0, "random") for g in ("foil", "rubber")]
    one_ground.append(SimRunSpec("foil", 40, 0, "esmc", options={"calibration_epochs": 10}))
    collect_sim(path, one_ground, progress=False)
    dataset = Dataset(path)
    random = [r for r in dataset.run_ids if dataset.run_meta(r).agent == "random"]
    recognizer = GroundRecognizer().fit(dataset.epochs(run=random, derived=[EPOCH_FEATURES]))
    recognizer_file = recognizer.save(root / "recognizer.json.gz")
    arena = dict(grounds_file=str(grounds))
    collect_sim(path, [SimRunSpec("stripes", 30, 0, "random", **arena),
                       SimRunSpec("stripes", 30, 0, "esmc", options={"calibration_epochs": 10}, **arena),
                       SimRunSpec("stripes", 30, 0, "esmc-aware", options={"calibration_epochs": 10,
                                                                            "recognizer": str(recognizer_file)},
                                  **arena)], progress=False)
    return path


def _arguments(name, data, out):
    return [str(data), "--out", str(out), *REQUIRED.get(name, lambda _: [])(data), *SMALL.get(name, [])]


def _parsed(study, data, out):
    parser = argparse.ArgumentParser()
    parser.add_argument("dataset")
    parser.add_argument("--out", type=type(out))
    study.add_arguments(parser)
    args = parser.parse_args(_arguments(study.name, data, out))
    args.dataset = type(out)(args.dataset)
    return args


def test_every_study_module_is_registered_once_under_its_own_name():
    assert len(STUDIES) == len(MODULES)
    for name, study in STUDIES.items():
        assert isinstance(study, Study) and study.name == name and study.help and study.files


def test_the_classify_command_offers_the_schemes_the_study_knows():
    from analyses.classification import CV_SCHEMES, PER_KEY_CV

    parser = argparse.ArgumentParser()
    STUDIES["classify"].add_arguments(parser)
    choices = {a.dest: a.choices for a in parser._actions}
    assert choices["cv"] == (*CV_SCHEMES, "both") and choices["per_key_cv"] == PER_KEY_CV


@pytest.mark.parametrize("name", list(STUDIES))
def test_a_study_runs_writes_the_files_it_names_and_reports_on_them(name, data, tmp_path):
    study = STUDIES[name]
    out, figures = tmp_path / "out", tmp_path / "figures"
    options = study.options(_parsed(study, data, out))
    result = study.run(Dataset(data), options)
    written = write_result(study, result, out, figures=figures)
    patterns = [re.compile(re.escape(f).replace(re.escape("<run>"), ".+") + "$") for f in study.files]
    optional = [re.compile(re.escape(f) + "$") for f in study.optional_files]
    assert written and all(p.is_file() and p.stat().st_size > 0 for p in written)
    assert {p.parent for p in written} <= {out, figures}
    assert all(p.parent == figures for p in written if p.suffix == ".png")
    for pattern in patterns:  # each named file is written, and nothing else
        assert any(pattern.match(p.name) for p in written), (pattern.pattern, written)
    assert all(any(pt.match(p.name) for pt in patterns + optional) for p in written)
    on_disk = {p for p in (*out.iterdir(), *figures.iterdir())}
    assert on_disk == set(written)  # the atomic write leaves no partial file behind
    assert all(isinstance(line, str) for line in study.summary(result))
    for section in study.report(result, figures):
        assert isinstance(section, Section) and section.heading and section.html.strip()


@pytest.mark.parametrize("name", list(STUDIES))
def test_a_study_from_the_command_line_writes_into_the_folder_and_names_its_files(name, data, tmp_path):
    result = puppy("analyze", name, *_arguments(name, data, tmp_path / "out"))
    assert result.returncode == 0, result.stderr
    last = result.stdout.strip().splitlines()[-1]
    assert last.startswith(f"{tmp_path / 'out'}: ")
    assert all((tmp_path / "out" / f).is_file() for f in last.split(": ", 1)[1].split(", "))


@pytest.mark.parametrize("name", list(STUDIES))
def test_a_study_refuses_an_out_that_is_a_file_and_a_missing_dataset_in_one_line(name, data, tmp_path):
    taken = tmp_path / "taken"
    taken.write_text("mine")
    assert_one_line_error(puppy("analyze", name, *_arguments(name, data, taken)), taken, "is a file")
    assert taken.read_text() == "mine"
    missing = tmp_path / "nothing"
    args = _arguments(name, data, tmp_path / "out")
    args[0] = str(missing)
    assert_one_line_error(puppy("analyze", name, *args), missing)


def test_a_failed_write_is_one_error_naming_the_folder(data, tmp_path):
    study = STUDIES["value-terms"]
    result = study.run(Dataset(data), study.options(_parsed(study, data, tmp_path)))
    blocked = tmp_path / "blocked"
    blocked.write_text("")
    with pytest.raises(AnalysisError, match="cannot write") as err:
        write_result(study, result, blocked / "out")
    assert isinstance(err.value, PuppyError) and err.value.path == str(blocked / "out")
