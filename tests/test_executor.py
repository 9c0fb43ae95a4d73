"""Scale-out: the same seeds give the same datasets and study results on any backend and worker count."""

import pandas as pd
import pytest

from analyses.classification import classification_study
from collect.collector import SimRunSpec, collect_sim
from puppy_data.dataset import Dataset
from puppy_data.errors import DatasetError
from puppy_data.executor import DaskCluster, ExecutorError, LocalProcesses, backend_from
from puppy_models.features import EPOCH_FEATURES
from signals import make_run

SPECS = [SimRunSpec(g, 8, seed=5) for g in ("foil", "rubber", "styrofoam")]


def samples(path):
    ds = Dataset(path)
    return {r: ds.samples(run=r).drop(columns="run_id").reset_index(drop=True) for r in ds.run_ids}


@pytest.fixture(scope="module")
def sequential(tmp_path_factory):
    path = tmp_path_factory.mktemp("seq") / "ds"
    collect_sim(path, SPECS, jobs=1, progress=False)
    return samples(path)


@pytest.mark.parametrize("backend, jobs", [("local", 2), ("dask", 1), ("dask", 2)])
def test_collection_gives_the_same_samples_on_every_backend_and_worker_count(sequential, tmp_path, backend, jobs):
    path = tmp_path / "ds"
    results = collect_sim(path, SPECS, progress=False, backend=backend_from(backend, workers=jobs))
    assert [r for r, _ in results] == [s.run_id for s in SPECS]
    got = samples(path)
    assert got.keys() == sequential.keys()
    for run_id in got:
        pd.testing.assert_frame_equal(got[run_id], sequential[run_id])


def test_the_classification_study_gives_the_same_results_on_dask_as_locally(tmp_path):
    dataset = Dataset(tmp_path / "ds", create=True)
    for i, ground in enumerate(("foil", "rubber")):
        dataset.add_run(make_run(40, run_id=f"r-{ground}", ground=ground, seed=i))
    feats = dataset.epochs(derived=[EPOCH_FEATURES])
    options = dict(n_splits=3, esmc_lengths=(), n_permutations=20)  # the null's shuffles spread over the workers too
    plain = classification_study(feats, "stratified", **options)
    with backend_from("dask", workers=2).joblib() as n_jobs:
        spread = classification_study(feats, "stratified", **options, n_jobs=n_jobs)
    pd.testing.assert_frame_equal(plain, spread)


def test_a_dataset_can_be_named_by_a_file_uri_and_other_schemes_are_refused(tmp_path):
    Dataset(tmp_path / "ds", create=True).add_run(make_run(2))
    assert Dataset((tmp_path / "ds").as_uri()).run_ids == ["test-run"]
    with pytest.raises(DatasetError, match="mount the bucket"):
        Dataset("s3://some-bucket/ds")


def test_the_backend_is_chosen_once_from_the_command_lines_choices():
    assert backend_from() == LocalProcesses(workers=1)
    assert backend_from("local", workers=3) == LocalProcesses(workers=3)
    assert backend_from("dask", workers=2, address="tcp://h:8786") == DaskCluster(workers=2, address="tcp://h:8786")
    assert LocalProcesses(workers=1).runs_inline(5) and LocalProcesses(workers=2).runs_inline(1)
    assert not LocalProcesses(workers=2).runs_inline(2) and not DaskCluster(workers=1).runs_inline(1)
    for name, kwargs, message in (("ray", {}, "unknown backend 'ray'; choose from local, dask"),
                                  ("local", {"workers": 0}, "workers must be at least 1, got 0"),
                                  ("local", {"address": "tcp://h:1"}, "use it with --backend dask")):
        with pytest.raises(ExecutorError, match=message):
            backend_from(name, **kwargs)
    with pytest.raises(ExecutorError, match="initializer is only supported by the local backend"):
        with DaskCluster().executor(initializer=print):
            pass
    with LocalProcesses(workers=2).joblib() as n_jobs:
        assert n_jobs == 2
    with pytest.raises(ValueError, match="give the workers in the backend"):
        collect_sim("unused", SPECS, jobs=2, backend=LocalProcesses(workers=2))


def test_an_unreachable_scheduler_is_one_error(monkeypatch):
    monkeypatch.setattr("puppy_data.executor.CONNECT_TIMEOUT", "1s")  # the refusal, sooner
    with pytest.raises(ExecutorError, match="cannot reach the Dask scheduler"):
        with backend_from("dask", address="tcp://127.0.0.1:9").executor():
            pass


def _fail_in_worker(path):
    raise DatasetError(path, "the problem")


def test_an_error_raised_in_a_worker_reaches_the_caller_as_itself(tmp_path):
    with LocalProcesses(workers=1).executor() as pool:
        with pytest.raises(DatasetError) as caught:
            pool.submit(_fail_in_worker, tmp_path).result()
    assert caught.value.path == str(tmp_path) and caught.value.problem == "the problem"
