"""A damaged dataset, case by case: validate names the problem, the readers refuse it, nothing is lost.

Each case damages a copy of one small dataset (three runs, a features cache, a stored record) as a disk,
a careless copy or a hand edit would, and is held to the same contract:

- ``puppy validate`` names the problem in a line that names the file, and fails (a stale cache is a
  note, not a failure);
- each reader that meets the damage refuses it with one line (a ``PuppyError``); every other reader
  gives exactly what the undamaged dataset gives for the runs the manifest lists;
- nothing stored is changed by validating or reading (the derived caches may be made again);
- ``docs/reliability.md`` says how to repair the case's kind.
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from puppy_data.cli import main
from puppy_data.dataset import Dataset
from puppy_data.errors import PuppyError
from puppy_data.schema import Source
from puppy_models.features import EPOCH_FEATURES
from signals import make_run

RELIABILITY = Path(__file__).parent.parent / "docs" / "reliability.md"
A, B, C = "sim-foil-a", "sim-foil-b", "real-rubber-c"
READERS: dict[str, Callable[[Dataset], object]] = {
    "open": lambda ds: ds.run_ids,  # ds.runs() lists the manifest as it is; the checks are below
    "samples": lambda ds: ds.samples(),
    "epochs": lambda ds: ds.epochs(),
    "features": lambda ds: ds.epochs(derived=[EPOCH_FEATURES]),
    "read_run": lambda ds: {r: ds.read_run(r) for r in ds.run_ids},
}
ALL = frozenset(READERS)


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """The undamaged dataset, and what each reader gives of it."""
    ds = Dataset(tmp_path_factory.mktemp("base") / "ds", create=True)
    ds.add_run(make_run(4, run_id=A, seed=1))
    ds.add_run(make_run(4, run_id=B, seed=2, tumble_every=3))
    ds.add_run(make_run(4, run_id=C, ground="rubber", seed=3, truth=False, source=Source.REAL))
    ds.cached_record("check", {"version": 1}, lambda: {"value": 1})
    return ds.path, {name: read(ds) for name, read in READERS.items()}


# -- the damage ---------------------------------------------------------------------------------------
def manifest(path: Path) -> dict:
    return json.loads((path / "manifest.json").read_text())


def edit_manifest(change: Callable[[dict], None]):
    def damage(path: Path) -> None:
        m = manifest(path)
        change(m)
        (path / "manifest.json").write_text(json.dumps(m))
    return damage


def file_of(run: str, kind: str) -> Callable[[Path], Path]:
    return lambda path: path / manifest(path)["runs"][run][kind]


def rewrite(run: str, kind: str, change: Callable[[pa.Table], pa.Table]):
    def damage(path: Path) -> None:
        f = file_of(run, kind)(path)
        table = pq.read_table(f, partitioning=None)
        pq.write_table(change(table).replace_schema_metadata(table.schema.metadata), f)
    return damage


def retype(column: str, to: pa.DataType, unit: bytes | None = None):
    def change(t: pa.Table) -> pa.Table:
        i = t.schema.get_field_index(column)
        field = t.schema.field(i).with_type(to)
        if unit is not None:
            field = field.with_metadata({b"unit": unit})
        return t.set_column(i, field, t[column].cast(to))
    return change


def bytes_of(run: str, kind: str, change: Callable[[bytes], bytes]):
    def damage(path: Path) -> None:
        f = file_of(run, kind)(path)
        f.write_bytes(change(f.read_bytes()))
    return damage


def flip(data: bytes) -> bytes:
    """One bit flipped a third of the way in: inside the data, before the footer."""
    i = len(data) // 3
    return data[:i] + bytes([data[i] ^ 0x10]) + data[i + 1:]


def swap(kind: str):
    def damage(path: Path) -> None:
        a, b = file_of(A, kind)(path), file_of(B, kind)(path)
        da, db = a.read_bytes(), b.read_bytes()
        a.write_bytes(db)
        b.write_bytes(da)
    return damage


def unlink(run: str, *kinds: str):
    def damage(path: Path) -> None:
        for kind in kinds:
            file_of(run, kind)(path).unlink()
    return damage


def cache(run: str) -> Callable[[Path], Path]:
    return lambda path: next((path / "derived" / "features").glob(f"*/{run}.parquet"))


def rewrite_cache(change: Callable[[pa.Table], pa.Table]):
    def damage(path: Path) -> None:
        f = cache(A)(path)
        table = pq.read_table(f)
        pq.write_table(change(table), f)
    return damage


def with_metadata(key: bytes, value: bytes):
    return lambda t: t.replace_schema_metadata({**t.schema.metadata, key: value})


def copy_cache_as(run: str):
    def damage(path: Path) -> None:
        f = cache(A)(path)
        shutil.copy(f, f.with_name(f"{run}.parquet"))
    return damage


def duplicate_entry(path: Path) -> None:
    text = (path / "manifest.json").read_text()
    entry = json.dumps(manifest(path)["runs"][A])
    (path / "manifest.json").write_text(text.replace('"runs": {', f'"runs": {{"{A}": {entry}, ', 1))


def write(relative: str, data: bytes):
    def damage(path: Path) -> None:
        (path / relative).write_bytes(data)
    return damage


# -- the cases ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Case:
    """``damage`` a dataset; ``validate`` must print ``says`` on a line naming ``file`` (relative to the
    dataset; a glob), and the readers ``refused`` must each refuse it."""

    kind: str  # the kind of damage, as docs/reliability.md's repair table names it
    damage: Callable[[Path], None]
    file: str
    says: str
    refused: frozenset[str] = frozenset()
    note: bool = False  # validate passes, with a note


SAMPLES_A, EPOCHS_A, RAW_A = f"samples/foil/{A}.parquet", f"epochs/foil/{A}.parquet", f"raw/{A}.mcap"
CASES = {
    # a table in the contract's form but not the one written, or not in that form
    "samples: a column dropped": Case("table", rewrite(A, "samples", lambda t: t.drop_columns(["acc_z"])),
                                      SAMPLES_A, "no column 'acc_z', which the data contract requires", {"samples"}),
    "samples: a column retyped": Case("table", rewrite(A, "samples", retype("knee_fl", pa.float32())),
                                      SAMPLES_A, "column 'knee_fl' is float, the data contract says double",
                                      {"samples"}),
    "samples: a column in other units": Case("table", rewrite(A, "samples", retype("acc_z", pa.float64(), b"g")),
                                             SAMPLES_A, "column 'acc_z' is in g, the data contract says m/s^2",
                                             {"samples"}),
    "samples: rows dropped": Case("table", rewrite(A, "samples", lambda t: t.slice(0, 100)),
                                  SAMPLES_A, "100 rows, the manifest says 400", {"samples"}),
    "samples: values rewritten": Case("table", rewrite(A, "samples", lambda t: t.set_column(
        t.schema.get_field_index("foot_hr"), t.schema.field("foot_hr"), pa.array(t["foot_hr"].to_numpy() + 1e-9))),
        SAMPLES_A, "changed since it was written", {"samples"}),
    "samples: cut off": Case("table", bytes_of(A, "samples", lambda d: d[:len(d) // 2]), SAMPLES_A,
                             "cut off at", {"samples"}),
    "samples: a bit flipped": Case("table", bytes_of(A, "samples", flip), SAMPLES_A,
                                   "its checksum differs from the manifest", {"samples"}),
    "samples: not Parquet": Case("table", bytes_of(A, "samples", lambda d: b"run_id,epoch\n" * 10), SAMPLES_A,
                                 "unreadable", {"samples"}),
    "samples: missing": Case("table", unlink(A, "samples"), SAMPLES_A, "missing", {"samples"}),
    "samples: two runs' tables swapped": Case("table", swap("samples"), SAMPLES_A,
                                              f"made from another raw file than the manifest's raw/{A}.mcap",
                                              {"samples"}),
    "epochs: a column dropped": Case("table", rewrite(A, "epochs", lambda t: t.drop_columns(["gait"])), EPOCHS_A,
                                     "no column 'gait', which the data contract requires", {"epochs", "features"}),
    "epochs: a column retyped": Case("table", rewrite(A, "epochs", retype("epoch", pa.float64())), EPOCHS_A,
                                     "column 'epoch' is double, the data contract says int32",
                                     {"epochs", "features"}),
    "epochs: rows dropped": Case("table", rewrite(A, "epochs", lambda t: t.slice(0, 2)), EPOCHS_A,
                                 "2 rows, the manifest says 4", {"epochs", "features"}),
    "epochs: a bit flipped": Case("table", bytes_of(A, "epochs", flip), EPOCHS_A,  # in the small file's footer
                                  "unreadable", {"epochs", "features"}),
    "epochs: cut off": Case("table", bytes_of(A, "epochs", lambda d: d[:-100]), EPOCHS_A, "cut off at",
                            {"epochs", "features"}),
    "epochs: missing": Case("table", unlink(A, "epochs"), EPOCHS_A, "missing", {"epochs", "features"}),
    "epochs: two runs' tables swapped": Case("table", swap("epochs"), EPOCHS_A,
                                             "made from another raw file", {"epochs", "features"}),
    # the raw file, the run itself
    "raw: missing": Case("raw", unlink(A, "raw"), RAW_A, "missing", {"read_run"}),
    "raw: cut off": Case("raw", bytes_of(A, "raw", lambda d: d[:len(d) // 2]), RAW_A, "cut off at", {"read_run"}),
    "raw: grown": Case("raw", bytes_of(A, "raw", lambda d: d + b"\0" * 64), RAW_A, "grown to", {"read_run"}),
    "raw: a bit flipped": Case("raw", bytes_of(A, "raw", flip), RAW_A,
                               "changed: its checksum differs from the manifest", {"read_run"}),
    "raw: not MCAP": Case("raw", write(RAW_A, b"\0" * 4096), RAW_A, "raw/", {"read_run"}),
    "raw: two runs' files swapped": Case("raw", swap("raw"), RAW_A, "raw/", {"read_run"}),
    "raw: another run's file in its place": Case("raw", lambda p: shutil.copy(file_of(B, "raw")(p),
                                                                              file_of(A, "raw")(p)),
                                                 RAW_A, "raw/", {"read_run"}),
    # the manifest, which makes the files a dataset
    "manifest: missing": Case("manifest", lambda p: (p / "manifest.json").unlink(), ".",
                              "is not a puppy-smc dataset (no manifest.json)", ALL),
    "manifest: cut off": Case("manifest", lambda p: (p / "manifest.json").write_bytes(
        (p / "manifest.json").read_bytes()[:200]), "manifest.json", "is not valid JSON", ALL),
    "manifest: of a newer version": Case("manifest", edit_manifest(lambda m: m.update(schema_version=99)),
                                         "manifest.json", "newer than this puppy-smc reads", ALL),
    "manifest: a run entered twice": Case("manifest", duplicate_entry, "manifest.json",
                                          f"the key '{A}' appears twice", ALL),
    "manifest: an entry without its checksum": Case("manifest", edit_manifest(
        lambda m: m["runs"][A].pop("sha256")), "manifest.json", f"run {A}: the entry's 'sha256' is missing", ALL),
    "manifest: an entry of another run": Case("manifest", edit_manifest(
        lambda m: m["runs"][A]["meta"].update(run_id=B)), "manifest.json",
        f"run {A}: the entry's metadata is of run '{B}'", ALL),
    "manifest: a path out of the dataset": Case("manifest", edit_manifest(
        lambda m: m["runs"][A].update(raw="../elsewhere.mcap")), "manifest.json", "leaves the dataset folder", ALL),
    "manifest: stale, a run's entry lost": Case("manifest", edit_manifest(lambda m: m["runs"].pop(C)),
                                                f"raw/{C}.mcap", "in no run of the manifest"),
    "raw: a run's files all gone": Case("raw", unlink(C, "raw", "samples", "epochs"),
                                                 f"raw/{C}.mcap", "missing",
                                                 {"samples", "epochs", "features", "read_run"}),
    "manifest: a checksum edited": Case("manifest", edit_manifest(lambda m: m["runs"][A].update(sha256="0" * 64)),
                                        RAW_A, "changed: its checksum differs from the manifest",
                                        {"samples", "epochs", "features"}),
    "manifest: a row count edited": Case("manifest", edit_manifest(lambda m: m["runs"][A].update(n_samples=401)),
                                         SAMPLES_A, "400 rows, the manifest says 401", {"samples"}),
    # the derived caches: made again when used, never read wrong
    "derived: a cache of another version": Case("cache", rewrite_cache(with_metadata(
        b"puppy.derivation_version", b"0")), f"derived/features/foil/{A}.parquet",
        "made by version 0 of features", note=True),
    "derived: a cache of another raw file": Case("cache", rewrite_cache(with_metadata(b"puppy.raw_sha256", b"0")),
                                                 f"derived/features/foil/{A}.parquet",
                                                 "made from another raw file than its run's", note=True),
    "derived: a cache cut off": Case("cache", lambda p: cache(A)(p).write_bytes(cache(A)(p).read_bytes()[:300]),
                                     f"derived/features/foil/{A}.parquet", "unreadable"),
    "derived: a cache short of epochs": Case("cache", rewrite_cache(lambda t: t.slice(0, 1)),
                                             f"derived/features/foil/{A}.parquet", "1 rows, the run has 4 epochs"),
    "derived: a cache column dropped": Case("cache", rewrite_cache(lambda t: t.drop_columns(["foot_mean_sum"])),
                                            f"derived/features/foil/{A}.parquet", "no column 'foot_mean_sum'"),
    "derived: a cache column in other units": Case("cache", rewrite_cache(retype("foot_mean_sum", pa.float64(),
                                                                                 b"kg")),
                                                   f"derived/features/foil/{A}.parquet",
                                                   "column 'foot_mean_sum' is in kg, the data contract says N"),
    "derived: a cache of no run": Case("cache", copy_cache_as("sim-foil-z"), "derived/features/foil/sim-foil-z.parquet",
                                       "a cache of no run of the dataset"),
    "derived: a record unreadable": Case("cache", write("derived/check.json", b"{"), "derived/check.json",
                                         "unreadable"),
}


def stored(path: Path) -> dict[str, str]:
    """Every stored file but the caches, by its checksum."""
    return {p.relative_to(path).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(path.rglob("*")) if p.is_file() and p.relative_to(path).parts[0] != "derived"
            and p.name != ".lock"}


def same(a, b, runs: list[str]) -> None:
    """A reader's answer ``a`` is the undamaged one's, ``b``, for ``runs``."""
    if isinstance(b, list):
        assert a == [r for r in b if r in runs]
        return
    if isinstance(b, dict):
        assert sorted(a) == runs
        for r in runs:
            assert a[r].meta == b[r].meta and (a[r].t_ns == b[r].t_ns).all() and a[r].events == b[r].events
        return
    b = b[b["run_id"].astype(str).isin(runs)].reset_index(drop=True)
    # (a seed column is int64 when every run listed has a seed, float64 with NaN when one has none; a
    # categorical column's categories differ with the runs read, so it is compared by its values, made
    # strings at once: pandas would box each value)
    pd.testing.assert_frame_equal(_values(a.reset_index(drop=True)), _values(b), check_dtype=False)


def _values(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.assign(**{c: frame[c].astype(str) for c in frame.columns
                           if isinstance(frame[c].dtype, pd.CategoricalDtype)})


def damaged(name: str, base, tmp_path: Path) -> tuple[Case, Path]:
    """The case ``name`` and a copy of the undamaged dataset with its damage done."""
    case, path = CASES[name], tmp_path / "ds"
    shutil.copytree(base[0], path)
    case.damage(path)
    return case, path


@pytest.mark.parametrize("name", CASES)
def test_a_damaged_dataset_is_named_refused_and_nothing_is_lost(name, base, tmp_path, capsys):
    case, path = damaged(name, base, tmp_path)
    before = stored(path)
    code = main(["validate", str(path), "--quiet"])
    out = capsys.readouterr()
    lines = (out.out + out.err).splitlines()
    wanted = re.compile(re.escape(case.file).replace(r"\*", ".*"))
    assert any(wanted.search(line) and case.says in line for line in lines), lines
    assert code == (0 if case.note else 1), lines
    for reader, read in READERS.items():
        try:
            got = read(Dataset(path))
        except PuppyError as err:
            assert reader in case.refused, f"{reader} refused: {err}"
            assert "\n" not in str(err) and str(path) in str(err), str(err)
        else:
            assert reader not in case.refused, f"{reader} read the damaged dataset"
            same(got, base[1][reader], Dataset(path).run_ids)
    assert stored(path) == before


def repair(kind: str, path: Path, backup: Path) -> Path:
    """Repair a damaged dataset at ``path`` as docs/reliability.md says for ``kind``; return the dataset."""
    def ingest(into: Path, runs_of: Path) -> Path:
        assert main(["ingest", "--into", str(into), *map(str, sorted((runs_of / "raw").glob("*.mcap")))]) == 0
        return into

    if kind == "table":  # ingest its own raw files again
        return ingest(path, path)
    if kind == "raw":  # ingest a copy of the runs (here the undamaged dataset's; or collect them again)
        return ingest(path, backup)
    if kind == "manifest":  # a new dataset of the raw files
        return ingest(path.with_name("new"), path)
    shutil.rmtree(path / "derived")  # the caches validate names: they are made again when used
    return path


@pytest.mark.parametrize("name", CASES)
def test_the_repair_the_docs_give_restores_the_dataset(name, base, tmp_path, capsys):
    case, path = damaged(name, base, tmp_path)
    repaired = Dataset(repair(case.kind, path, base[0]))
    assert repaired.problems(derivations=[EPOCH_FEATURES]) == [] and repaired.stale_caches([EPOCH_FEATURES]) == []
    for reader, read in READERS.items():
        same(read(repaired), base[1][reader], sorted([A, B, C]))


def test_the_docs_say_how_to_repair_each_kind_of_damage():
    text = RELIABILITY.read_text()
    table = text[text.index("## Repairing a damaged dataset"):]
    for kind in sorted({c.kind for c in CASES.values()}):
        assert re.search(rf"^\| {kind} \|", table, re.M), kind
    assert len(CASES) >= 30 and f"{len(CASES)} damaged datasets" in " ".join(table.split())
