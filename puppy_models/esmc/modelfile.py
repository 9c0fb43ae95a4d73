"""The eSMC model's file format: JSON, optionally gzip-compressed (format version 1).

The document::

    {"format": "puppy-esmc", "format_version": 1,
     "params": {"max_history": H, "n_features": F},
     "pairs": [[gait, bits], ...],        # every pair the model refers to
     "history": [i, ...],                 # history_, oldest first, indexes into pairs
     "last_value": v or null,
     "n_updates": int,
     "levels": [                          # one list per h = 0 .. H
       [{"context": [i, ...],             # h + 1 pair indexes, oldest first
         "next": [[i, count], ...],       # counts of the next pair
         "values": [[gait, n, sum], ...]  # optional: value records
        }, ...], ...]}

Floats are written in their shortest exact decimal form, so loading gives
back the very same sums. Reading checks every field and names the first
problem in one :class:`~puppy_models.esmc.pairs.EsmcError`.

This module knows the model only through :class:`ModelTables`, the learned
attributes that :class:`~puppy_models.esmc.model.EsmcModel` documents, and
the class it is given to build; the model imports this module for its
``to_dict``, ``from_dict``, ``save`` and ``load``, never the other way.
"""

from __future__ import annotations

import gzip
import math
import os
from pathlib import Path
from typing import Any, Protocol, TypeVar

import orjson

from puppy_data.tempfiles import atomic_write

from .pairs import AO, Context, EsmcError, check_pair

#: Written in every model file; a file of another name or version is refused.
FORMAT_NAME = "puppy-esmc"
FORMAT_VERSION = 1

#: The first bytes of a gzip stream, to read compressed and plain files alike.
_GZIP_MAGIC = b"\x1f\x8b"


class ModelTables(Protocol):
    """What the format reads from a model and fills in: its parameters, tables and running state.

    The attributes are those of :class:`~puppy_models.esmc.model.EsmcModel`;
    ``fit([])`` gives a model whose parameters are checked and whose tables
    are empty.
    """

    max_history: int
    n_features: int
    transitions_: list[dict[Context, dict[AO, int]]]
    values_: list[dict[Context, dict[str, tuple[int, float]]]]
    history_: tuple[AO, ...]
    last_value_: float | None
    n_updates_: int

    def get_params(self, deep: bool = True) -> dict[str, Any]: ...

    def fit(self, aos: Any) -> Any: ...


M = TypeVar("M", bound=ModelTables)


def to_document(model: ModelTables) -> dict[str, Any]:
    """The model (fitted, or at least fit on nothing) as a JSON document of plain lists, ints, floats and str."""
    index: dict[AO, int] = {}

    def ref(ao: AO) -> int:
        return index.setdefault(ao, len(index))

    levels = []
    for h in range(model.max_history + 1):
        rows = []
        for context, nexts in model.transitions_[h].items():
            row: dict[str, Any] = {"context": [ref(a) for a in context],
                                   "next": [[ref(a), c] for a, c in nexts.items()]}
            recs = model.values_[h].get(context)
            if recs:
                row["values"] = [[g, n, s] for g, (n, s) in recs.items()]
            rows.append(row)
        levels.append(rows)
    history = [ref(a) for a in model.history_]
    return {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "params": model.get_params(),
        "pairs": [[a.gait, a.bits] for a in index],
        "history": history,
        "last_value": model.last_value_,
        "n_updates": model.n_updates_,
        "levels": levels,
    }


def from_document(doc: Any, path: str | os.PathLike[str] | None, cls: type[M]) -> M:
    """The model of class ``cls`` from a document written by :func:`to_document`; :class:`EsmcError`
    naming ``path`` (None: no file) if it is not one."""
    try:
        return _Reader(path).model(doc, cls)
    except EsmcError:
        raise
    except (KeyError, TypeError, ValueError, IndexError, AttributeError, OverflowError) as err:
        # The reader's checks name the usual problems; this catches the shapes they did not foresee.
        raise EsmcError(path, f"not a valid eSMC model file: {type(err).__name__}: {err}") from err


