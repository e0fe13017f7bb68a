"""What a step reads from the world: published prices (an ISO or a tidy file) and the outdoor
temperature of an hour (weather file, settings profile or constant)."""

from __future__ import annotations

import bisect
import datetime as dt
from dataclasses import dataclass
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


# ------------------------------------------------------------------------------- room temperature

ROOM_PLAUSIBLE_F = (40.0, 110.0)  # a reading outside is a broken or unplugged sensor, not a room
ROOM_COLUMNS = ("temp_f", "t_in_f", "room_temp_f")  # accepted names of the reading's column


@dataclass(frozen=True)
class RoomReading:
    """A room temperature reading: °F, when it was taken (aware UTC), where it came from."""

    temp_f: float
    taken: dt.datetime
    source: str  # "board", "file" or "command"


class RoomReadError(Exception):
    """The source gave no usable reading (the message says why); the model's prediction is used."""


class FileRoomTemp:
    """Readings from a tidy CSV that a logger appends to: ``timestamp`` (ISO 8601 with offset)
    and ``temp_f`` (or ``t_in_f``). The newest reading at or before ``now`` is used; rows with an
    empty reading are skipped (a sensor that dropped out), unreadable rows are reported. The file
    is parsed again only when it changed."""

    source = "file"

    def __init__(self, path):
        self.path = Path(path)
        self._stamp = None
        self._rows = []  # sorted (UTC time, °F)
        self._bad = []  # line numbers that could not be read

    def describe(self):
        return str(self.path)

    def check(self):
        """Refuse at start (InputError, exit 2) a file that exists but can never give a reading (a
        header without timestamp and temp_f); a file not there yet stays an hourly fallback."""
        from ..errors import InputError

        try:
            self._load()
        except RoomReadError as exc:
            if self.path.exists():
                raise InputError(str(exc).removeprefix(f"{self.path}:1: "), where=f"{self.path}: line 1") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"cannot be read as a CSV ({exc})", where=str(self.path)) from None
        return self

    def _load(self):
        import csv

        try:
            st = self.path.stat()
        except OSError as exc:
            raise RoomReadError(f"{self.path}: {exc.strerror or exc}") from None
        stamp = (st.st_mtime_ns, st.st_size, st.st_ino)
        if stamp == self._stamp:
            return
        rows, bad = [], []
        with open(self.path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.DictReader(fh)
            column = next((c for c in ROOM_COLUMNS if c in (reader.fieldnames or ())), None)
            if "timestamp" not in (reader.fieldnames or ()) or column is None:
                raise RoomReadError(f"{self.path}:1: needs the columns timestamp and temp_f")
            for line, row in enumerate(reader, start=2):
                text = (row.get(column) or "").strip()
                if not text:
                    continue  # no reading this time
                try:
                    when = dt.datetime.fromisoformat((row.get("timestamp") or "").strip().replace("Z", "+00:00"))
                    if when.tzinfo is None:
                        raise ValueError("no UTC offset")
                    rows.append((when.astimezone(dt.timezone.utc), float(text)))
                except ValueError:
                    bad.append(line)  # e.g. a line half-written by the logger
        rows.sort()
        self._rows, self._bad, self._stamp = rows, bad, stamp

    def read(self, now: dt.datetime) -> RoomReading:
        self._load()
        now = now.astimezone(dt.timezone.utc)
        i = bisect.bisect_right(self._rows, (now, float("inf")))
        if i == 0:
            raise RoomReadError(f"{self.path}: no reading at or before {now:%Y-%m-%d %H:%M} UTC")
        when, temp = self._rows[i - 1]
        return RoomReading(temp, when, self.source)


class CommandRoomTemp:
    """Run a command that prints the room temperature in °F (its first word); taken now."""

    source = "command"
    TIMEOUT_S = 10.0

    def __init__(self, command: str, argv=None):
        import shlex

        self.command = command
        self.argv = list(argv) if argv is not None else shlex.split(command)

    def describe(self):
        return self.command

    def check(self):
        """Refuse at start (InputError, exit 2) a command that cannot be run at all: empty, or a
        program that is neither on PATH nor an executable file."""
        import shutil

        from ..errors import InputError

        if not self.argv:
            raise InputError("is empty: give a file or a command", where="--room-temp")
        program = self.argv[0]
        if shutil.which(program) is None:
            why = "is not executable" if Path(program).is_file() else "is not found (not a file, not on PATH)"
            raise InputError(f"the command {program!r} {why}", where="--room-temp")
        return self

    def read(self, now: dt.datetime) -> RoomReading:
        import os
        import signal
        import subprocess

        try:
            # Its own session: on a timeout the whole process group goes, not only the shell
            # (a wrapper's `sleep` or `mosquitto_sub` would otherwise be left running every hour).
            proc = subprocess.Popen(self.argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                    start_new_session=True)
        except FileNotFoundError:
            raise RoomReadError(f"command not found: {self.argv[0]}") from None
        except PermissionError:
            raise RoomReadError(f"{self.argv[0]} is not executable") from None
        try:
            stdout, stderr = proc.communicate(timeout=self.TIMEOUT_S)
        except subprocess.TimeoutExpired:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.communicate()
            raise RoomReadError(f"{self.argv[0]} did not answer within {self.TIMEOUT_S:g} s") from None
        if proc.returncode != 0:
            last = (stderr.strip().splitlines() or [""])[-1]
            raise RoomReadError(f"{self.argv[0]} exited with {proc.returncode}" + (f": {last}" if last else ""))
        words = stdout.split()
        try:
            temp = float(words[0])
        except (IndexError, ValueError):
            raise RoomReadError(f"{self.argv[0]} printed {stdout.strip()[:40]!r}, not a temperature in °F") \
                from None
        return RoomReading(temp, now.astimezone(dt.timezone.utc), self.source)


def room_source(text: str):
    """``--room-temp FILE|CMD``: a name ending in .csv, or an existing file that is not
    executable, is a file; an existing executable file (``./read_temp.sh``) is run as a command
    (no arguments); anything else is a command (split like a shell line, run without a shell)."""
    import os

    path = Path(text)
    if path.suffix.lower() == ".csv":
        return FileRoomTemp(path)
    if path.is_file():
        if os.access(path, os.X_OK):
            return CommandRoomTemp(text, argv=[str(path if path.is_absolute() or "/" in text else f"./{text}")])
        return FileRoomTemp(path)
    return CommandRoomTemp(text)


def check_reading(reading: RoomReading, now: dt.datetime, max_age_s: float):
    """Why ``reading`` cannot be used at ``now`` (stale, from the future, implausible), or None."""
    age_s = (now.astimezone(dt.timezone.utc) - reading.taken).total_seconds()
    lo, hi = ROOM_PLAUSIBLE_F
    if not lo <= reading.temp_f <= hi:
        # stale as well: say so, it tells that the logger stopped after its last (bad) reading
        stale = f"stale ({age_s / 60:.0f} min old) and " if age_s > max_age_s else ""
        return f"{stale}implausible {reading.source} reading {reading.temp_f:g} °F (outside {lo:g}..{hi:g})"
    if age_s > max_age_s:
        return f"stale {reading.source} reading {reading.temp_f:.2f} °F ({age_s / 60:.0f} min old, limit " \
               f"{max_age_s / 60:.0f} min)"
    if age_s < -300:  # clocks a few minutes apart are fine
        return f"{reading.source} reading {reading.temp_f:.2f} °F is from {-age_s / 60:.0f} min in the future"
    return None
