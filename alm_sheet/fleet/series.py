"""Prices and outdoor temperature per (location, station) on the fleet's hour grid.

Each distinct (location, station) of the fleet is loaded once in the client with
:func:`alm_sheet.backtest.load_season` (the same alignment as ``alm-sheet backtest``: local
midnight of ``start``, ``days`` days of real hours, DA/temperature gaps of ≤ ``max_gap_h`` hours
interpolated, RT gaps left as NaN for the MPC to fill). A chunk of homes carries only the series
of its own locations (a few kB per location-day), so tasks need no shared state.

All locations of one fleet must share one hour grid (the same UTC hours): the aggregate load is
a sum hour by hour. A location whose grid differs (another time zone) fails its homes.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..errors import InputError
from ..mpc import calendar
from ..settings import Settings


@dataclass(frozen=True)
class LocationSeries:
    """Hourly data of one location: prices $/MWh, temperature °F, one entry per hour."""

    location: str
    station: str
    hour_start: tuple  # aware local datetimes (with the UTC offset of the price file)
    price_da: np.ndarray
    price_rt: np.ndarray  # NaN where the files have no RT hour
    t_out_f: np.ndarray
    day: np.ndarray  # day index 0.. per hour (calendar days, local)

    @property
    def n_hours(self) -> int:
        return len(self.price_da)

    @property
    def naive_hour_start(self) -> list:
        return [h.replace(tzinfo=None) for h in self.hour_start]

    def grid_key(self):
        return tuple(h.astimezone(dt.timezone.utc) for h in (self.hour_start[0], self.hour_start[-1])) + (self.n_hours,)


def check_period(start, days, timezone=None):
    """The fleet's --start/--days/--timezone, checked before any file is read (InputError
    naming the option): start YYYY-MM-DD, days 1..366, a known IANA zone."""
    from ..backtest import _parse_date
    from ..settings import MAX_HOURS

    _parse_date(start)
    if not isinstance(days, int) or not 1 <= days <= MAX_HOURS // 24:
        raise InputError(f"days must be 1..{MAX_HOURS // 24}, got {days}", where="--days")
    if timezone:
        from zoneinfo import ZoneInfo

        try:
            ZoneInfo(timezone)
        except (ValueError, KeyError, OSError):
            raise InputError(f"time zone {timezone!r} is not known (use e.g. America/Chicago)",
                             where="--timezone") from None


def load_location(price_paths, weather_path, location: str, station: Optional[str], start, days: int,
                  timezone: Optional[str] = None, max_gap_h: int = 3) -> LocationSeries:
    """One location's series (InputError naming the file when the data are missing)."""
    from ..backtest import load_season

    season = load_season(price_paths, weather_path, location, start, days, Settings(), station, timezone, max_gap_h)
    hourly = season.hourly
    tz = _zone(price_paths, location, timezone, hourly.hour_start)
    aware = tuple(_aware(h, tz) for h in hourly.hour_start)
    day, _ = calendar(list(hourly.hour_start))
    return LocationSeries(location, season.station, aware, np.asarray(hourly.price_da, dtype=float),
                          np.asarray(hourly.price_rt, dtype=float), np.asarray(hourly.t_out_f, dtype=float), day)


def _zone(price_paths, location, timezone, naive_starts):
    """The zone of the grid: --timezone, else the UTC offset of the price file (as load_season)."""
    from zoneinfo import ZoneInfo

    if timezone:
        return ZoneInfo(timezone)
    from ..backtest import _first_offset

    paths = [price_paths] if isinstance(price_paths, str) else list(price_paths)
    return _first_offset(paths, location) or dt.timezone.utc


def _aware(naive, tz):
    return naive.replace(tzinfo=tz)


def load_fleet_series(homes, price_paths, weather_path, start, days, timezone=None, max_gap_h=3):
    """{(location, station or None): LocationSeries} for the homes' locations, and
    {(location, station or None): error message} for those that could not be loaded or whose hour
    grid differs from the fleet's (the grid of the location of the first home that loads)."""
    series, errors, grid = {}, {}, None
    for home in homes:
        key = (home.location, home.station)
        if key in series or key in errors:
            continue
        try:
            s = load_location(price_paths, weather_path, home.location, home.station, start, days, timezone, max_gap_h)
        except InputError as exc:
            errors[key] = str(exc)
            continue
        if grid is None:
            grid = s.grid_key()
        elif s.grid_key() != grid:
            errors[key] = (f"the hours of {home.location} ({s.hour_start[0].isoformat()}, {s.n_hours} h) differ from "
                           f"the fleet's ({grid[0].isoformat()} UTC, {grid[2]} h): one fleet is one time zone")
            continue
        series[key] = s
    return series, errors
