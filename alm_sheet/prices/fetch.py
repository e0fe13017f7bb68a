"""``get_prices``: the same call for every ISO, with the on-disk cache and completeness checks.

Each source module (``ercot``, ``isone``, ``nyiso``, ``caiso``) provides ``fetch_day(location,
day, market, client)`` returning the intervals of one local calendar day; this module loops
over days and markets, checks that every interval of every day is there, and caches
complete days.
"""

import datetime as dt
import difflib
import importlib

from ..errors import InputError
from . import cache
from ._time import UTC, hour_label, interval_starts
from .errors import PriceSourceError
from .http import Client
from .table import MARKETS, PriceTable, as_date

SOURCES = ("ercot", "isone", "nyiso", "caiso")
ALIASES = {"iso-ne": "isone", "isone": "isone", "iso_ne": "isone", "ercot": "ercot",
           "nyiso": "nyiso", "caiso": "caiso"}


def source_module(iso):
    """The module of ``iso`` (``ercot``, ``isone``, ``nyiso``, ``caiso``)."""
    key = ALIASES.get(str(iso).strip().lower())
    if key is None:
        raise InputError(f"unknown ISO {iso!r}; known: {', '.join(SOURCES)}")
    return importlib.import_module(f"{__package__}.{key}")


def locations(iso):
    """Hubs and zones (with a short description) the source knows: list of (name, description).

    Other settlement points/nodes can still be requested by name (``alm-sheet fetch
    --any-location``); see :func:`check_location`.
    """
    return list(source_module(iso).LOCATIONS.items())


def check_location(iso, location, any_location=False):
    """Refuse, before any download, a location the source does not list (exit 2).

    The lists name every zone of NYISO's zonal files and the hubs and load zones of the
    others; real nodes beyond them (ERCOT resource nodes, CAISO pnodes, ISO-NE network nodes)
    pass with ``any_location=True`` and are then checked against the downloaded file
    (:class:`~alm_sheet.prices.errors.LocationError`, also exit 2). Returns the stripped name.
    """
    mod = source_module(iso)
    name = str(location or "").strip()
    if not name:
        raise InputError(f"no location given (see 'alm-sheet locations --iso {mod.NAME}')",
                         where="--location")
    if name in mod.LOCATIONS or any_location:
        return name
    close = difflib.get_close_matches(name.upper(), list(mod.LOCATIONS), n=3, cutoff=0.6)
    # A part of the name (SP15 for TH_SP15_GEN-APND) is what people remember of a node.
    parts = [k for k in mod.LOCATIONS if len(name) >= 3 and name.upper() in k.upper()][:3]
    close = [k for k in mod.LOCATIONS if k.upper() == name.upper()] or parts or close
    hint = f" (did you mean {' or '.join(close)}?)" if close else ""
    hint = f" (did you mean {' or '.join(better)}?)" if (better := close_locations(mod.NAME, name)) else hint
    raise InputError(f"{mod.LABEL} has no hub or zone {name!r}{hint}: see 'alm-sheet locations "
                     f"--iso {mod.NAME}'; for another real node add --any-location",
                     where="--location")


def _squash(text):
    return "".join(ch for ch in str(text).upper() if ch.isalnum())


def close_locations(iso, name, n=3):
    """Up to ``n`` listed locations of ``iso`` that ``name`` probably means, best first: the same
    name in other case or punctuation (``nyc`` -> ``N.Y.C.``), listed names containing it
    (``SP15`` -> ``TH_SP15_GEN-APND``), names whose description contains it (``Boston`` ->
    ``.Z.NEMASSBOST``), then spelling neighbours (difflib) of the names and their parts
    (``CAPITAL`` -> ``CAPITL``). Used by ``fetch`` and ``run`` for their "did you mean"."""
    listed = source_module(iso).LOCATIONS
    typed = _squash(name)
    if not typed:
        return []
    found = [k for k in listed if _squash(k) == typed]
    if found:  # only case or punctuation differ: that is the one
        return found[:n]
    if len(typed) >= 2:
        found += [k for k in listed if typed in _squash(k)]
    if len(typed) >= 3:
        found += [k for k, text in listed.items() if typed in _squash(text)]
    by_part = {}
    for k in listed:
        for part in [_squash(k)] + [_squash(p) for p in str(k).replace("-", "_").replace(".", "_").split("_")]:
            if len(part) >= 2:
                by_part.setdefault(part, []).append(k)
    for part in difflib.get_close_matches(typed, list(by_part), n=n, cutoff=0.6):
        found += by_part[part]
    return list(dict.fromkeys(found))[:n]


