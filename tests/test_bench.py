"""``puppy bench`` prints the named figures (their values are for people, not asserts)."""

import json

import mujoco

from conftest import assert_one_line_error, puppy
from reproduce.doctables import bench


def test_bench_json_prints_the_named_figures_and_records_them_with_their_machine(tmp_path):
    # A tenth of the work of the quicker benchmarks (--quick is a quarter); the two slow ones below
    result = puppy("bench", "--share", "0.1", "--only", "data,collect,gym,models", "--json",
                   "--out", tmp_path / "bench.json")
    assert result.returncode == 0, result.stderr
    figures = json.loads(result.stdout)
    for name in ("mcap_write_samples_per_s", "ingest_samples_per_s", "esmc_step_us", "esmc_full_gc_us_per_epoch",
                 "collect_vs_rollout_ratio", "collect_realtime_factor", "gym_vs_collect_ratio"):
        assert figures[name] > 0
    assert "classify_study_s" not in figures  # the benchmarks left out give no figure
    assert figures["esmc_contexts"] > 100_000  # the model holds a paper-scale history
    assert figures["bench_run_samples"] == 72_000  # a tenth of a paper-scale run
    # progress on stderr, one line as each benchmark starts and ends (stdout is the JSON alone)
    lines = [line for line in result.stderr.splitlines() if line.startswith("bench ")]
    assert lines[0] == "bench 1/4: data ..." and lines[-1].startswith("bench 4/4: models done in ")
    assert len(lines) == 8
    record = json.loads((tmp_path / "bench.json").read_text())
    assert record["figures"] == figures and record["share"] == 0.1
    assert record["versions"]["mujoco"] == mujoco.__version__ and record["machine"]["cpus"] >= 1
    table = bench(record)  # the docs' table of it names every figure
    assert [line.split("`")[1] for line in table[4:]] == list(figures)


def test_the_classification_and_two_worker_benchmarks_give_their_figures():
    from analyses.bench import bench_analyses
    from collect.bench import bench_speedup
    from puppy_data.bench import benchmark_names

    assert benchmark_names() == ["data", "analyses", "collect", "collect-speedup", "gym", "models"]
    study = bench_analyses(0.1)  # about the least on which the study's ten time-grouped folds run
    assert study["classify_study_s"] > 0 and study["features_epochs_per_s"] > 0
    assert study["classify_study_epochs"] == 4 * 720
    speedup = bench_speedup(0.01)
    assert speedup["collect_speedup_2_workers"] > 0 and speedup["collect_speedup_epochs_per_run"] == 12


def test_bench_refuses_a_share_outside_0_to_1_or_an_out_it_cannot_write_in_one_line(tmp_path):
    for args, word in ((("--share", "1.5"), "--share"), (("--only", "data,gpu"), "unknown benchmark 'gpu'")):
        result = puppy("bench", *args)
        assert result.returncode == 2 and word in result.stderr and len(result.stderr.strip().splitlines()) == 1
    nowhere = tmp_path / "missing" / "bench.json"
    assert_one_line_error(puppy("bench", "--out", nowhere), nowhere, "folder does not exist")


def test_the_raw_rollout_reference_steps_through_the_collected_trajectory(tmp_path):
    import mujoco.rollout

    from collect.bench import raw_epochs
    from collect.collector import SimRunSpec, collect_run
    from puppy_data.dataset import Dataset

    spec = SimRunSpec("foil", 12, seed=0)
    dataset = Dataset(tmp_path / "ds", create=True)
    collect_run(spec, dataset.path)
    dataset.reload()
    epochs = dataset.epochs()
    m, starts, control = raw_epochs(spec, dataset.raw_path(spec.run_id), epochs["gait"].tolist())
    states, _ = mujoco.rollout.Rollout(nthread=0).rollout([m], [mujoco.MjData(m)], starts, control)
    # Each epoch ends where the collector's next one started, but where a tumble reset the robot.
    reset = epochs["tumbled"].to_numpy()[:-1]
    same = [bool((states[i, -1] == starts[i + 1]).all()) for i in range(len(starts) - 1)]
    assert same == list(~reset)
