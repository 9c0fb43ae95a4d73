"""``puppy bench`` prints the named figures (their values are for people, not asserts)."""

import json

from conftest import puppy


def test_bench_quick_json_prints_the_named_figures():
    result = puppy("bench", "--quick", "--json")
    assert result.returncode == 0, result.stderr
    figures = json.loads(result.stdout)
    for name in ("mcap_write_samples_per_s", "ingest_samples_per_s", "esmc_step_us", "collect_vs_rollout_ratio",
                 "collect_realtime_factor"):
        assert figures[name] > 0
    assert figures["esmc_contexts"] > 100_000  # the model holds a paper-scale history
    assert figures["bench_run_samples"] == 720_000
