"""``puppy export minari``: runs as an offline-RL dataset that Minari loads back, each episode its run as
the Gymnasium environment steps it, so that what is learned offline acts in the environment."""

import dataclasses
import errno
import importlib.util
import subprocess
import sys
from types import SimpleNamespace

import minari
import numpy as np
import pytest

from collect.collector import SimRunSpec, collect_run
from collect.envs import GAIT_SELECTION_ID
from collect.exporters.minari import MinariExportError, export_minari
from conftest import assert_one_line_error, stored_files
from puppy_data import __version__
from puppy_data.cli import main
from puppy_data.dataset import Dataset
from puppy_data.run import Run
from puppy_data.schema import EPOCH_SAMPLES, SAMPLE_PERIOD_NS, EventKind
from puppy_models.features import EPOCH_FEATURES, FEATURE_NAMES
from puppy_models.value import EPOCH_VALUES, ValueFunction
from signals import GAITS, make_run

FLAGS = ("tumbled", "reset", "reflex", "discarded")


def export(capsys, *args) -> SimpleNamespace:
    """``puppy export minari ARGS`` run in this process: its exit code and what it printed."""
    code = main(["export", "minari", *map(str, args)])
    out, err = capsys.readouterr()
    return SimpleNamespace(returncode=code, stdout=out, stderr=err)


def synthetic_dataset(path, *runs: Run) -> Dataset:
    dataset = Dataset(path, create=True)
    for run in runs or (make_run(7, run_id="tumbling", tumble_every=3), make_run(4, run_id="steady", seed=1)):
        dataset.add_run(run)
    return dataset


def cut_short(run: Run, samples: int) -> Run:
    """The run without its last ``samples`` samples, as an imported log whose last epoch is cut short."""
    end = run.t_ns[-samples]
    return Run(run.meta, run.t_ns[:-samples], {n: c[:-samples] for n, c in run.channels.items()},
               [e for e in run.events if e.t_ns < end])


def assert_episode_is_the_run(episode, dataset: Dataset, run_id: str) -> None:
    """The episode holds what the toolkit computes for the run's complete epochs, the way the
    environment defines a step: from the dataset's cached features and values, the epochs table's
    flags and the run's REFLEX events (the gait the agent chose where the reflex took over)."""
    epochs = dataset.epochs(run=run_id, derived=[EPOCH_FEATURES, EPOCH_VALUES]).sort_values("epoch")
    epochs = epochs[epochs["n_samples"] == EPOCH_SAMPLES]
    n = len(epochs)
    run = dataset.read_run(run_id)
    gaits = list(run.meta.gaits)  # in the run file's order, the gait table's (the manifest sorts them by name)
    overridden = {e.epoch: e.info["agent_gait"] for e in run.events if e.kind is EventKind.REFLEX}
    chosen = [overridden.get(k, g) for k, g in zip(epochs["epoch"], epochs["gait"])]
    assert len(episode) == n and len(episode.observations["gait"]) == n + 1
    np.testing.assert_array_equal(episode.observations["features"][0], np.zeros(len(FEATURE_NAMES)))
    np.testing.assert_array_equal(episode.observations["features"][1:], epochs[list(FEATURE_NAMES)].to_numpy())
    assert episode.observations["gait"].tolist() == [0] + [gaits.index(g) for g in epochs["gait"]]
    assert episode.actions.tolist() == [gaits.index(g) for g in chosen]
    np.testing.assert_array_equal(episode.rewards, epochs["value"].to_numpy())
    assert episode.terminations.tolist() == [False] * n
    assert episode.truncations.tolist() == [False] * (n - 1) + [True]
    assert episode.infos["epoch"].tolist() == [-1] + epochs["epoch"].tolist()
    for flag in FLAGS:
        assert episode.infos[flag].tolist() == [False] + epochs[flag].tolist(), flag


