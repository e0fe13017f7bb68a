"""NYISO zonal LBMPs from the public CSV postings (no account needed).

Two hosts:

* the OASIS postings host ``https://oasis-postings.prod.nysdi.com`` (override with
  ``ALM_SHEET_NYISO_OASIS_URL`` / ``nyiso_oasis_url``), layout
  ``<host>/{DAM,RT}_LBMP_ZONE/CSV/YYYY/MM/DD/{damlbmp,realtime}_zone-YYYYMMDD.csv``. DA is read
  there for every date, RT from 2025-12-06 (the first day gridstatus reads there; mis.nyiso.com
  stopped posting some data sets in 2026). Its ``RT_LBMP_ZONE/CSV/current.csv`` holds the
  newest RTD interval.
* mis.nyiso.com (``ALM_SHEET_NYISO_URL``), the older layout, used for RT before 2025-12-06 and
  when the new host has no file for a day (404):

  - DA: "Day-Ahead Market LBMP - Zonal" (P-2A), ``<base>/public/csv/damlbmp/YYYYMMDDdamlbmp_zone.csv``,
  - RT: "Real-Time Market LBMP - Zonal" (P-24A), ``<base>/public/csv/realtime/YYYYMMDDrealtime_zone.csv``;
  - the daily files stay online for a few days; older days are read from the monthly archives
    ``YYYYMM01damlbmp_zone_csv.zip`` / ``YYYYMM01realtime_zone_csv.zip`` in the same folders.

DA is hourly, ``Time Stamp`` = hour start (``MM/DD/YYYY HH:MM``). RT ``Time Stamp`` is the
dispatch interval *end* (``MM/DD/YYYY HH:MM:SS``; a day's file runs from 00:05 to 00:00 of the
next day). Two kinds of RT rows are not 5-minute dispatch intervals:

* **RTC advisory rows**: the file of a day still running ends with 15-minute Real-Time
  Commitment rows for the hours ahead (on the quarter hours after the newest RTD interval).
  They are forecasts and are dropped: for today's and yesterday's file the quarter-hour rows
  after the newest RTD interval of ``current.csv``, else (older days, or no ``current.csv``)
  the trailing run of at least 3 quarter-hour rows 15 minutes apart that starts more than
  5 minutes after the row before it.
* **off-grid RTD intervals**: an extra dispatch between two 5-minute ones (e.g. 10:07:30).
  Each RTD price holds from the previous dispatch to its own (at most 5 minutes back), and
  the prices are folded onto the 5-minute grid as time-weighted means, so the 10:05-10:10
  interval with dispatches at 10:07:30 (26.25) and 10:10 (20.25) is 23.25 and an hour stays the
  mean of twelve 5-minute intervals. (gridstatus keeps such rows as overlapping 5-minute
  intervals ending at their stamp.)

Averaged to hourly by :meth:`PriceTable.to_hourly`. (``public/csv/rtlbmp/`` holds NYISO's own
time-weighted hourly integration; the 5-minute file is used so that the averaging is the
same documented mean as for the other ISOs.)

Columns: ``"Time Stamp","Name","PTID","LBMP ($/MWHr)","Marginal Cost Losses ($/MWHr)",
"Marginal Cost Congestion ($/MWHr)"``. Times are Eastern prevailing time; on the fall-back day
the repeated hour's stamps appear twice, the first pass being EDT.
"""

import datetime as dt

from ._files import bad, csv_rows, decode, header_index, to_float, unzip
from ._time import UTC, is_ambiguous, localize, zone
from .errors import LocationError, PriceSourceError
from .table import PriceTable

NAME = "nyiso"
LABEL = "NYISO"
TIMEZONE = zone("America/New_York")
DEFAULT_URL = "https://mis.nyiso.com"
DEFAULT_OASIS_URL = "https://oasis-postings.prod.nysdi.com"
OASIS = {"DA": ("DAM_LBMP_ZONE", "damlbmp_zone"), "RT": ("RT_LBMP_ZONE", "realtime_zone")}
# First day read from the OASIS host per market (earlier RT only on mis.nyiso.com).
OASIS_FIRST_DAY = {"DA": dt.date(1999, 11, 18), "RT": dt.date(2025, 12, 6)}
RTD_MIN = 5
INTERVAL_MIN = {"DA": 60, "RT": 5}

LOCATIONS = {
    "N.Y.C.": "Zone J, New York City",
    "LONGIL": "Zone K, Long Island",
    "DUNWOD": "Zone I, Dunwoodie",
    "MILLWD": "Zone H, Millwood",
    "HUD VL": "Zone G, Hudson Valley",
    "CAPITL": "Zone F, Capital",
    "MHK VL": "Zone E, Mohawk Valley",
    "NORTH": "Zone D, North",
    "CENTRL": "Zone C, Central",
    "GENESE": "Zone B, Genesee",
    "WEST": "Zone A, West",
    "H Q": "External: Hydro-Quebec proxy bus",
    "NPX": "External: ISO-NE proxy bus",
    "O H": "External: Ontario proxy bus",
    "PJM": "External: PJM proxy bus",
}

