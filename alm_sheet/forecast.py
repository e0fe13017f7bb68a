"""Outdoor temperature forecasts for the receding-horizon loop: what the controller may know.

Three kinds, chosen with ``--forecast`` of ``mpc`` and ``backtest``:

- ``perfect``: the observed temperature of every window hour (a perfect weather forecast; an
  optimistic bound, what the loop did before);
- ``persistence`` (default): hour t+k of the window solved at hour t takes the observed
  temperature of the same clock hour of the day before, Tout(t+k−24·⌈k/24⌉) for k ≥ 1; hour t
  itself is the observation of the current hour. Where the day before is not in the table (the
  first day), the current hour's observation is held;
- a FILE of issued forecasts (:func:`read_issued_forecasts`): each window hour takes the newest
  forecast *issued* at or before the window's start for that hour; hours no forecast covers
  take the persistence value (counted in ``fallback_hours``).

The plant (the room) always sees the observed temperature. Pure numpy apart from the CSV reader.

Issued-forecast CSV (tidy, one row per issue and target hour)::

    issued,timestamp,temp_f[,station]
    2023-08-01T06:00:00-05:00,2023-08-01T07:00:00-05:00,84.2,KIAH

``issued`` and ``timestamp`` (the target hour's start) are ISO 8601 with a UTC offset; ``temp_f``
in °F; ``station`` optional (give ``--station`` when the file holds several).
"""

from __future__ import annotations

import bisect
import csv
import datetime as dt
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError

FORECAST_KINDS = ("perfect", "persistence")
MAX_ISSUE_AGE = dt.timedelta(days=3)  # an issue older than this at the window's start is not used
UTC = dt.timezone.utc


def persistence_index(t: int, horizon_h: int) -> np.ndarray:
    """Row indices (≤ t) whose observation forecasts hours t..t+H−1: the same clock hour of the
    day before (24·⌈k/24⌉ rows back), the current hour t for itself and where that is before row 0."""
    k = np.arange(horizon_h)
    back = 24 * np.ceil(k / 24.0).astype(int)
    j = t + k - back
    return np.where((k == 0) | (j < 0), t, j)


@dataclass
class PerfectForecast:
    name: str = "perfect"
    fallback_hours: int = 0

    def window(self, t, perfect_window, t_out_f):
        return perfect_window


@dataclass
class PersistenceForecast:
    name: str = "persistence"
    fallback_hours: int = 0

    def window(self, t, perfect_window, t_out_f):
        return np.asarray(t_out_f, dtype=float)[persistence_index(t, len(perfect_window))]


@dataclass
class IssuedForecasts:
    """Forecasts read from a file: ``issues`` sorted UTC issue times, ``by_issue[i]`` {UTC target: °F}."""

    path: str
    issues: list
    by_issue: list
    not_ahead: int = 0  # rows whose target hour does not start after their issue: never used
    first_not_ahead: int = 0  # the line of the first such row

    def bind(self, hours_utc) -> "FileForecast":
        return FileForecast(self, [h.astimezone(UTC) for h in hours_utc])


@dataclass
class FileForecast:
    source: IssuedForecasts
    hours_utc: list
    name: str = "file"
    fallback_hours: int = 0
    issued_used: set = field(default_factory=set)

    def window(self, t, perfect_window, t_out_f):
        out = PersistenceForecast().window(t, perfect_window, t_out_f)
        src = self.source
        start = self.hours_utc[t]
        i = bisect.bisect_right(src.issues, start)  # issues at or before the window's start
        if i == 0:
            self.fallback_hours += len(out) - 1
            return out
        oldest = start - MAX_ISSUE_AGE
        for k in range(1, len(out)):
            target = start + dt.timedelta(hours=k)
            found = False
            for j in range(i - 1, -1, -1):  # the newest issue that covers the hour
                if src.issues[j] < oldest:
                    break  # issues older than that are not a forecast any more
                value = src.by_issue[j].get(target)
                if value is not None:
                    out[k], found = value, True
                    self.issued_used.add(j)
                    break
            if not found:
                self.fallback_hours += 1
        return out


def _when(text, path, line, column):
    try:
        when = dt.datetime.fromisoformat(str(text).strip().replace("Z", "+00:00"))
    except ValueError:
        raise InputError(f"{column} {text!r} is not an ISO 8601 date-time", where=f"{path}:{line}") from None
    if when.tzinfo is None:
        raise InputError(f"{column} {text!r} has no UTC offset (e.g. 2023-08-01T06:00:00-05:00)",
                         where=f"{path}:{line}")
    return when.astimezone(UTC)


def read_issued_forecasts(path, station=None) -> IssuedForecasts:
    """Read the issued-forecast CSV of the module doc; InputError with file and line on bad rows."""
    path = Path(path)
    if not path.is_file():
        raise InputError("no such forecast file", where=str(path))
    by = {}
    with open(path, newline="", encoding="utf-8-sig") as fh:
        reader = csv.DictReader(fh)
        need = {"issued", "timestamp", "temp_f"}
        missing = need - set(reader.fieldnames or ())
        if missing:
            raise InputError(f"forecast file needs the columns issued, timestamp, temp_f (missing: "
                             f"{', '.join(sorted(missing))})", where=f"{path}:1")
        stations = set()
        not_ahead, first_not_ahead = 0, 0
        for line, row in enumerate(reader, start=2):
            st = (row.get("station") or "").strip()
            if station is not None and st and st != station:
                continue
            stations.add(st)
            issued = _when(row["issued"], path, line, "issued")
            target = _when(row["timestamp"], path, line, "timestamp")
            try:
                temp = float(row["temp_f"])
            except (TypeError, ValueError):
                raise InputError(f"temp_f {row['temp_f']!r} is not a number", where=f"{path}:{line}") from None
            if not -80.0 <= temp <= 140.0:
                raise InputError(f"temp_f {temp:g} °F is not a plausible outdoor temperature", where=f"{path}:{line}")
            if target <= issued:  # a window's own hour is observed: a forecast of it is never used
                not_ahead += 1
                first_not_ahead = first_not_ahead or line
            by.setdefault(issued, {})[target] = temp
    if station is None and len(stations - {""}) > 1:
        raise InputError(f"forecast file holds several stations ({', '.join(sorted(stations))}); give --station",
                         where=str(path))
    if not by:
        raise InputError("forecast file has no rows" + (f" for station {station}" if station else ""),
                         where=str(path))
    issues = sorted(by)
    return IssuedForecasts(str(path), issues, [by[i] for i in issues], not_ahead, first_not_ahead)


def make_forecast(kind, hours_utc=None, station=None):
    """A forecast object from ``--forecast`` (perfect, persistence or a file path)."""
    if kind in (None, "perfect"):
        return PerfectForecast()
    if kind == "persistence":
        return PersistenceForecast()
    if hasattr(kind, "window"):
        return kind
    if hours_utc is None:
        raise InputError("a forecast file needs hour starts with a date and a time zone (the Inputs timezone)",
                         where="--forecast")
    return read_issued_forecasts(kind, station).bind(hours_utc)