def assert_the_environment_replays(env, episode, seed: int) -> None:
    """Stepping ``env`` from ``reset(seed=seed)`` with the episode's actions gives its observations,
    rewards, terminations and flags, exactly."""
    observation, _ = env.reset(seed=seed)
    for t, action in enumerate(episode.actions):
        np.testing.assert_array_equal(observation["features"], episode.observations["features"][t])
        assert observation["gait"] == episode.observations["gait"][t]
        observation, reward, terminated, _, info = env.step(action)
        assert reward == episode.rewards[t] and terminated == episode.terminations[t]
        assert [info[flag] for flag in FLAGS] == [episode.infos[flag][t + 1] for flag in FLAGS]
    np.testing.assert_array_equal(observation["features"], episode.observations["features"][-1])
    assert observation["gait"] == episode.observations["gait"][-1]


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """Short random-gait runs in a 1.6-m arena, where the wall reflex soon takes over: two on foil, one on
    rubber."""
    folder = tmp_path_factory.mktemp("minari-sim")
    grounds = folder / "grounds.toml"
    grounds.write_text("[arena]\nsize_m = 1.6\n")
    dataset = Dataset(folder / "ds", create=True)
    for ground, seed in (("foil", 0), ("foil", 1), ("rubber", 0)):
        collect_run(SimRunSpec(ground, 16, seed=seed, grounds_file=str(grounds)), dataset.path)
    dataset.reload()
    return dataset


def test_each_episode_is_its_run_and_the_recovered_environment_replays_it(simulated, tmp_path, capsys,
                                                                          monkeypatch):
    root = tmp_path / "minari"
    on_foil = [r for r in simulated.run_ids if "-foil-" in r]
    done = export(capsys, simulated.path, "--out", "puppy/foil-random-v0", "--root", root,
                  *[x for r in on_foil for x in ("--run", r)])
    assert done.returncode == 0, done.stderr
    assert "2 episode(s) of 32 steps" in done.stdout and f"makes {GAIT_SELECTION_ID} on foil" in done.stdout
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    stored = minari.load_dataset("puppy/foil-random-v0")
    metas = list(stored.storage.get_episode_metadata(stored.episode_indices))
    assert [m["run_id"] for m in metas] == on_foil
    assert stored.storage.metadata["requirements"][0] == f"puppy-smc=={__version__}"
    env = stored.recover_environment()
    assert env.observation_space == stored.observation_space and env.action_space == stored.action_space
    overridden = 0
    for episode, meta in zip(stored.iterate_episodes(), metas):
        assert_episode_is_the_run(episode, simulated, meta["run_id"])
        assert_the_environment_replays(env, episode, meta["seed"])
        overridden += int((episode.actions != episode.observations["gait"][1:]).sum())
    assert overridden > 0  # the reflex took over: the actions are the choices, the observations the gaits run


def test_runs_of_the_other_reading_name_it_and_the_recovered_environment_earns_it(tmp_path, capsys, monkeypatch):
    grounds = tmp_path / "grounds.toml"
    grounds.write_text("[arena]\nsize_m = 1.6\n")
    dataset = Dataset(tmp_path / "ds", create=True)
    run_id, _ = collect_run(SimRunSpec("foil", 6, seed=0, grounds_file=str(grounds),
                                       irregularity_reading="dissimilarity"), dataset.path)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    done = export(capsys, dataset.path, "--out", "dissimilar-v0")
    assert done.returncode == 0, done.stderr
    stored = minari.load_dataset("dissimilar-v0")
    assert stored.env_spec.kwargs["value_function"] == ValueFunction(irregularity_reading="dissimilarity").to_dict()
    assert "irregularity 0 for identical gait periods" in stored.storage.metadata["puppy_smc"]["reward"]["definition"]
    (meta,) = stored.storage.get_episode_metadata(stored.episode_indices)
    env = stored.recover_environment()
    assert env.unwrapped.value_function.irregularity_reading == "dissimilarity"
    assert_episode_is_the_run(stored[0], Dataset(dataset.path), run_id)
    assert_the_environment_replays(env, stored[0], meta["seed"])