_FOLDER = {"DA": ("damlbmp", "damlbmp_zone"), "RT": ("realtime", "realtime_zone")}


def get_nyiso_prices(location, start_date, days=1, markets=("DA", "RT"), **kwargs):
    """NYISO prices in a zone; see :func:`alm_sheet.prices.get_prices`."""
    from .fetch import get_prices
    return get_prices(NAME, location, start_date, days=days, markets=markets, **kwargs)


def read_nyiso_lbmp_csv(data, market, where="NYISO LBMP file", location=None, latest_rtd_end=None):
    """Parse a damlbmp_zone (DA, hour start) or realtime_zone (RT, 5-min interval end) CSV.

    RT: advisory rows are dropped and off-grid dispatches folded onto the 5-minute grid (see
    the module docstring); ``latest_rtd_end`` (aware) is the newest RTD interval end known
    from ``current.csv``, rows after it are advisory.
    """
    it = csv_rows(data, where)
    first = next(it, None)
    if first is None:
        raise PriceSourceError(f"{where} is empty", url=where)
    idx = header_index(first[1], {"ts": ["Time Stamp"], "name": ["Name"],
                                  "lbmp": ["LBMP ($/MWHr)", "LBMP ($/MWH)"]}, where, first[0])
    minutes = INTERVAL_MIN[market]
    seen = {}
    rows = []
    for lineno, r in it:
        if len(r) < len(first[1]):
            raise bad(where, lineno, f"expected {len(first[1])} fields, found {len(r)} (truncated?)")
        name = r[idx["name"]]
        if location is not None and name != location:
            continue
        text = r[idx["ts"]]
        naive = None
        for fmt in ("%m/%d/%Y %H:%M:%S", "%m/%d/%Y %H:%M"):
            try:
                naive = dt.datetime.strptime(text, fmt)
                break
            except ValueError:
                continue
        if naive is None:
            raise bad(where, lineno, f"time stamp {text!r} is not MM/DD/YYYY HH:MM[:SS]")
        # A wall time seen twice for the same zone is the repeated hour: 2nd pass is EST.
        count = seen.get((name, naive), 0)
        seen[(name, naive)] = count + 1
        fold = 1 if count and is_ambiguous(naive, TIMEZONE) else 0
        if count and not fold:
            raise bad(where, lineno, f"{name} {text} appears twice")
        try:
            stamp = localize(naive, TIMEZONE, fold=fold)
        except ValueError as exc:
            raise bad(where, lineno, str(exc)) from None
        price = to_float(r[idx["lbmp"]], where, lineno, "LBMP ($/MWHr)")
        rows.append((stamp, name, price))
    if market == "DA":
        out = [(stamp, 60, "DA", name, price, "NYISO_damlbmp_zone") for stamp, name, price in rows]
        return PriceTable.from_rows(out, source=NAME, urls=[where])
    by_zone = {}
    for stamp, name, price in rows:
        by_zone.setdefault(name, []).append((stamp.astimezone(UTC), price))
    out = []
    for name, points in by_zone.items():
        points.sort(key=lambda p: p[0])
        points = drop_advisory(points, latest_rtd_end)
        for start, price in rtd_on_grid(points):
            out.append((start.astimezone(TIMEZONE), RTD_MIN, "RT", name, price, "NYISO_realtime_zone"))
    return PriceTable.from_rows(out, source=NAME, urls=[where])


def drop_advisory(points, latest_rtd_end=None):
    """The RTD points of one zone, ``[(end_utc, price)]`` sorted, without the RTC advisory
    rows at the end (see the module docstring)."""
    if latest_rtd_end is not None:
        # After the newest RTD interval only quarter-hour rows are advisory: a row ending off
        # the quarter hour is a dispatch the daily file got before current.csv did.
        cut = latest_rtd_end.astimezone(UTC)
        return [p for p in points if p[0] <= cut or p[0].minute % 15 or p[0].second]
    quarter = dt.timedelta(minutes=15)
    k = len(points)
    while k > 0 and points[k - 1][0].minute % 15 == 0 and points[k - 1][0].second == 0 and (
            k == len(points) or points[k][0] - points[k - 1][0] == quarter):
        k -= 1
    # points[k:] is the trailing quarter-hour run; its first row must come > 5 min after
    # the row before it (RTD rows are 5 minutes apart) for the run to be RTC advisories.
    while k < len(points) and k > 0 and points[k][0] - points[k - 1][0] <= dt.timedelta(minutes=RTD_MIN):
        k += 1
    if len(points) - k >= 3 and k > 0:
        return points[:k]
    return points


