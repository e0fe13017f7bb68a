"""Prices from a local file: the tidy CSV of ``samples/prices`` or a two-column paste.

Tidy CSV (what ``alm-sheet fetch -o`` writes)::

    timestamp,interval_min,market,location,price_per_mwh,source
    2023-08-15T00:00:00-05:00,60,DA,HB_HOUSTON,25.43,ERCOT_NP4-190

``timestamp`` is the interval start, ISO 8601 local time *with* UTC offset; ``source`` is optional.

Two-column paste (hour, price), for prices copied from a web page or a spreadsheet.
Comma, semicolon or tab separated, an optional header line, ``$`` signs and ``(12.5)``
accounting negatives accepted. The first column is one of

* a date and time (``2023-08-15 14:00``, ``2023-08-15T14:00-05:00``, ``08/15/2023 14:00``):
  the start of the hour; without a UTC offset it is read in ``tz``;
* an hour number with ``date=`` given: ``1``..``24`` is Hour Ending (the ISO convention,
  so ``1`` is 00:00-01:00), ``0``..``23`` is hour beginning; ``HH:MM`` is the hour start.
"""

import csv
import datetime as dt
import io
import re
from pathlib import Path

from ..errors import InputError
from ..tidy import parse_interval_start
from ._time import localize, zone
from .table import MARKETS, TIDY_HEADER, PriceTable

NAME = "local"


def read_prices(path, location=None, market="DA", tz=None, date=None):
    """Read a tidy CSV or a two-column paste (detected from the first line).

    Parameters
    ----------
    path : path-like
    location : str, optional
        Tidy CSV: keep only this location (an error if absent). Two-column: the location to
        label the rows with (default ``"local"``).
    market : {"DA", "RT"}
        Two-column only: the market the prices belong to.
    tz : str, optional
        Two-column only: time zone of timestamps without a UTC offset (e.g. ``America/Chicago``).
    date : date or str, optional
        Two-column only: the day when the first column holds hour numbers.
    """
    path = Path(path)
    text = _read_text(path)
    first = text.lstrip("\ufeff").split("\n", 1)[0].strip().lower().replace('"', "")
    if first.startswith("timestamp,interval_min"):
        return read_tidy_csv(path, location=location, text=text)
    return read_two_column(path, location=location, market=market, tz=tz, date=date, text=text)


def _read_text(path):
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", where=str(path)) from None
    for enc in ("utf-8-sig", "cp1252"):
        try:
            return raw.decode(enc).replace("\r\n", "\n").replace("\r", "\n")
        except UnicodeDecodeError:
            continue
    raise InputError("not a text file", where=str(path))


def read_tidy_csv(path, location=None, text=None):
    """Read the tidy CSV format into a :class:`PriceTable`."""
    path = Path(path)
    text = _read_text(path) if text is None else text
    reader = csv.reader(io.StringIO(text.lstrip("\ufeff")))
    header = next(reader, None)
    if header is None:
        raise InputError("the file is empty", where=f"{path}, line 1")
    header = [h.strip() for h in header]
    if header[:5] != TIDY_HEADER[:5]:
        raise InputError(f"expected the header {','.join(TIDY_HEADER)}, found {','.join(header)}",
                         where=f"{path}, line 1")
    has_source = len(header) > 5 and header[5] == "source"
    rows = []
    for lineno, row in enumerate(reader, start=2):
        if not row or not "".join(row).strip():
            continue
        where = f"{path}, line {lineno}"
        if len(row) < 5:
            raise InputError(f"expected {len(header)} fields, found {len(row)}", where=where)
        ts, minutes, mkt, loc, price = (c.strip() for c in row[:5])
        start = parse_interval_start(ts, where)
        if minutes not in ("5", "15", "60"):
            raise InputError(f"interval_min must be 5, 15 or 60, found {minutes!r}", where=where)
        if mkt not in MARKETS:
            raise InputError(f"market must be DA or RT, found {mkt!r}", where=where)
        if not loc:
            raise InputError("location is empty", where=where)
        value = _price(price, where)
        src = row[5].strip() if has_source and len(row) > 5 else NAME
        if location is None or loc == location:
            rows.append((start, int(minutes), mkt, loc, value, src))
    if location is not None and not rows:
        raise InputError(f"no rows for location {location!r}", where=str(path))
    return PriceTable.from_rows(rows, source=NAME, urls=[str(path)])


def _price(text, where):
    clean = text.strip().replace("$", "").replace(" ", "")
    neg = clean.startswith("(") and clean.endswith(")")
    if neg:
        clean = clean[1:-1]
    try:
        value = float(clean)
    except ValueError:
        raise InputError(f"price {text.strip()!r} is not a number", where=where) from None
    if value != value or value in (float("inf"), float("-inf")):
        raise InputError(f"price {text.strip()!r} is not a finite number", where=where)
    return -value if neg else value


_DATETIME_FORMATS = ("%Y-%m-%d %H:%M", "%Y-%m-%d %H:%M:%S", "%m/%d/%Y %H:%M", "%m/%d/%Y %H:%M:%S",
                     "%m/%d/%Y %I:%M %p", "%Y-%m-%d %I:%M %p")