def test_runs_on_several_grounds_name_the_environment_without_a_ground(simulated, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    done = export(capsys, simulated.path, "--out", "all-grounds-v0")
    assert done.returncode == 0, done.stderr
    assert f"recover_environment(ground=...) makes {GAIT_SELECTION_ID}" in done.stdout
    stored = minari.load_dataset("all-grounds-v0")
    assert "ground" not in stored.env_spec.kwargs
    metas = list(stored.storage.get_episode_metadata(stored.episode_indices))
    assert [m["ground"] for m in metas] == ["foil", "foil", "rubber"]
    assert_the_environment_replays(stored.recover_environment(ground="rubber"), stored[2], metas[2]["seed"])


def test_runs_the_environment_cannot_give_export_with_their_flags_provenance_and_no_environment(
        tmp_path, capsys, monkeypatch):
    dataset = synthetic_dataset(tmp_path / "ds", make_run(7, run_id="tumbling", tumble_every=3),
                                cut_short(make_run(5, run_id="cut", seed=1), 30), make_run(3, run_id="other", seed=2))
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))  # no --root: Minari's own variable
    done = export(capsys, dataset.path, "--out", "synthetic-v0", "--run", "tumbling", "--run", "cut",
                  "--author", "A. Researcher")
    assert done.returncode == 0, done.stderr
    assert "no environment to recover: run tumbling was not simulated by puppy-smc" in done.stdout
    stored = minari.load_dataset("synthetic-v0")
    assert [len(episode) for episode in stored] == [7, 4]  # the last epoch cut short is no step
    for episode, run_id in zip(stored, ("tumbling", "cut")):
        assert_episode_is_the_run(episode, dataset, run_id)
    assert stored[0].infos["tumbled"].sum() == 2 and stored[0].infos["discarded"].sum() == 3
    assert stored.env_spec is None
    with pytest.raises(ValueError, match="cannot be recovered"):
        stored.recover_environment()
    metadata = stored.storage.metadata
    assert metadata["author"] == {"A. Researcher"} and "reward" in metadata["description"]
    provenance = metadata["puppy_smc"]
    assert provenance["software_version"] == __version__ and not provenance["environment_recoverable"]
    assert [r["run_id"] for r in provenance["runs"]] == ["tumbling", "cut"]
    assert [f["name"] for f in provenance["observation"]["features"]] == list(FEATURE_NAMES)
    assert provenance["actions"]["gaits"] == list(GAITS)
    assert provenance["reward"]["value_function"] == ValueFunction().to_dict()


def test_an_existing_dataset_id_is_refused_in_one_line_and_kept_as_it_was(tmp_path, capsys):
    dataset = synthetic_dataset(tmp_path / "ds")
    root = tmp_path / "minari"
    assert export(capsys, dataset.path, "--out", "ns/taken-v0", "--root", root).returncode == 0
    before = stored_files(root)
    again = export(capsys, dataset.path, "--out", "ns/taken-v0", "--run", "steady", "--root", root)
    assert_one_line_error(again, root / "ns" / "taken-v0", "a Minari dataset ns/taken-v0 exists already")
    assert stored_files(root) == before


def test_a_write_that_fails_halfway_leaves_nothing_under_the_id(tmp_path, capsys, monkeypatch):
    from minari.dataset._storages.hdf5_storage import HDF5Storage

    dataset = synthetic_dataset(tmp_path / "ds")
    root = tmp_path / "minari"
    real = HDF5Storage.update_episodes

    def disk_full_after_one_episode(self, episodes):
        real(self, list(episodes)[:1])
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(HDF5Storage, "update_episodes", disk_full_after_one_episode)
    failed = export(capsys, dataset.path, "--out", "ns/half-v0", "--root", root)
    assert_one_line_error(failed, root, "cannot write Minari dataset ns/half-v0: No space left on device")
    assert list(root.iterdir()) == []  # neither the dataset nor its staging folder


