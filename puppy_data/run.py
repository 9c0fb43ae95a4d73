"""The canonical run: the one object every producer ends in.

Simulated runs, imported real-robot logs and replayed MCAP files all become a
:class:`Run`. Like MNE-Python's ``RawArray``, a run can be made directly from
arrays; the readers of every format build it that way.
"""

from __future__ import annotations

from typing import Mapping, NamedTuple, Sequence

import numpy as np
import pandas as pd

from .schema import (
    EPOCH_SAMPLES,
    SAMPLE_PERIOD_NS,
    SAMPLE_RATE_HZ,
    SENSOR_NAMES,
    TRUTH_NAMES,
    Event,
    EventKind,
    RunMeta,
)

#: Epoch flags, one boolean column each in the epochs table, set by the event
#: of the same name.
EPOCH_FLAGS = (EventKind.TUMBLE, EventKind.RESET, EventKind.REFLEX, EventKind.DISCARDED)
_FLAG_COLUMNS = {EventKind.TUMBLE: "tumbled", EventKind.RESET: "reset", EventKind.REFLEX: "reflex",
                 EventKind.DISCARDED: "discarded"}

#: A sample period may deviate this much (relative) from 20 ms before the run
#: is said to have a wrong rate or a gap.
RATE_TOLERANCE = 0.01


class TimingFaults(NamedTuple):
    """What is wrong with a stream's timestamps against the 50 Hz contract (:func:`timing_faults`)."""

    dt: np.ndarray  #: spacing of consecutive samples, ns, shape (n - 1,)
    backwards: np.ndarray  #: indices i where t[i + 1] <= t[i]
    period: float  #: median spacing, ns (NaN for fewer than two samples)
    off_rate: bool  #: the median spacing is off 20 ms by more than RATE_TOLERANCE
    gaps: np.ndarray  #: indices i where t[i + 1] - t[i] is longer than the period allows
    close: np.ndarray  #: indices i where t[i + 1] - t[i] is shorter than the period allows


def timing_faults(t_ns: np.ndarray) -> TimingFaults:
    """The one rule for timestamps, shared by the data contract and the importers (which word it their way)."""
    t = np.asarray(t_ns, dtype=np.int64)
    dt = np.diff(t)
    period = float(np.median(dt)) if dt.size else float("nan")
    return TimingFaults(dt, np.flatnonzero(dt <= 0), period,
                        bool(dt.size) and abs(period - SAMPLE_PERIOD_NS) > RATE_TOLERANCE * SAMPLE_PERIOD_NS,
                        np.flatnonzero(dt > (1 + RATE_TOLERANCE) * SAMPLE_PERIOD_NS),
                        np.flatnonzero(dt < (1 - RATE_TOLERANCE) * SAMPLE_PERIOD_NS))