def save(model: ModelTables, path: str | os.PathLike[str]) -> Path:
    """Write the model to ``path`` (gzip-compressed when the name ends in ``.gz``), atomically.

    Returns the path written; :class:`EsmcError` when it cannot be written
    (e.g. its folder does not exist).
    """
    path = Path(path)
    data = orjson.dumps(to_document(model))
    if path.name.endswith(".gz"):
        data = gzip.compress(data, mtime=0)  # mtime=0: the same model always gives the same bytes
    try:
        with atomic_write(path) as f:
            f.write(data)
    except OSError as err:
        raise EsmcError(path, f"cannot write the eSMC model file: {err.strerror or err}") from err
    return path


def load(path: str | os.PathLike[str], cls: type[M]) -> M:
    """Read a model written by :func:`save` (plain or gzip-compressed JSON); :class:`EsmcError`
    when the file is missing, unreadable, of another format version, or malformed in any way."""
    try:
        data = Path(path).read_bytes()
    except OSError as err:
        raise EsmcError(path, f"cannot read the eSMC model file: {err.strerror or err}") from err
    if data[:2] == _GZIP_MAGIC:
        try:
            data = gzip.decompress(data)
        except (OSError, EOFError, ValueError) as err:
            raise EsmcError(path, f"corrupt gzip data: {err}") from err
    try:
        doc = orjson.loads(data)
    except orjson.JSONDecodeError as err:
        raise EsmcError(path, f"not an eSMC model file (not JSON: {err})") from err
    return from_document(doc, path, cls)


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _is_finite_number(x: Any) -> bool:
    return not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x)


