"""Reader for a tidy logger CSV (any step from 1 to 60 min).

Columns (header names, any order, other columns ignored)::

    timestamp      ISO 8601 with its UTC offset, the start of the row's interval
                   (2023-08-15T14:05:00-05:00)
    t_in_f         room temperature reading at that time, °F
    t_out_f        outdoor temperature, °F
    ac_power_kw    mean AC power over the row's interval, kW          — or —
    cool_runtime_s seconds the compressor cooled during the interval (needs the rated power)

An empty cell is a missing reading. This is the project's tidy-file convention
(:func:`alm_sheet.tidy.parse_interval_start`).
"""

from __future__ import annotations

import csv
import io
import math

import numpy as np

from ..errors import InputError
from ..tidy import parse_interval_start
from .readings import Readings, finish, number

REQUIRED = ("timestamp", "t_in_f", "t_out_f")
POWER_COLUMNS = ("ac_power_kw", "cool_runtime_s")


def looks_like(first_line: str) -> bool:
    """True when the first line is a tidy header (names a ``timestamp`` column)."""
    return "timestamp" in [c.strip().lower() for c in first_line.split(",")]


def read_tidy_csv(text: str, source: str, rated_kw=None) -> Readings:
    """Readings from the text of a tidy CSV; ``source`` names the file in messages."""
    reader = csv.reader(io.StringIO(text))
    try:
        header = next(reader)
    except StopIteration:
        raise InputError("is empty", where=source) from None
    names = [h.strip().lower() for h in header]
    missing = [c for c in REQUIRED if c not in names]
    if missing:
        raise InputError(f"the header has no column {', '.join(missing)} (needs timestamp, t_in_f, t_out_f and "
                         f"ac_power_kw or cool_runtime_s)", where=f"{source}: line 1")
    power_col = next((c for c in POWER_COLUMNS if c in names), None)
    if power_col is None:
        raise InputError("the header has neither ac_power_kw nor cool_runtime_s (one of them is needed)",
                         where=f"{source}: line 1")
    if power_col == "cool_runtime_s" and rated_kw is None:
        raise InputError("the log gives cool_runtime_s (seconds of cooling): give the unit's power with "
                         "--rated-kw KW", where=f"{source}: line 1")
    i_ts, i_in, i_out, i_p = (names.index(c) for c in ("timestamp", "t_in_f", "t_out_f", power_col))
    width = max(i_ts, i_in, i_out, i_p) + 1
    times, t_in, t_out, power, lines = [], [], [], [], []
    for row in reader:
        line = reader.line_num
        if not any(cell.strip() for cell in row):
            continue  # a blank line
        where = f"{source}: line {line}"
        if len(row) < width:
            raise InputError(f"the row has {len(row)} fields, the header {len(header)}", where=where)
        times.append(parse_interval_start(row[i_ts], where).timestamp())
        t_in.append(number(row[i_in], where, "t_in_f"))
        t_out.append(number(row[i_out], where, "t_out_f"))
        power.append(number(row[i_p], where, power_col))
        lines.append(line)
    nan = np.full(len(times), math.nan)
    readings = Readings(source=source, time_s=np.array(times, dtype=float), temp_f=np.array(t_in, dtype=float),
                        t_out_f=np.array(t_out, dtype=float),
                        power_kw=np.array(power, dtype=float) if power_col == "ac_power_kw" else nan,
                        line=np.array(lines, dtype=np.int64))
    if power_col == "cool_runtime_s":
        return finish(readings, runtime_s=np.array(power, dtype=float), rated_kw=rated_kw)
    readings = finish(readings)
    if rated_kw is not None:
        readings.notes.append(f"{source} gives ac_power_kw: --rated-kw {rated_kw:g} does not scale it "
                              f"(it is only written as the workbook's p_max_kw)")
    return readings