def normalize_markets(markets):
    if isinstance(markets, str):
        markets = markets.split(",")
    out = []
    for m in markets:
        m = m.strip().upper()
        if m not in MARKETS:
            raise InputError(f"unknown market {m!r}; use DA and/or RT")
        if m not in out:
            out.append(m)
    if not out:
        raise InputError("no market given; use DA and/or RT")
    return tuple(out)


def get_prices(iso, location, start_date, days=1, markets=("DA", "RT"), offline=False,
               refresh=False, partial=False, client=None):
    """Prices at ``location`` for ``days`` local days from ``start_date``, native intervals.

    Parameters
    ----------
    iso : {"ercot", "isone", "nyiso", "caiso"}
    location : str
        Hub, zone or node as the ISO names it (see :func:`locations`).
    start_date : date or "YYYY-MM-DD"
        First local calendar day (the ISO's time zone).
    days : int
    markets : sequence of {"DA", "RT"}
    offline : bool
        Use the cache only; a day not in the cache is an error.
    refresh : bool
        Ignore the cache (download again, then update it).
    partial : bool
        Accept days with intervals not (yet) published, e.g. today's real-time prices: the
        table then lists them in ``missing`` and such days are not cached. Without it a
        missing interval is a :class:`PriceSourceError` naming the hours.

    Returns
    -------
    PriceTable
        DA rows hourly; RT rows at the ISO's interval (ERCOT 15 min, NYISO and CAISO 5 min,
        ISO-NE 60 min). Use ``.to_hourly()`` or ``.series()`` for hourly values.
    """
    mod = source_module(iso)
    iso = mod.NAME
    start = as_date(start_date)
    days = int(days)
    if days < 1:
        raise InputError(f"days must be at least 1, not {days}")
    markets = normalize_markets(markets)
    if not location or not str(location).strip():
        raise InputError("no location given")
    location = str(location).strip()
    if offline and refresh:
        raise InputError("offline and refresh exclude each other")
    tables = []
    all_cached = True
    for market in markets:
        for i in range(days):
            day = start + dt.timedelta(days=i)
            cached = None if refresh else cache.load_day(iso, market, location, day)
            if cached is not None:
                tables.append(cached)
                continue
            all_cached = False
            if offline:
                raise PriceSourceError(
                    f"{mod.LABEL} {market} {location} {day}: not in the cache "
                    f"({cache.day_path(iso, market, location, day)}) and offline was requested")
            if client is None:
                client = Client()
            table = mod.fetch_day(location, day, market, client)
            missing = check_day(table, mod, market, location, day)
            if missing:
                if not partial:
                    raise PriceSourceError(missing + _from(table))
                table.missing.append(missing)
            else:
                cache.store_day(iso, market, location, day, table)
            tables.append(table)
    out = PriceTable.concat(tables, source=iso)
    out.from_cache = all_cached
    if client is not None:
        out.urls = list(client.urls)
        out.fetched_at = client.fetched_at
    return out.select()


def _from(table):
    return f" (read from {table.urls[-1]})" if table.urls else ""


def check_day(table, mod, market, location, day):
    """A message naming the missing intervals of ``day``, or "" when it is complete."""
    minutes = int(table.interval_min.min()) if len(table) else mod.INTERVAL_MIN[market]
    expected = interval_starts(day, mod.TIMEZONE, minutes)
    present = {t.astimezone(UTC) for t in table.interval_start}
    gaps = [t for t in expected if t.astimezone(UTC) not in present]
    if not gaps:
        return ""
    hours = []
    for t in gaps:
        label = hour_label(t.replace(minute=0))
        if label not in hours:
            hours.append(label)
    if len(gaps) == len(expected):
        return f"{mod.LABEL} {market} {location} {day}: no prices for this day"
    what = (f"{len(gaps)} of {len(expected)} {minutes}-min intervals" if minutes < 60
            else f"{len(gaps)} of {len(expected)} hours")
    shown = ", ".join(hours[:12]) + (f" and {len(hours) - 12} more" if len(hours) > 12 else "")
    return (f"{mod.LABEL} {market} {location} {day}: missing {what}, in the hour(s) starting "
            f"{shown}")