class Run:
    """One continuous recording on one robot.

    Parameters
    ----------
    meta : RunMeta
    t_ns : array of int64, shape (n_samples,)
        Sample times, ns from the start of the run.
    channels : mapping of str to array of float64, shape (n_samples,)
        All 11 sensor channels (``schema.SENSOR_NAMES``), and either all or
        none of the truth channels (``schema.TRUTH_NAMES``).
    events : sequence of Event
        Epoch events, in time order.

    Raises
    ------
    ValueError
        If a channel is missing or the arrays do not line up. Problems of
        content (rate, NaN, time order) are reported by :meth:`problems`.
    """

    def __init__(self, meta: RunMeta, t_ns: np.ndarray, channels: Mapping[str, np.ndarray],
                 events: Sequence[Event]):
        t_ns = np.asarray(t_ns)
        if t_ns.ndim != 1 or not np.issubdtype(t_ns.dtype, np.integer):
            raise ValueError(f"t_ns must be a 1-D integer array of nanoseconds, got {t_ns.dtype} "
                             f"with shape {t_ns.shape}")
        missing = [name for name in SENSOR_NAMES if name not in channels]
        if missing:
            raise ValueError(f"missing channel {', '.join(missing)}")
        truth_present = [name for name in TRUTH_NAMES if name in channels]
        if truth_present and len(truth_present) != len(TRUTH_NAMES):
            absent = [name for name in TRUTH_NAMES if name not in channels]
            raise ValueError(f"truth channels are all or none; missing {', '.join(absent)}")
        names = SENSOR_NAMES + (TRUTH_NAMES if truth_present else ())
        data = {}
        for name in names:
            values = np.asarray(channels[name], dtype=np.float64)
            if values.shape != t_ns.shape:
                raise ValueError(f"channel {name} has {values.shape[0] if values.ndim else 0} samples, "
                                 f"t_ns has {t_ns.shape[0]}")
            data[name] = values
        self.meta = meta
        self.t_ns = t_ns.astype(np.int64, copy=False)
        self.channels: dict[str, np.ndarray] = data
        self.events: tuple[Event, ...] = tuple(events)

    # -- shape -------------------------------------------------------------
    @property
    def n_samples(self) -> int:
        return int(self.t_ns.shape[0])

    @property
    def has_truth(self) -> bool:
        return TRUTH_NAMES[0] in self.channels

    @property
    def duration_s(self) -> float:
        """Recorded time in s: number of samples times the sample period."""
        return self.n_samples / SAMPLE_RATE_HZ

    def epoch_starts(self) -> list[Event]:
        return [e for e in self.events if e.kind is EventKind.EPOCH_START]

    # -- tables --------------------------------------------------------------
    def sample_epochs(self) -> np.ndarray:
        """Epoch index of every sample (int32); -1 before the first epoch start."""
        starts = self.epoch_starts()
        if not starts:
            return np.full(self.n_samples, -1, dtype=np.int32)
        start_t = np.array([e.t_ns for e in starts], dtype=np.int64)
        index = np.array([e.epoch for e in starts], dtype=np.int32)
        pos = np.searchsorted(start_t, self.t_ns, side="right") - 1
        return np.where(pos >= 0, index[np.maximum(pos, 0)], -1).astype(np.int32)

    def sample_gait_codes(self, epoch: np.ndarray | None = None) -> tuple[np.ndarray, list[str]]:
        """Per sample, the code of its epoch's gait (-1 before the first epoch), and the gait names."""
        epoch = self.sample_epochs() if epoch is None else epoch
        starts = self.epoch_starts()
        gaits = sorted({e.gait for e in starts})
        # Look-up table from epoch index, shifted by one for the -1 of samples
        # before the first start, to the gait's code.
        lut = np.full(max((e.epoch for e in starts), default=-1) + 2, -1, dtype=np.int32)
        for e in starts:
            lut[e.epoch + 1] = gaits.index(e.gait)
        return lut[epoch + 1], gaits

    def samples(self) -> pd.DataFrame:
        """The samples table: run_id, epoch, t_ns, gait, then every channel."""
        epoch = self.sample_epochs()
        codes, gaits = self.sample_gait_codes(epoch)
        frame = {"run_id": pd.Categorical.from_codes(np.zeros(self.n_samples, np.int32), [self.meta.run_id]),
                 "epoch": epoch, "t_ns": self.t_ns, "gait": pd.Categorical.from_codes(codes, gaits)}
        frame.update(self.channels)
        return pd.DataFrame(frame)

    def epoch_arrays(self, names: Sequence[str]) -> dict[str, np.ndarray]:
        """Per channel, the samples of each epoch as a row: shape (n_epochs, 100).

        Rows follow the epoch starts in time order; an epoch with other than
        100 samples gets a row of NaN.
        """
        starts = self.epoch_starts()
        epoch_of_sample = self.sample_epochs()
        counts = np.bincount(epoch_of_sample[epoch_of_sample >= 0],
                             minlength=max((e.epoch for e in starts), default=-1) + 1)
        first = np.searchsorted(self.t_ns, np.array([e.t_ns for e in starts], dtype=np.int64))
        complete = np.array([counts[e.epoch] == EPOCH_SAMPLES for e in starts], dtype=bool)
        # Samples are in time order, so a complete epoch is the 100 samples from its start.
        index = np.where(complete[:, None], first[:, None] + np.arange(EPOCH_SAMPLES), 0)
        out = {}
        for name in names:
            rows = self.channels[name][index] if self.n_samples else np.full(index.shape, np.nan)
            rows[~complete] = np.nan
            out[name] = rows
        return out

    def epochs(self) -> pd.DataFrame:
        """The epochs table: one row per epoch start, with its gait, its flags and the ground under the robot.

        ``ground_under`` is the ground under most of the epoch's samples and
        ``ground_changed`` says another was under some of them, from the
        GROUND events of a run on a mixed arena; on one ground they are the
        run's ground and False.
        (The value of each epoch is the models' business: :func:`puppy_models.value.epoch_values`.)
        """
        starts = self.epoch_starts()
        epoch_of_sample = self.sample_epochs()
        counts = np.bincount(epoch_of_sample[epoch_of_sample >= 0],
                             minlength=max((e.epoch for e in starts), default=-1) + 1)
        rows = {
            "run_id": [self.meta.run_id] * len(starts),
            "epoch": np.array([e.epoch for e in starts], dtype=np.int32),
            "t_start_ns": np.array([e.t_ns for e in starts], dtype=np.int64),
            "n_samples": np.array([counts[e.epoch] for e in starts], dtype=np.int32),
            "gait": [e.gait for e in starts],
        }
        flagged = {kind: {e.epoch for e in self.events if e.kind is kind} for kind in EPOCH_FLAGS}
        for kind in EPOCH_FLAGS:
            rows[_FLAG_COLUMNS[kind]] = np.array([e.epoch in flagged[kind] for e in starts], dtype=bool)
        under = {e.epoch: e.info for e in self.events if e.kind is EventKind.GROUND}
        rows["ground_under"] = [str(under[e.epoch]["ground"]) if e.epoch in under else self.meta.ground
                                for e in starts]
        rows["ground_changed"] = np.array([bool(under.get(e.epoch, {}).get("changed", False)) for e in starts],
                                          dtype=bool)
        return pd.DataFrame(rows)

    # -- checks ----------------------------------------------------------------
    def problems(self) -> list[str]:
        """Breaches of the data contract, one sentence each; empty if none."""
        found: list[str] = []
        t = self.t_ns
        if self.n_samples == 0:
            return ["the run holds no samples"]
        timing = timing_faults(t)
        dt = timing.dt
        if timing.backwards.size:
            i = int(timing.backwards[0]) + 1
            found.append(f"timestamps go backwards at sample {i} ({int(t[i])} ns after {int(t[i - 1])} ns)")
        elif dt.size:
            if timing.off_rate:
                found.append(f"sample rate is {1e9 / timing.period:.4g} Hz, expected {SAMPLE_RATE_HZ} Hz")
            else:
                if timing.gaps.size:
                    i = int(timing.gaps[0])
                    found.append(f"{timing.gaps.size} gap(s) in the 50 Hz stream, the first of "
                                 f"{dt[i] / 1e9:.3f} s after sample {i} (t = {t[i] / 1e9:.3f} s)")
                if timing.close.size:
                    i = int(timing.close[0]) + 1
                    found.append(f"samples closer than the 50 Hz period at sample {i} "
                                 f"({dt[i - 1] / 1e6:.3f} ms apart)")
        for name in SENSOR_NAMES:
            bad = np.flatnonzero(~np.isfinite(self.channels[name]))
            if bad.size:
                value = self.channels[name][bad[0]]
                found.append(f"{'NaN' if np.isnan(value) else value} in channel {name} at sample {int(bad[0])}"
                             + (f" and {bad.size - 1} more" if bad.size > 1 else ""))
        found += self._event_problems()
        return found

    def _event_problems(self) -> list[str]:
        starts = self.epoch_starts()
        if not starts:
            return ["no epoch_start event: every sample must belong to an epoch"]
        found = []
        if starts[0].t_ns > self.t_ns[0]:
            found.append(f"samples before the first epoch start (t = {starts[0].t_ns} ns)")
        expected = list(range(starts[0].epoch, starts[0].epoch + len(starts)))
        if [e.epoch for e in starts] != expected or starts[0].epoch != 0:
            found.append("epoch_start events are not numbered 0, 1, 2, ... in time order")
        if any(b.t_ns <= a.t_ns for a, b in zip(starts, starts[1:])):
            found.append("epoch_start events go backwards in time")
        if any(not e.gait for e in starts):
            found.append("an epoch_start event has no gait")
        known = {e.epoch for e in starts}
        orphans = sorted({e.epoch for e in self.events if e.epoch not in known})
        if orphans:
            found.append(f"events refer to epochs that never start: {orphans[:5]}")
        return found