def test_a_dataset_stored_under_the_id_meanwhile_is_not_replaced(tmp_path, monkeypatch):
    root = tmp_path / "minari"
    theirs = root / "raced-v0" / "data" / "metadata.json"
    real = minari.create_dataset_from_buffers

    def another_writer_meanwhile(*args, **kwargs):
        made = real(*args, **kwargs)
        theirs.parent.mkdir(parents=True)
        theirs.write_text("theirs")
        return made

    monkeypatch.setattr(minari, "create_dataset_from_buffers", another_writer_meanwhile)
    with pytest.raises(MinariExportError, match="exists already"):
        export_minari([make_run(3)], "raced-v0", root=root)
    assert theirs.read_text() == "theirs" and [p.name for p in root.iterdir()] == ["raced-v0"]


def test_without_the_extra_the_command_names_its_pip_install(tmp_path, capsys, monkeypatch):
    dataset = synthetic_dataset(tmp_path / "ds")
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "minari" else real(name, *a))
    result = export(capsys, dataset.path, "--out", "x-v0", "--root", tmp_path / "minari")
    assert result.returncode == 1 and "Traceback" not in result.stderr
    assert result.stderr.strip().splitlines() == ["puppy: error: puppy export minari needs the optional extra minari "
                                                  "(pip install 'puppy-smc[minari]'); minari cannot be imported"]
    assert not (tmp_path / "minari").exists()


def test_importing_collect_and_its_exporters_loads_no_minari():
    code = ("import sys, collect, collect.cli, collect.exporters.minari; "
            "assert 'minari' not in sys.modules, 'minari imported'")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def _epoch_one_cut_short() -> Run:
    """Epoch 1 of 50 samples, epoch 2 of 150: the data contract allows it, the environment gives neither."""
    run = make_run(4, run_id="uneven")
    moved = [e._replace(t_ns=e.t_ns - 50 * SAMPLE_PERIOD_NS) if e.kind is EventKind.EPOCH_START and e.epoch == 2
             else e for e in run.events]
    return Run(run.meta, run.t_ns, run.channels, moved)


def _repertoire(run: Run, gaits) -> Run:
    return Run(dataclasses.replace(run.meta, gaits={g: {} for g in gaits}), run.t_ns, run.channels, run.events)


@pytest.mark.parametrize("runs, words", [
    ((make_run(3, run_id="a"), _repertoire(make_run(3, run_id="b"), reversed(GAITS))),
     "runs a and b have different gait repertoires"),
    ((make_run(3, run_id="blind", truth=False),),
     "run blind: epoch 0 has no value (the run has no trunk position (no truth channels)"),
    ((_repertoire(make_run(4, run_id="odd"), GAITS[:3]),),
     "run odd: its epochs name the gait walk, which is not in its repertoire"),
    ((_epoch_one_cut_short(),), "run uneven: epoch 1 has no features: it has 50 samples, not 100"),
], ids=["two repertoires", "no value", "a gait outside the repertoire", "an epoch cut short mid-run"])
def test_runs_that_cannot_be_episodes_are_one_line_naming_the_dataset(tmp_path, capsys, runs, words):
    dataset = synthetic_dataset(tmp_path / "ds", *runs)
    root = tmp_path / "minari"
    assert_one_line_error(export(capsys, dataset.path, "--out", "bad-v0", "--root", root), dataset.path, words)
    assert not (root / "bad-v0").exists()


def test_a_tampered_run_file_or_a_malformed_id_is_one_line(tmp_path, capsys):
    dataset = synthetic_dataset(tmp_path / "ds")
    root = tmp_path / "minari"
    assert_one_line_error(export(capsys, dataset.path, "--out", "puppy/no-version", "--root", root),
                          "'puppy/no-version'", "is not a Minari dataset id: write [NAMESPACE/]NAME-vN")
    raw = dataset.raw_path("steady")
    data = bytearray(raw.read_bytes())
    data[len(data) // 2:len(data) // 2 + 64] = bytes(64)
    raw.write_bytes(bytes(data))
    assert_one_line_error(export(capsys, dataset.path, "--out", "tampered-v0", "--root", root), raw, "corrupt")
    assert not (root / "tampered-v0").exists()
