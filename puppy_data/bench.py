"""Throughput benchmarks behind ``puppy bench``.

Each benchmark returns named figures; ``puppy bench --json`` prints them as
one JSON object. Figures are medians over three repetitions: the machines are
shared and noisy, so compare ratios measured in one run rather than absolute
numbers across runs. ``--quick`` does each benchmark once, on a quarter of
its work (:func:`bench_size`): the same rates and ratios, rougher, in about
two minutes on a 2-core machine. ``--share`` sets that part of the work.

Other packages add benchmarks through the ``puppy.benchmarks`` entry-point
group: each names a function ``(share: float) -> dict[str, float]``, where
``share`` (0 to 1) is the part of its full work to do.
"""

from __future__ import annotations

import datetime
import os
import platform
import statistics
import tempfile
import time
from importlib.metadata import PackageNotFoundError, entry_points, version
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from .run import Run
from .schema import (
    EPOCH_SAMPLES,
    SAMPLE_PERIOD_NS,
    SENSOR_NAMES,
    TRUTH_NAMES,
    Event,
    EventKind,
    RunMeta,
    Source,
)

ENTRY_POINT_GROUP = "puppy.benchmarks"

#: The benchmark run's size: one paper-scale ground (7,200 epochs = 4 h).
BENCH_EPOCHS = 7200
#: The share of each benchmark's work that ``--quick`` does.
QUICK_SHARE = 0.25


def bench_size(n: int, share: float) -> int:
    """``share`` of ``n`` units of a benchmark's work (epochs, runs' epochs), at least 1."""
    return max(1, round(n * share))


def bench_repeats(share: float) -> int:
    """Repetitions whose median a figure is: three for the full work, one for a share of it."""
    return 3 if share >= 1 else 1


def _median_time(fn: Callable[[int], object], repeats: int) -> float:
    times = []
    for i in range(repeats):
        start = time.perf_counter()
        fn(i)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def benchmark_run(n_epochs: int = BENCH_EPOCHS, seed: int = 0) -> Run:
    """A simulator-shaped run (sensors and truth) of ``n_epochs`` epochs.

    Band-limited random signals: compressing them costs about what real
    signals cost, unlike constants or pure sines.
    """
    rng = np.random.default_rng(seed)
    n = n_epochs * EPOCH_SAMPLES
    t_ns = np.arange(n, dtype=np.int64) * SAMPLE_PERIOD_NS
    kernel = np.hanning(9) / np.hanning(9).sum()
    channels = {name: np.convolve(rng.standard_normal(n), kernel, mode="same")
                for name in SENSOR_NAMES + TRUTH_NAMES}
    gaits = ("bound_forwards", "crawl", "pace", "walk")
    events = [Event(int(t_ns[k * EPOCH_SAMPLES]), EventKind.EPOCH_START, k, gaits[k % len(gaits)])
              for k in range(n_epochs)]
    meta = RunMeta(run_id="bench", source=Source.SIM, ground="foil", seed=seed,
                   gaits={g: {} for g in gaits}, parameters={"benchmark": True})
    return Run(meta, t_ns, channels, events)


def bench_data_layer(share: float) -> dict[str, float]:
    """MCAP writing, ingest (MCAP -> Parquet tables) and table reading, in samples/s."""
    from .dataset import Dataset
    from .runfile import write_run

    repeats = bench_repeats(share)
    run = benchmark_run(bench_size(BENCH_EPOCHS, share))
    with tempfile.TemporaryDirectory(prefix="puppy-bench-") as tmp:
        tmp = Path(tmp)
        write_s = _median_time(lambda i: write_run(run, tmp / f"run{i}.mcap"), repeats)
        ingest_s = _median_time(lambda i: Dataset(tmp / f"ds{i}", create=True).ingest(tmp / f"run{i}.mcap"),
                                repeats)
        read_s = _median_time(lambda i: Dataset(tmp / f"ds{i}").samples(ground="foil"), repeats)
        size = (tmp / "run0.mcap").stat().st_size
    n = run.n_samples
    return {
        "bench_run_samples": n,
        "mcap_write_samples_per_s": n / write_s,
        "ingest_samples_per_s": n / ingest_s,
        "read_samples_per_s": n / read_s,
        "mcap_bytes_per_sample": size / n,
    }


def _benchmarks() -> dict[str, Callable[[], Callable[[float], dict[str, float]]]]:
    """Benchmark name -> what loads its entry point: this package's first, then the entry points'."""
    return {"data": lambda: bench_data_layer, **{ep.name: ep.load for ep in entry_points(group=ENTRY_POINT_GROUP)}}


def benchmark_names() -> list[str]:
    """The benchmarks :func:`run_benchmarks` runs, in order."""
    return list(_benchmarks())


def check_benchmarks(names: Iterable[str]) -> list[str]:
    """``names`` as a list, each one of :func:`benchmark_names`; ValueError naming those that are not."""
    names, known = list(names), benchmark_names()
    unknown = [name for name in names if name not in known]
    if unknown:
        raise ValueError(f"unknown benchmark {', '.join(map(repr, unknown))} (known: {', '.join(known)})")
    return names


def run_benchmarks(share: float = 1.0, say: Callable[[str], None] | None = None,
                   only: Iterable[str] | None = None) -> dict[str, float]:
    """Run every benchmark (or those ``only`` names, :func:`check_benchmarks`) on ``share`` of its work;
    merge their figures.

    ``say`` (optional) is told of each benchmark as it starts and ends, with its time: progress.
    """
    chosen = None if only is None else check_benchmarks(only)
    benchmarks = [(name, load()) for name, load in _benchmarks().items() if chosen is None or name in chosen]
    figures: dict[str, float] = {}
    started = time.perf_counter()
    for k, (name, bench) in enumerate(benchmarks, 1):
        if say is not None:
            say(f"bench {k}/{len(benchmarks)}: {name} ...")
        start = time.perf_counter()
        figures.update(bench(share))
        if say is not None:
            say(f"bench {k}/{len(benchmarks)}: {name} done in {time.perf_counter() - start:.0f} s "
                f"({time.perf_counter() - started:.0f} s so far)")
    return {k: (round(v, 3) if isinstance(v, float) else v) for k, v in figures.items()}


#: The packages whose releases a benchmark's figures depend on, recorded beside them.
RECORDED_PACKAGES = ("puppy-smc", "mujoco", "numpy", "pandas", "pyarrow", "scikit-learn", "mcap")


def bench_record(figures: dict[str, float], share: float) -> dict:
    """The figures with what they were measured on: the share of the work, when (UTC), the machine and
    the releases of :data:`RECORDED_PACKAGES` (what ``puppy bench --out`` writes)."""
    def release(name: str) -> str:
        try:
            return version(name)
        except PackageNotFoundError:
            return "not installed"

    return {"figures": figures, "share": share,
            "measured_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "machine": {"cpus": os.cpu_count(), "machine": platform.machine(), "python": platform.python_version(),
                        "libc": " ".join(platform.libc_ver()).strip() or "unknown"},
            "versions": {name: release(name) for name in RECORDED_PACKAGES}}


def format_figures(figures: dict[str, float]) -> str:
    width = max(map(len, figures))
    return "\n".join(f"{k:<{width}}  {v:,}" for k, v in figures.items())
