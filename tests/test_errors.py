"""Every toolkit error is a PuppyError built as (path, problem), and reaches the command line intact
from any path: raised here, in a worker process, or after a pickle round trip."""

import importlib
import pickle
import pkgutil

import pytest

import analyses
import collect
import puppy_data
import puppy_models
import reproduce
from puppy_data.errors import PuppyError
from puppy_models.esmc import EsmcModel
from puppy_models.esmc.learner import EsmcLearner


PACKAGES = (puppy_data, puppy_models, collect, analyses, reproduce)


def _our_modules() -> list:
    return [importlib.import_module(module.name) for package in PACKAGES
            for module in pkgutil.walk_packages(package.__path__, package.__name__ + ".")]


def _all_error_classes() -> list[type[PuppyError]]:
    _our_modules()
    found, todo = [], [PuppyError]
    while todo:
        cls = todo.pop()
        found.append(cls)
        todo.extend(cls.__subclasses__())
    return sorted(set(found), key=lambda c: f"{c.__module__}.{c.__qualname__}")


ERRORS = _all_error_classes()


def test_every_exception_class_of_the_toolkit_is_a_puppy_error():
    # an error class of another base escapes the one-line convention of the command line; a private one
    # (control flow inside a module, e.g. ending a thread) never reaches a user
    defined = {cls for module in _our_modules() for cls in vars(module).values()
               if isinstance(cls, type) and issubclass(cls, BaseException) and cls.__module__ == module.__name__
               and not cls.__name__.startswith("_")}
    assert defined and [cls.__qualname__ for cls in defined if not issubclass(cls, PuppyError)] == []


def test_the_errors_of_every_subsystem_are_found():
    names = {cls.__name__ for cls in ERRORS}
    assert {"EsmcError", "GaitError", "GroundError", "RenderError", "DatasetError", "ImportLogError"} <= names


@pytest.mark.parametrize("cls", ERRORS, ids=lambda c: c.__name__)
@pytest.mark.parametrize("path", ["/m.json", None])
def test_every_error_pickles_back_to_the_same_message(cls, path):
    err = cls(path, "bits 5 do not fit n_features=2")
    again = pickle.loads(pickle.dumps(err))
    assert type(again) is cls
    assert (again.path, again.problem, str(again)) == (err.path, err.problem, str(err))
    assert str(again) == ("/m.json: " if path else "") + "bits 5 do not fit n_features=2"


def test_no_error_class_has_a_constructor_of_its_own():
    # One convention: SomeError(path, problem), as PuppyError takes it.
    assert [cls for cls in ERRORS if cls.__init__ is not PuppyError.__init__] == []


def test_the_learners_bad_arguments_are_toolkit_errors():
    with pytest.raises(PuppyError, match="names a gait twice"):
        EsmcLearner(["walk", "walk"])
    with pytest.raises(PuppyError, match="calibration_epochs must be >= 1"):
        EsmcLearner(["walk"], calibration_epochs=0)


def test_a_bad_model_file_names_itself_first(tmp_path):
    path = tmp_path / "m.json"
    path.write_text("{}")
    with pytest.raises(PuppyError) as info:
        EsmcModel.load(path)
    assert info.value.path == str(path) and str(info.value).startswith(f"{path}: not an eSMC model file")
