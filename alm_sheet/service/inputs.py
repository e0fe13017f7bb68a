"""What a step reads from the world: published prices (an ISO or a tidy file) and the outdoor
temperature of an hour (weather file, settings profile or constant)."""

from __future__ import annotations

import bisect
import datetime as dt
from pathlib import Path
from typing import Optional

import numpy as np

from ..errors import InputError
from .clock import HOUR, hour_floor


def published(market: str, hour: dt.datetime, now: dt.datetime, tz, da_publish_hour: Optional[int]) -> bool:
    """Is the price of ``hour`` in ``market`` public at ``now``? RT once the hour has ended;
    DA for today and earlier, and for tomorrow from ``da_publish_hour`` (None: always)."""
    if market == "RT":
        return hour + HOUR <= now
    if da_publish_hour is None:
        return True
    day = hour.astimezone(tz).date()
    local = now.astimezone(tz)
    return day <= local.date() or (day == local.date() + dt.timedelta(days=1) and local.hour >= da_publish_hour)


class IsoPrices:
    """Prices from an ISO through :func:`alm_sheet.prices.get_prices` (with its cache)."""

    def __init__(self, iso, location, da_publish_hour=14, offline=False):
        from ..prices.fetch import source_module

        self.module = source_module(iso)
        self.iso = self.module.NAME
        self.location = location
        self.tz = self.module.TIMEZONE
        self.da_publish_hour = da_publish_hour
        self.offline = offline

    def describe(self):
        return f"{self.module.LABEL} {self.location}"

    def fetch(self, now: dt.datetime):
        """{market: {aware hour: $/MWh}} of what is published at ``now``; PriceSourceError on
        a failed download. Today's RT is downloaded again every hour (it grows)."""
        from ..prices import get_prices

        local = now.astimezone(self.tz)
        today = local.date()
        out = {"DA": {}, "RT": {}}
        days = [today]
        if self.da_publish_hour is None or local.hour >= self.da_publish_hour:
            days.append(today + dt.timedelta(days=1))
        for day in days:
            table = get_prices(self.iso, self.location, day, markets=("DA",), offline=self.offline)
            out["DA"].update(dict(zip(*table.series("DA", self.location))))
        rt_day = (now - HOUR).astimezone(self.tz).date()  # the day of the hour just cleared
        table = get_prices(self.iso, self.location, rt_day, markets=("RT",), partial=True,
                           refresh=not self.offline, offline=self.offline)
        out["RT"].update(dict(zip(*table.series("RT", self.location))))
        return _only_published(out, now, self.tz, self.da_publish_hour)


