"""Hourly outdoor temperature from the tidy weather CSV of ``samples/weather``.

Format (one row per station and hour)::

    timestamp,station,temp_F,temp_C,...,source
    2023-08-15T00:00:00-05:00,KIAH,84,28.89,...,EIA(NOAA)

``timestamp`` is the hour start, ISO 8601 local time *with* UTC offset. Only ``timestamp``,
``station`` and ``temp_F`` are required; other columns are carried as metadata.
"""

from __future__ import annotations

import datetime as dt
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from .csvtext import csv_rows
from .errors import InputError
from .tidy import parse_interval_start

REQUIRED = ("timestamp", "station", "temp_F")
UTC = dt.timezone.utc


@dataclass
class WeatherSeries:
    """Hourly temperatures of one station.

    Attributes
    ----------
    hour_start : list of datetime
        Hour starts, timezone-aware, sorted, unique.
    temp_f : numpy.ndarray
        Outdoor temperature, °F, one per hour start.
    station : str
    path : str
        The file read.
    sources : list of str
        The distinct ``source`` values of the rows used.
    """

    hour_start: list
    temp_f: np.ndarray
    station: str
    path: str
    sources: list = field(default_factory=list)

    def by_utc(self) -> dict:
        """{UTC hour start: °F}: what callers use to align temperatures with prices."""
        return {h.astimezone(UTC): float(t) for h, t in zip(self.hour_start, self.temp_f)}


def read_weather(path, station: Optional[str] = None) -> WeatherSeries:
    """Read the tidy weather CSV; ``station`` is needed when the file holds several.

    Raises :class:`InputError` naming the file and line for a malformed row, an unknown
    station, or the same hour given twice with different temperatures.
    """
    path = Path(path)
    reader, header = csv_rows(path)
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise InputError(f"the header lacks {', '.join(missing)} (expected timestamp,station,temp_F,...)",
                         where=f"{path}, line 1")
    i_ts, i_st, i_t = (header.index(c) for c in REQUIRED)
    i_src = header.index("source") if "source" in header else None
    rows = {}  # station -> {utc: (aware start, °F, line)}
    sources = {}
    for lineno, row in enumerate(reader, start=2):
        if not row or not "".join(row).strip():
            continue
        where = f"{path}, line {lineno}"
        if len(row) < len(header):
            raise InputError(f"expected {len(header)} fields, found {len(row)}", where=where)
        st = row[i_st].strip()
        if station is not None and st != station:
            continue
        start = parse_interval_start(row[i_ts], where)
        try:
            temp = float(row[i_t])
        except ValueError:
            raise InputError(f"temp_F {row[i_t]!r} is not a number", where=where) from None
        if not math.isfinite(temp):
            raise InputError(f"temp_F {row[i_t]!r} is not a finite number", where=where)
        utc = start.astimezone(UTC)
        per = rows.setdefault(st, {})
        if utc in per and per[utc][1] != temp:
            raise InputError(f"hour {start.isoformat()} of station {st} appears twice with different temperatures "
                             f"(first on line {per[utc][2]})", where=where)
        per[utc] = (start, temp, lineno)
        if i_src is not None:
            sources.setdefault(st, set()).add(row[i_src].strip())
    if station is None:
        if len(rows) > 1:
            raise InputError(f"holds several stations ({', '.join(sorted(rows))}); choose one (--station)",
                             where=str(path))
        if not rows:
            raise InputError("has no temperature rows", where=str(path))
        station = next(iter(rows))
    elif station not in rows:
        raise InputError(f"has no rows for station {station!r}", where=str(path))
    per = rows[station]
    keys = sorted(per)
    return WeatherSeries([per[k][0] for k in keys], np.array([per[k][1] for k in keys], dtype=float), station,
                         str(path), sorted(sources.get(station, ())))
