import multiprocessing
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from puppy_data.dataset import LOCK_FILE
from puppy_data.runfile import write_run
from signals import make_run


@pytest.fixture
def run_file(tmp_path):
    """A complete canonical run file of 4 epochs with truth channels and a tumble."""
    return write_run(make_run(4, tumble_every=2), tmp_path / "run.mcap")


def recognizer_epochs(grounds=("foil", "rubber"), n_epochs: int = 12):
    """Epochs with features of synthetic runs on ``grounds`` (one run each, another seed per ground)."""
    import pandas as pd

    from puppy_models.features import epoch_features

    tables = []
    for k, ground in enumerate(grounds):
        run = make_run(n_epochs, run_id=f"{ground}-run", ground=ground, seed=k)
        feats = epoch_features(run.samples())
        tables.append(run.epochs().assign(ground=ground).merge(feats, on=["run_id", "epoch"]))
    return pd.concat(tables, ignore_index=True)


@pytest.fixture(scope="session")
def recognizer_file(tmp_path_factory):
    """A ground recognizer fitted on synthetic runs on foil and rubber, saved as a file."""
    from puppy_models.recognition import GroundRecognizer

    return GroundRecognizer().fit(recognizer_epochs()).save(tmp_path_factory.mktemp("rec") / "recognizer.json.gz")


def stored_files(root: Path) -> dict:
    """Every file of a dataset but its lock and staging area (``.tmp/``), with its mtime and bytes:
    equal before and after means nothing stored was touched."""
    return {p.relative_to(root): (p.stat().st_mtime_ns, p.read_bytes()) for p in root.rglob("*")
            if p.is_file() and ".tmp" not in p.parts and p.name != LOCK_FILE}


#: What the ``puppy`` processes of the tests start with imported: the command line and what its commands
#: import first. Importing them took about a second of each command's run.
PRELOADED = ("puppy_data.cli", "collect.cli", "analyses.cli", "reproduce.cli", "collect.collector",
             "analyses.classification")


_CONTEXT = None


def _forkserver():
    """A multiprocessing context whose processes fork from one server holding :data:`PRELOADED`."""
    global _CONTEXT
    if _CONTEXT is None:
        _CONTEXT = multiprocessing.get_context("forkserver")
        _CONTEXT.set_forkserver_preload(list(PRELOADED))
    return _CONTEXT


def _run_puppy(args: list[str], cwd: str, env: dict, out: str, err: str) -> None:
    """A ``puppy`` process's body: the test's working folder and environment, output into files."""
    for fd, path in ((1, out), (2, err)):  # the descriptors, so that the command's own children write there too
        opened = os.open(path, os.O_WRONLY)
        os.dup2(opened, fd)
        os.close(opened)
    os.chdir(cwd)
    os.environ.clear()
    os.environ.update(env)
    sys.argv = ["puppy", *args]
    from puppy_data.cli import main

    try:
        code = main(args)
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
    sys.exit(code)


def puppy(*args, cwd=None) -> subprocess.CompletedProcess:
    """Run the ``puppy`` command in a process of its own, as a user would, capturing its output.

    The process forks from a server that has imported the command line already (:data:`PRELOADED`),
    instead of starting Python: the same command in the same state, a second sooner."""
    args = [str(a) for a in args]
    with tempfile.TemporaryDirectory(prefix="puppy-cli-") as tmp:
        out, err = os.path.join(tmp, "out"), os.path.join(tmp, "err")
        for path in (out, err):
            open(path, "w").close()
        process = _forkserver().Process(target=_run_puppy,
                                        args=(args, str(cwd or os.getcwd()), dict(os.environ), out, err))
        process.start()
        process.join(300)
        if process.exitcode is None:
            process.kill()
            process.join()
            raise subprocess.TimeoutExpired(["puppy", *args], 300)
        with open(out) as o, open(err) as e:
            return subprocess.CompletedProcess(["puppy", *args], process.exitcode, o.read(), e.read())


def assert_one_line_error(result: subprocess.CompletedProcess, path: Path, *words: str) -> None:
    """The command failed with one line naming the file and the problem, and no traceback."""
    assert result.returncode != 0, result.stdout
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.stderr
    assert str(path) in lines[0], lines[0]
    for word in words:
        assert word in lines[0], lines[0]


#: The slowest test files, slowest first (measured with --durations): pytest-xdist's loadfile hands the
#: files out in collection order (once told not to reorder them by their number of tests, below), so that
#: these starting first, the workers end about together.
SLOWEST_FIRST = ("test_reproduce.py", "test_classification.py", "test_bench.py", "test_notebooks.py",
                 "test_sim_runs.py", "test_crash.py", "test_studies.py", "test_executor.py", "test_sim_gaits.py")


def pytest_configure(config):
    if hasattr(config.option, "loadscopereorder"):  # pytest-xdist would put the files with most tests first
        config.option.loadscopereorder = False


def pytest_collection_modifyitems(items):
    rank = {name: i for i, name in enumerate(SLOWEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: the others keep their order