def rtd_on_grid(points):
    """Fold RTD prices onto the 5-minute grid: ``[(start_utc, price)]``.

    The price of a dispatch ending at ``e_i`` holds over ``(max(e_{i-1}, e_i - 5 min), e_i]``;
    a grid interval's price is the time-weighted mean over the parts of it so covered
    (a missing interval stays missing).
    """
    step = dt.timedelta(minutes=RTD_MIN)
    acc = {}
    prev = None
    for end, price in points:
        begin = end - step if prev is None else max(prev, end - step)
        prev = end
        t = begin
        while t < end:
            # The grid interval containing t: starts at t rounded down to 5 minutes.
            g = t - dt.timedelta(minutes=t.minute % RTD_MIN, seconds=t.second, microseconds=t.microsecond)
            upto = min(end, g + step)
            w = (upto - t).total_seconds()
            total, weight = acc.get(g, (0.0, 0.0))
            acc[g] = (total + w * price, weight + w)
            t = upto
    return [(g, total / weight) for g, (total, weight) in sorted(acc.items()) if weight > 0]


def oasis_url(client, market, day):
    folder, name = OASIS[market]
    base = client.base_url("nyiso_oasis", DEFAULT_OASIS_URL)
    return f"{base}/{folder}/CSV/{day:%Y/%m/%d}/{name}-{day:%Y%m%d}.csv"


def fetch_day(location, day, market, client):
    base = client.base_url(NAME, DEFAULT_URL)
    folder, suffix = _FOLDER[market]
    text = where = None
    tried = []
    urls = [f"{base}/public/csv/{folder}/{day:%Y%m%d}{suffix}.csv"]
    if day >= OASIS_FIRST_DAY[market]:
        urls.insert(0, oasis_url(client, market, day))
    for url in urls:
        try:
            text = decode(client.get(url, what=f"NYISO {market} {day}", source=NAME), url)
            where = client.urls[-1]
            break
        except PriceSourceError as exc:
            if exc.status != 404:
                raise
            tried.append(url)
    if text is None:
        try:
            text, where = _from_month_zip(client, base, folder, suffix, day, market)
        except PriceSourceError as exc:
            if exc.status != 404:
                raise
            tried.append(exc.url)
            raise PriceSourceError(f"NYISO {market} {day}: HTTP 404 for every place NYISO posts "
                                   f"it: {', '.join(tried)}", url=exc.url, status=404) from None
    latest = _latest_rtd_end(client, day) if market == "RT" else None
    table = read_nyiso_lbmp_csv(text, market, where=where, location=location, latest_rtd_end=latest)
    rows = [r for r in table.rows() if r[0].astimezone(TIMEZONE).date() == day]
    if not rows:
        raise LocationError(f"NYISO {market} {day}: zone {location!r} is not in {where} "
                               "(see `alm-sheet locations --iso nyiso`)", url=where)
    return PriceTable.from_rows(rows, source=NAME, urls=[where])


def _today():
    return dt.datetime.now(TIMEZONE).date()


def _latest_rtd_end(client, day):
    """The newest RTD interval end from the OASIS host's current.csv, for a day not yet
    over (its file may end with advisory rows); None for past days or when unavailable."""
    if day < _today() - dt.timedelta(days=1):
        return None
    base = client.base_url("nyiso_oasis", DEFAULT_OASIS_URL)
    url = f"{base}/RT_LBMP_ZONE/CSV/current.csv"
    n = len(client.urls)
    try:
        table = read_nyiso_lbmp_csv(client.get(url, what="NYISO newest RT interval", source=NAME), "RT", where=url)
    except PriceSourceError:
        return None  # fall back to recognising the advisory rows by their spacing
    finally:
        del client.urls[n:]
    if not len(table):
        return None
    newest = max(t.astimezone(UTC) for t in table.interval_start)
    return newest + dt.timedelta(minutes=RTD_MIN)


def _from_month_zip(client, base, folder, suffix, day, market):
    """The day's CSV out of the monthly archive (daily files are only kept for a few days)."""
    url = f"{base}/public/csv/{folder}/{day:%Y%m}01{suffix}_csv.zip"
    key = ("nyiso-month", url)
    if key not in client.memo:
        data = client.get(url, what=f"NYISO {market} monthly archive {day:%Y-%m}", source=NAME)
        client.memo[key] = (unzip(data, client.urls[-1]), client.urls[-1])
    members, where = client.memo[key]
    member = f"{day:%Y%m%d}{suffix}.csv"
    for name, body in members.items():
        if name.rsplit("/", 1)[-1] == member:
            return decode(body, where), f"{where}!{member}"
    raise PriceSourceError(f"NYISO {market} {day}: {member} is not in {where}", url=where)
