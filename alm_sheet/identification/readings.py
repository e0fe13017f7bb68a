"""What every log reader returns, and the checks shared by all of them.

A reader (one module per source: :mod:`.tidy`, :mod:`.ecobee`, :mod:`.runlog`) turns a file into
:class:`Readings`: arrays with one entry per row (time in UTC seconds, room and outdoor
temperature in °F, AC power in kW; NaN = not reported) and the file line of each row. A file
that cannot be used raises :class:`~alm_sheet.errors.InputError` naming the file and line;
an implausible value is dropped (NaN) and reported in ``notes`` with its line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import InputError
from .hourly import row_durations_s

STEP_RANGE_S = (60.0, 3600.0)  # rows 1 to 60 min apart
# Plausible ranges; outside them a reading is a sensor fault or a typo.
ROOM_RANGE_F = (40.0, 110.0)
OUTDOOR_RANGE_F = (-60.0, 140.0)
MAX_POWER_KW = 100.0  # a residential AC draws a few kW
MAX_NOTES = 5  # implausible rows listed one by one, the rest counted


@dataclass
class Readings:
    """Rows of one log, sorted by time. ``line`` are 1-based file lines (for rows of a database:
    the row number); ``notes`` are warnings for the user (implausible rows with their lines)."""

    source: str
    time_s: np.ndarray
    temp_f: np.ndarray
    t_out_f: np.ndarray
    power_kw: np.ndarray
    line: np.ndarray
    step_s: float = 0.0
    dur_s: np.ndarray = None
    notes: list = field(default_factory=list)
    row_word: str = "line"  # how messages name a row: 'line' of a file, 'steps row' of a database

    @property
    def n_rows(self):
        return len(self.time_s)


def number(text, where, what):
    """A float from a CSV cell; '' is missing (NaN); text that is not a number is exit 2."""
    text = text.strip()
    if not text:
        return math.nan
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{what} {text[:30]!r} is not a number", where=where) from None
    if not math.isfinite(value):
        raise InputError(f"{what} {text!r} is not a finite number", where=where)
    return value


def finish(readings: Readings, runtime_s=None, rated_kw=None) -> Readings:
    """Check the order and spacing of the rows, set the step and row durations, drop and report
    implausible values. Raises InputError (file and line) for a file that cannot be used.

    ``runtime_s``: seconds of compressor cooling per row (instead of a power reading); the power
    is then ``rated_kw · runtime_s / row duration`` (kW), the mean over the row."""
    r = readings
    if r.n_rows == 0:
        raise InputError("holds no data rows", where=r.source)
    diffs = np.diff(r.time_s)
    bad = np.flatnonzero(diffs <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        what = "repeats the time of" if diffs[bad[0]] == 0 else "is earlier than"
        raise InputError(f"the row's time {what} the row before ({r.row_word} {int(r.line[i - 1])}); rows must be "
                         f"in time order, each time once", where=f"{r.source}: {r.row_word} {int(r.line[i])}")
    if r.n_rows >= 2:
        step = float(np.median(diffs))
        if not STEP_RANGE_S[0] - 1e-6 <= step <= STEP_RANGE_S[1] + 1e-6:
            raise InputError(f"rows are {step / 60:g} min apart; fit reads logs with rows 1 to 60 min apart",
                             where=f"{r.source}: {r.row_word} {int(r.line[1])}")
    else:
        step = STEP_RANGE_S[1]
    r = replace(r, step_s=step, dur_s=row_durations_s(r.time_s, step), notes=list(r.notes))
    if runtime_s is not None:
        runtime_s = np.asarray(runtime_s, dtype=float)
        # A row may report up to its own length (a few seconds of clock slack allowed).
        _screen(r, runtime_s, (0.0, None), "cooling runtime", "s", upper=r.dur_s + 5.0)
        r.power_kw = rated_kw * np.minimum(runtime_s, r.dur_s) / r.dur_s
    _check_fahrenheit(r, r.temp_f, "room")
    _screen(r, r.temp_f, ROOM_RANGE_F, "room temperature", "°F")
    _screen(r, r.t_out_f, OUTDOOR_RANGE_F, "outdoor temperature", "°F")
    _screen(r, r.power_kw, (0.0, MAX_POWER_KW), "AC power", "kW")
    return r


def _check_fahrenheit(r: Readings, values, what):
    """A log in °C would have every room reading 'implausible': say what is wrong instead."""
    finite = values[np.isfinite(values)]
    if finite.size and 5.0 <= float(np.median(finite)) <= 35.0:
        first = int(r.line[np.flatnonzero(np.isfinite(values))[0]])
        raise InputError(f"the {what} temperatures look like °C (median {float(np.median(finite)):.1f}); fit reads "
                         f"°F (°F = °C × 9/5 + 32)", where=f"{r.source}: {r.row_word} {first}")


def _screen(r: Readings, values, bounds, what, unit, upper=None):
    lo, hi = bounds
    limit = upper if upper is not None else hi
    with np.errstate(invalid="ignore"):
        out = np.flatnonzero((values < lo) | (values > limit))
    for i in out[:MAX_NOTES]:
        top = f"{np.broadcast_to(limit, values.shape)[i]:g}"
        r.notes.append(f"{r.source}: {r.row_word} {int(r.line[i])}: {what} {values[i]:g} {unit} is implausible "
                       f"(outside {lo:g}..{top} {unit}); reading left out")
    if out.size > MAX_NOTES:
        r.notes.append(f"{r.source}: {out.size - MAX_NOTES} more rows with an implausible {what} left out")
    values[out] = np.nan


def combine(parts) -> Readings:
    """One time-ordered set of readings from several logs; logs may not overlap in time."""
    parts = sorted(parts, key=lambda p: p.time_s[0])
    for prev, nxt in zip(parts, parts[1:]):
        if nxt.time_s[0] <= prev.time_s[-1]:
            raise InputError(f"overlaps {prev.source} in time (its rows run to {prev.row_word} "
                             f"{int(prev.line[-1])}); give logs that follow each other",
                             where=f"{nxt.source}: {nxt.row_word} {int(nxt.line[0])}")
    if len(parts) == 1:
        return parts[0]
    cat = lambda name: np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
    return Readings(source=", ".join(p.source for p in parts), time_s=cat("time_s"), temp_f=cat("temp_f"),
                    t_out_f=cat("t_out_f"), power_kw=cat("power_kw"), line=cat("line"),
                    step_s=max(p.step_s for p in parts), dur_s=cat("dur_s"),
                    notes=[n for p in parts for n in p.notes])
