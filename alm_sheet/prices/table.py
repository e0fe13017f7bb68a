"""The normalized price result every source returns: :class:`PriceTable`.

One row per interval: interval start (timezone-aware, local time of the ISO), interval length
in minutes, market (``DA`` day-ahead or ``RT`` real-time), location (hub, zone or node name as
the ISO spells it) and price in $/MWh (nominal, negative prices kept).
"""

import csv
import dataclasses
import datetime as dt
import io

import numpy as np

from ..atomic import atomic_path
from ._time import UTC

TIDY_HEADER = ["timestamp", "interval_min", "market", "location", "price_per_mwh", "source"]
MARKETS = ("DA", "RT")


@dataclasses.dataclass
class PriceTable:
    """Parallel columns of interval prices plus where they came from.

    Attributes
    ----------
    interval_start : list of datetime
        Interval start, timezone-aware (the ISO's local zone).
    interval_min : numpy.ndarray of int
        Interval length, minutes (5, 15 or 60).
    market : list of str
        ``"DA"`` or ``"RT"``.
    location : list of str
    price_per_mwh : numpy.ndarray of float
        Price, $/MWh.
    row_source : list of str
        Per-row source code written to the tidy CSV ``source`` column.
    source : str
        The source name (``ercot``, ``isone``, ``nyiso``, ``caiso``, ``local``).
    urls : list of str
        Every URL (or file) read to build the table; empty when it all came from the cache.
    fetched_at : datetime or None
        When the download happened (UTC).
    from_cache : bool
        True when every row came from the on-disk cache.
    incomplete_hours : list of tuple
        ``(market, location, hour_start, n_present, n_expected)`` for hours that
        :meth:`to_hourly` dropped because intervals were missing.
    missing : list of str
        With ``partial=True`` fetches: messages naming the intervals not (yet) published.
    """

    interval_start: list
    interval_min: np.ndarray
    market: list
    location: list
    price_per_mwh: np.ndarray
    row_source: list
    source: str = ""
    urls: list = dataclasses.field(default_factory=list)
    fetched_at: object = None
    from_cache: bool = False
    incomplete_hours: list = dataclasses.field(default_factory=list)
    missing: list = dataclasses.field(default_factory=list)

    def __post_init__(self):
        self.interval_start = list(self.interval_start)
        self.interval_min = np.asarray(self.interval_min, dtype=int).reshape(-1)
        self.market = list(self.market)
        self.location = list(self.location)
        self.price_per_mwh = np.asarray(self.price_per_mwh, dtype=float).reshape(-1)
        self.row_source = list(self.row_source)
        n = len(self.interval_start)
        lengths = {len(self.interval_min), len(self.market), len(self.location),
                   len(self.price_per_mwh), len(self.row_source)}
        if lengths != {n} and n + len(lengths) > 1:
            raise ValueError("PriceTable columns must have equal lengths")

    # -- construction -------------------------------------------------------------------
    @classmethod
    def from_rows(cls, rows, **meta):
        """Build from ``(start, interval_min, market, location, price, source)`` tuples."""
        rows = list(rows)
        cols = list(zip(*rows)) if rows else [[], [], [], [], [], []]
        return cls(cols[0], cols[1], cols[2], cols[3], cols[4], cols[5], **meta)

    @classmethod
    def concat(cls, tables, **meta):
        rows = []
        for t in tables:
            rows.extend(t.rows())
        out = cls.from_rows(rows, **meta)
        for t in tables:
            out.incomplete_hours.extend(t.incomplete_hours)
            out.missing.extend(t.missing)
        return out

    def rows(self):
        return list(zip(self.interval_start, self.interval_min.tolist(), self.market,
                        self.location, self.price_per_mwh.tolist(), self.row_source))

    def _with_rows(self, rows, **changes):
        meta = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if f.name not in ("interval_start", "interval_min", "market", "location",
                                  "price_per_mwh", "row_source")}
        meta["urls"] = list(meta["urls"])
        meta["incomplete_hours"] = list(meta["incomplete_hours"])
        meta["missing"] = list(meta["missing"])
        meta.update(changes)
        return type(self).from_rows(rows, **meta)

    def __len__(self):
        return len(self.interval_start)

    # -- selection ----------------------------------------------------------------------
    def select(self, market=None, location=None):
        """Rows of one market and/or location, sorted by interval start."""
        keep = [i for i, (m, loc) in enumerate(zip(self.market, self.location))
                if (market is None or m == market) and (location is None or loc == location)]
        minutes, prices = self.interval_min.tolist(), self.price_per_mwh.tolist()
        rows = [(self.interval_start[i], minutes[i], self.market[i], self.location[i], prices[i], self.row_source[i])
                for i in keep]  # the rows() tuples of the kept rows only
        rows.sort(key=lambda r: (r[2], r[3], r[0].astimezone(UTC), r[1]))
        return self._with_rows(rows)

    def markets(self):
        return sorted(set(self.market))

    def locations(self):
        return sorted(set(self.location))

    # -- hourly -------------------------------------------------------------------------
    def to_hourly(self):
        """Average sub-hourly intervals to clock hours.

        An hourly price is the arithmetic mean of the 5- or 15-minute prices whose interval
        starts in that clock hour (the hour-beginning convention: 14:00 covers 14:00-15:00).
        Only hours with *all* their intervals (12 x 5 min or 4 x 15 min) are kept; every hour
        with missing intervals is dropped and listed in ``incomplete_hours`` as
        ``(market, location, hour_start, n_present, n_expected)``. 60-minute rows pass through.
        The source code gets an ``_avg<n>x<min>`` suffix (e.g. ``ERCOT_NP6-905_avg4x15``).
        """
        groups = {}
        hourly_rows = []
        for start, minutes, market, loc, price, src in self.rows():
            if minutes >= 60:
                hourly_rows.append((start, minutes, market, loc, price, src))
                continue
            utc = start.astimezone(UTC)
            hour_utc = utc.replace(minute=0, second=0, microsecond=0)
            key = (market, loc, hour_utc, minutes)
            g = groups.setdefault(key, {"prices": {}, "tz": start.tzinfo, "src": src})
            g["prices"][utc] = price  # a repeated interval counts once
        incomplete = list(self.incomplete_hours)
        for (market, loc, hour_utc, minutes), g in groups.items():
            expected = 60 // minutes
            values = list(g["prices"].values())
            hour_start = hour_utc.astimezone(g["tz"])
            if len(values) < expected:
                incomplete.append((market, loc, hour_start, len(values), expected))
                continue
            hourly_rows.append((hour_start, 60, market, loc, float(np.mean(values)),
                                f"{g['src']}_avg{expected}x{minutes}"))
        hourly_rows.sort(key=lambda r: (r[2], r[3], r[0].astimezone(UTC)))
        incomplete.sort(key=lambda r: (r[0], r[1], r[2].astimezone(UTC)))
        return self._with_rows(hourly_rows, incomplete_hours=incomplete)

    def series(self, market, location):
        """Hourly series of one market at one location: ``(hour_starts, prices)``.

        ``hour_starts`` is a list of aware datetimes, ``prices`` a float array in $/MWh.
        Sub-hourly data is averaged first (see :meth:`to_hourly`).
        """
        sel = self.select(market=market, location=location)
        if len(sel) and sel.interval_min.min() < 60:
            sel = sel.to_hourly()
        return list(sel.interval_start), sel.price_per_mwh.copy()

    # -- output -------------------------------------------------------------------------
    def to_csv_text(self):
        """The tidy CSV: ``timestamp,interval_min,market,location,price_per_mwh,source``,
        timestamp = interval start, ISO 8601 local time with UTC offset."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(TIDY_HEADER)
        for start, minutes, market, loc, price, src in self.select().rows():
            w.writerow([start.isoformat(), minutes, market, loc, _fmt_price(price), src])
        return buf.getvalue()

    def write_csv(self, path):
        """Write the tidy CSV to ``path`` atomically."""
        with atomic_path(path) as tmp:
            tmp.write_text(self.to_csv_text(), encoding="utf-8", newline="")
        return path


def _fmt_price(price):
    # Up to 6 decimals (means of 15-min prices carry 4), no trailing zeros, no "-0".
    text = f"{price:.6f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def as_date(value):
    """Accept a date, a datetime or 'YYYY-MM-DD'."""
    if isinstance(value, dt.datetime):
        return value.date()
    if isinstance(value, dt.date):
        return value
    return dt.date.fromisoformat(str(value))
