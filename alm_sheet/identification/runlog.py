"""Reader for the run log of ``alm-sheet run`` (SQLite, :mod:`alm_sheet.runlog`) with measured
room temperatures.

One row per hour (``steps``), keyed by the hour start in UTC. Used:

* ``room_temp_measured_f``: the room temperature measured at the *start* of the row's hour (the
  state the hour was planned from); NULL when no reading was usable (``room_temp_source`` then
  says the prediction was used) — such hours are gaps, never filled with the prediction;
* ``t_out_f``: the outdoor temperature of the hour, °F;
* ``power_est_kw``: the power the board delivered for the level it ran that hour (``power_basis`` 'level sent'
  or 'board on its last plan'). Hours whose power is only the thermostat model's estimate
  ('thermostat ...') are left out: fitting the model to its own guess would prove nothing.

Since the log is already hourly, each row becomes one reading at its hour start lasting one hour.
"""

from __future__ import annotations

import datetime as dt
import math
import sqlite3
from pathlib import Path

import numpy as np

from ..errors import InputError
from .readings import Readings, finish

MEASURED = "room_temp_measured_f"
SQLITE_MAGIC = b"SQLite format 3\x00"


def looks_like(head: bytes) -> bool:
    return head.startswith(SQLITE_MAGIC)


def read_run_log(path, source=None) -> Readings:
    """Readings from a run log file (opened read-only; the service may keep running)."""
    path = Path(path)
    source = source or str(path)
    try:
        conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        try:
            cols = [r[1] for r in conn.execute("PRAGMA table_info(steps)")]
            if not cols:
                raise InputError("is an SQLite file without the run log's 'steps' table", where=source)
            if MEASURED not in cols:
                raise InputError(f"this run log has no measured room temperatures (no column {MEASURED}: it was "
                                 f"written by a version of 'alm-sheet run' without state feedback)", where=source)
            rows = conn.execute(f"SELECT rowid, hour_utc, {MEASURED}, t_out_f, power_est_kw, power_basis "
                                f"FROM steps ORDER BY hour_utc").fetchall()
        finally:
            conn.close()
    except sqlite3.DatabaseError as exc:
        raise InputError(f"cannot be read as a run log (SQLite: {exc})", where=source) from None
    if not rows:
        raise InputError("the run log has no hours yet", where=source)
    times, temp, t_out, power, lines = [], [], [], [], []
    skipped = 0
    for k, (rowid, hour_utc, measured, tout, p, basis) in enumerate(rows, start=1):
        where = f"{source}: steps row {rowid}"
        try:
            when = dt.datetime.fromisoformat(hour_utc)
        except (TypeError, ValueError):
            raise InputError(f"hour_utc {hour_utc!r} is not an ISO time", where=where) from None
        if when.tzinfo is None:
            raise InputError(f"hour_utc {hour_utc!r} has no UTC offset", where=where)
        measured_ok = basis is None or not str(basis).startswith("thermostat")
        if not measured_ok:
            skipped += 1
        times.append(when.timestamp())
        temp.append(_real(measured))
        t_out.append(_real(tout))
        power.append(_real(p) if measured_ok else math.nan)
        lines.append(rowid)
    notes = []
    if skipped:
        notes.append(f"{source}: {skipped} hours with only the thermostat model's power estimate left out")
    readings = Readings(source=source, time_s=np.array(times), temp_f=np.array(temp, dtype=float),
                        t_out_f=np.array(t_out, dtype=float), power_kw=np.array(power, dtype=float),
                        line=np.array(lines, dtype=np.int64), notes=notes, row_word="steps row")
    if np.all(np.isnan(readings.temp_f)):
        raise InputError(f"no hour of the run log has a measured room temperature ({MEASURED} is empty)",
                         where=source)
    return finish(readings)


def _real(value):
    if value is None or isinstance(value, (bytes, str)):
        try:
            return float(value) if value is not None and str(value).strip() else math.nan
        except ValueError:
            return math.nan
    return float(value)