class _Reader:
    """Reads one document, step by step: header, parameters, pairs, levels, state."""

    def __init__(self, path: str | os.PathLike[str] | None):
        self.path = path
        self.pairs: list[AO] = []

    def fail(self, problem: str) -> EsmcError:
        return EsmcError(self.path, problem)

    def field(self, obj: dict, key: str, kind: type, where: str) -> Any:
        if key not in obj:
            raise self.fail(f"{where} has no field {key!r}")
        if not isinstance(obj[key], kind):
            raise self.fail(f"{key!r} in {where} must be a {kind.__name__}, got {type(obj[key]).__name__}")
        return obj[key]

    def entry(self, item: Any, size: int, what: str) -> list:
        if not isinstance(item, list) or len(item) != size:
            raise self.fail(f"each {what} must be a list of {size}, got {item!r}")
        return item

    def deref(self, i: Any) -> AO:
        if not _is_int(i) or not 0 <= i < len(self.pairs):
            raise self.fail(f"pair index {i!r} out of range [0, {len(self.pairs)})")
        return self.pairs[i]

    def model(self, doc: Any, cls: type[M]) -> M:
        self.check_header(doc)
        model = self.empty_model(doc, cls)
        self.read_pairs(doc, model)
        levels = self.field(doc, "levels", list, "the file")
        if len(levels) != model.max_history + 1:
            raise self.fail(f"\"levels\" must be a list of max_history + 1 = {model.max_history + 1} lists")
        for h, rows in enumerate(levels):
            if not isinstance(rows, list):
                raise self.fail(f"levels[{h}] must be a list of contexts")
            for j, row in enumerate(rows):
                self.read_context(model, h, row, f"levels[{h}][{j}]")
        self.read_state(doc, model)
        return model

    def check_header(self, doc: Any) -> None:
        if not isinstance(doc, dict) or doc.get("format") != FORMAT_NAME:
            raise self.fail(f"not an eSMC model file (expected a JSON object with \"format\": \"{FORMAT_NAME}\")")
        version = doc.get("format_version")
        if version != FORMAT_VERSION:
            raise self.fail(f"eSMC model file format version {version!r} is not supported "
                            f"(this puppy-smc reads version {FORMAT_VERSION}); "
                            "rebuild the model from the run with EsmcModel.fit")

    def empty_model(self, doc: dict, cls: type[M]) -> M:
        params = self.field(doc, "params", dict, "the file")
        if set(params) != {"max_history", "n_features"}:
            raise self.fail(f"\"params\" must hold exactly max_history and n_features, got {params!r}")
        try:
            return cls(**params).fit([])
        except EsmcError as err:
            raise self.fail(f"bad params: {err.problem}") from None

    def read_pairs(self, doc: dict, model: ModelTables) -> None:
        for item in self.field(doc, "pairs", list, "the file"):
            self.entry(item, 2, "entry of \"pairs\" ([gait, bits])")
            try:
                self.pairs.append(check_pair(tuple(item), model.n_features))
            except EsmcError as err:
                raise self.fail(f"bad pair {item!r}: {err.problem}") from None
        if len(set(self.pairs)) != len(self.pairs):
            raise self.fail("\"pairs\" lists a pair twice")

    def read_context(self, model: ModelTables, h: int, row: Any, where: str) -> None:
        """One context of level h: its pairs, the counts of the pairs that followed, its value records."""
        if not isinstance(row, dict):
            raise self.fail(f"{where} must be an object {{context, next, values}}, got {row!r}")
        context = tuple(self.deref(i) for i in self.field(row, "context", list, where))
        if len(context) != h + 1:
            raise self.fail(f"a context of levels[{h}] must hold {h + 1} pairs, got {len(context)}")
        if context in model.transitions_[h]:
            raise self.fail(f"levels[{h}] lists a context twice")
        nexts: dict[AO, int] = {}
        for item in self.field(row, "next", list, where):
            ref, count = self.entry(item, 2, f"next-pair count of levels[{h}] ([pair, count])")
            ao = self.deref(ref)
            if not _is_int(count) or count < 1 or ao in nexts:
                raise self.fail(f"bad next-pair count {item!r} in levels[{h}]")
            nexts[ao] = count
        if not nexts:
            raise self.fail(f"a context of levels[{h}] has no next pairs")
        model.transitions_[h][context] = nexts
        recs: dict[str, tuple[int, float]] = {}
        for item in self.field(row, "values", list, where) if "values" in row else []:
            gait, n, total = self.entry(item, 3, f"value record of levels[{h}] ([gait, n, sum])")
            if not isinstance(gait, str) or gait in recs or not _is_int(n) or n < 1 or not _is_finite_number(total):
                raise self.fail(f"bad value record {item!r} in levels[{h}]; expected [gait, n >= 1, sum]")
            tried = sum(c for a, c in nexts.items() if a.gait == gait)
            if n > tried:
                raise self.fail(f"value record {item!r} in levels[{h}] counts more epochs than the "
                                f"{tried} in which {gait!r} followed the context")
            recs[gait] = (n, float(total))
        if recs:
            model.values_[h][context] = recs

    def read_state(self, doc: dict, model: ModelTables) -> None:
        """The model's running state: its history, the last value and the number of updates."""
        history = tuple(self.deref(i) for i in self.field(doc, "history", list, "the file"))
        if len(history) > model.max_history + 1:
            raise self.fail(f"\"history\" holds {len(history)} pairs, more than max_history + 1")
        if "last_value" not in doc:
            raise self.fail("the file has no field 'last_value'")
        last_value = doc["last_value"]
        if last_value is not None and not _is_finite_number(last_value):
            raise self.fail(f"\"last_value\" must be a finite number or null, got {last_value!r}")
        n_updates = self.field(doc, "n_updates", int, "the file")
        if not _is_int(n_updates) or n_updates < len(history):
            raise self.fail(f"\"n_updates\" must be an int >= the history's length, got {n_updates!r}")
        model.history_ = history
        model.last_value_ = None if last_value is None else float(last_value)
        model.n_updates_ = n_updates


__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "ModelTables", "from_document", "load", "save", "to_document"]