def read_two_column(path, location=None, market="DA", tz=None, date=None, text=None):
    """Read an (hour, price) paste into an hourly :class:`PriceTable` (see module doc)."""
    path = Path(path)
    text = _read_text(path) if text is None else text
    if market not in MARKETS:
        raise InputError(f"market must be DA or RT, not {market!r}")
    location = location or "local"
    lines = [(n, line) for n, line in enumerate(text.lstrip("\ufeff").split("\n"), start=1)
             if line.strip()]
    if not lines:
        raise InputError("the file is empty", where=f"{path}, line 1")
    sample = lines[0][1]
    delim = "\t" if "\t" in sample else ";" if ";" in sample else ","
    parsed = []
    for idx, (lineno, line) in enumerate(lines):
        where = f"{path}, line {lineno}"
        fields = next(csv.reader([line], delimiter=delim))
        fields = [f.strip() for f in fields if f.strip() != ""]
        if len(fields) != 2:
            raise InputError(f"expected two columns (hour, price), found {len(fields)}", where=where)
        hour_text, price_text = fields
        if idx == 0 and not re.search(r"\d", price_text):
            continue  # header line
        parsed.append((where, hour_text, _price(price_text, where)))
    if not parsed:
        raise InputError("no (hour, price) rows", where=str(path))
    numbers = [h for _, h, _ in parsed if re.fullmatch(r"\d{1,2}", h)]
    hour_ending = None
    if numbers:
        if len(numbers) != len(parsed):
            where = next(w for w, h, _ in parsed if not re.fullmatch(r"\d{1,2}", h))
            raise InputError("mixes hour numbers and timestamps in the first column", where=where)
        values = {int(h) for h in numbers}
        if 0 in values and 24 in values:
            raise InputError("hour numbers run from 0 to 24: use 1-24 (hour ending) or 0-23 "
                             "(hour beginning)", where=str(path))
        hour_ending = 0 not in values
    tzinfo = zone(tz) if tz else None
    day = None
    if date is not None:
        day = date if isinstance(date, dt.date) else dt.date.fromisoformat(str(date))
    rows = []
    for where, hour_text, price in parsed:
        try:
            start = _two_column_start(hour_text, hour_ending, day, tzinfo, where)
        except ValueError as exc:
            raise InputError(str(exc), where=where) from None
        rows.append((start, 60, market, location, price, NAME))
    return PriceTable.from_rows(rows, source=NAME, urls=[str(path)])


def _two_column_start(text, hour_ending, day, tzinfo, where):
    if hour_ending is not None or re.fullmatch(r"\d{1,2}:\d{2}", text):
        if day is None:
            raise InputError(f"the first column holds hours ({text!r}); give the date "
                             "(--date / date=)", where=where)
        if tzinfo is None:
            raise InputError("give the time zone of the hours (--tz / tz=, e.g. America/Chicago)",
                             where=where)
        if hour_ending is not None:
            h = int(text)
            if not (1 if hour_ending else 0) <= h <= (24 if hour_ending else 23):
                raise ValueError(f"hour {h} is out of range")
            h = h - 1 if hour_ending else h
            naive = dt.datetime.combine(day, dt.time(h))
        else:
            naive = dt.datetime.combine(day, dt.time.fromisoformat(text))
        return localize(naive, tzinfo)
    try:
        start = dt.datetime.fromisoformat(text)
    except ValueError:
        start = None
        for fmt in _DATETIME_FORMATS:
            try:
                start = dt.datetime.strptime(text, fmt)
                break
            except ValueError:
                continue
        if start is None:
            raise ValueError(f"{text!r} is neither an hour (1-24) nor a date and time") from None
    if start.tzinfo is None:
        if tzinfo is None:
            raise InputError(f"timestamp {text!r} has no UTC offset; give the time zone "
                             "(--tz / tz=, e.g. America/Chicago)", where=where)
        start = localize(start, tzinfo)
    return start


def select_days(table, first_day, days, where):
    """The rows of ``table`` on ``days`` local calendar days from ``first_day`` (each row's own
    UTC offset decides its day). A requested day without any row is an InputError naming
    ``where`` (the file) and the days the file does cover."""
    first_day = first_day if isinstance(first_day, dt.date) else dt.date.fromisoformat(str(first_day))
    wanted = [first_day + dt.timedelta(days=i) for i in range(int(days))]
    keep = set(wanted)
    rows = [r for r in table.rows() if r[0].date() in keep]
    present = {r[0].date() for r in rows}
    absent = [d for d in wanted if d not in present]
    if absent:
        covered = sorted({r[0].date() for r in table.rows()})
        span = f"it covers {covered[0]} to {covered[-1]}" if covered else "it has no rows"
        shown = ", ".join(d.isoformat() for d in absent[:5]) + (" ..." if len(absent) > 5 else "")
        raise InputError(f"has no prices for {shown} ({span}, {len(covered)} days)", where=str(where))
    return table._with_rows(rows)