class FilePrices:
    """Prices from a local tidy CSV (DA and RT rows), read again only when the file changes
    (its size, modification time or inode: a season file is megabytes, a step every hour).
    Each step takes the hours from a week before to a day after its window: the log keeps
    what it needs (fallback, settling), not the whole season every hour."""

    LOOKBACK = dt.timedelta(days=7)

    def __init__(self, path, location, tz, da_publish_hour=14, horizon_h=24):
        self.path = Path(path)
        self.location = location
        self.tz = tz
        self.da_publish_hour = da_publish_hour
        self.horizon_h = horizon_h
        self.iso = "file"
        self.reads = 0  # times the file was parsed
        self._stamp = None
        self._series = None
        self._hours = {}  # market: sorted UTC hours
        self._days = []  # sorted local dates with any price

    def describe(self):
        return f"{self.path.name} {self.location}"

    def series(self):
        """{market: {UTC hour: $/MWh}} of the whole file (parsed again only when it changed)."""
        from ..prices import read_prices

        try:
            st = self.path.stat()
            stamp = (st.st_mtime_ns, st.st_size, st.st_ino)
        except OSError:
            stamp = None  # let read_prices name the problem
        if stamp is None or stamp != self._stamp:
            table = read_prices(self.path, location=self.location)
            self.reads += 1
            out = {}
            for market in ("DA", "RT"):
                out[market] = {}
                if market in table.markets():
                    out[market] = {hour_floor(h): float(p) for h, p in zip(*table.series(market, self.location))
                                   if np.isfinite(p)}
            self._hours = {m: sorted(v) for m, v in out.items()}
            self._days = sorted({h.astimezone(self.tz).date() for v in out.values() for h in v})
            self._series, self._stamp = out, stamp
        return self._series

    def stale(self, now: dt.datetime) -> Optional[str]:
        """Why the file cannot price the window starting at ``now`` (no price on any of its
        local days, from the hour just cleared to the window's end), or None."""
        self.series()
        hour = hour_floor(now)
        first_day = (hour - HOUR).astimezone(self.tz).date()
        last_day = (hour + (self.horizon_h - 1) * HOUR).astimezone(self.tz).date()
        days = self._days
        i = bisect.bisect_left(days, first_day)
        if i < len(days) and days[i] <= last_day:
            return None
        span = f"it has {days[0]} to {days[-1]}" if days else "it has no price"
        replay = f" {days[0]}T01:00" if days else " DATE"
        return (f"no {self.location} price for {first_day}..{last_day} ({self.tz}); {span}: plans would rest "
                f"on old prices. Give a current file, or replay it with --clock sim --start{replay}")

    def fetch(self, now: dt.datetime):
        from ..prices import PriceSourceError

        problem = self.stale(now)
        if problem:
            raise PriceSourceError(f"{self.path}: {problem}")
        series = self.series()
        hour = hour_floor(now)
        lo, hi = hour - self.LOOKBACK, hour + (self.horizon_h + 24) * HOUR
        near = {}
        for market, hours in self._hours.items():
            keep = hours[bisect.bisect_left(hours, lo):bisect.bisect_left(hours, hi)]
            near[market] = {h: series[market][h] for h in keep}
        return _only_published(near, now, self.tz, self.da_publish_hour)


def _only_published(prices, now, tz, da_publish_hour):
    return {m: {hour_floor(h): float(p) for h, p in series.items()
                if np.isfinite(p) and published(m, hour_floor(h), now, tz, da_publish_hour)}
            for m, series in prices.items()}


class Outdoor:
    """Outdoor temperature of an hour: a weather series (by hour; a missing hour repeats the
    same hour of the last day before it that the series has, or of its first day when the
    series starts later), else a per-hour profile of the settings workbook (its date-times,
    else its hour of day), else a constant."""

    def __init__(self, tz, constant_f=None, weather=None, profile=None, profile_hod=None, label=""):
        self.tz = tz
        self.constant_f = constant_f
        self.weather = {hour_floor(h): float(t) for h, t in zip(weather.hour_start, weather.temp_f)} \
            if weather is not None else {}
        # Hours of the series by their hour of the (UTC) day, sorted: a missing hour is found by bisection.
        self._hours = sorted(self.weather)
        self._by_hod = {}
        for h in self._hours:
            self._by_hod.setdefault(h.hour, []).append(h)
        self.profile = profile or {}
        self.profile_hod = profile_hod or {}
        self.label = label
        if constant_f is None and not self.weather and not self.profile and not self.profile_hod:
            raise InputError("no outdoor temperature: give --t-out F or --weather FILE, or fill the t_out_f "
                             "column of the settings workbook", where="--t-out")

    def at(self, hour: dt.datetime) -> float:
        """°F at the hour starting at ``hour`` (aware)."""
        hour = hour_floor(hour)
        if self.weather:
            if hour in self.weather:
                return self.weather[hour]
            # 24 h apart in UTC is the same sun time, also across a DST change; a series that
            # never has this hour of the day gives its last hour before (its first, if none).
            same = self._by_hod.get(hour.hour) or self._hours
            i = bisect.bisect_left(same, hour)
            return self.weather[same[i - 1] if i > 0 else same[0]]
        if self.constant_f is not None:
            return float(self.constant_f)
        local = hour.astimezone(self.tz).replace(tzinfo=None)
        if local in self.profile:
            return self.profile[local]
        if local.hour in self.profile_hod:
            return self.profile_hod[local.hour]
        values = list(self.profile_hod.values()) or list(self.profile.values())
        return float(np.mean(values))
