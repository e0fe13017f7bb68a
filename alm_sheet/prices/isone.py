"""ISO New England hourly LMPs from the public ISO Express CSV reports (no account needed).

* DA: "Day-Ahead Energy Market Hourly LMP Report"
  ``<base>/static-transform/csv/histRpts/da-lmp/WW_DALMP_ISO_YYYYMMDD.csv``
* RT: "Real-Time Energy Market Hourly Final LMP Report"
  ``<base>/static-transform/csv/histRpts/rt-lmp/lmp_rt_final_YYYYMMDD.csv``; while the final
  report is not out yet (it follows within days), the preliminary
  ``lmp_rt_prelim_YYYYMMDD.csv`` is used.

Base URL ``https://www.iso-ne.com``, override with ``ALM_SHEET_ISONE_URL``. The ISO-NE web
services (``webservices.iso-ne.com``) need an account, so they are not used.

The site may want a session: before the first report of a run the report's ISO Express tree
page (``<base>/isoexpress/web/reports/pricing/-/tree/lmps-da-hourly`` and the like) is loaded
for its cookies, and every report request names that page as ``Referer``. An answer that is
an HTML page or a 403 gets one more try after loading the page again; still HTML is an error
naming the URL.

Format: every line starts with a row tag: ``"C"`` comment, ``"H"`` header (the first ``H`` row
has the column names, the second the field types: ``Date``, ``HE``, ``String``, ``Number``),
``"D"`` data, ``"T"`` trailer, the last line of a complete file. What the ``"T"`` line's
number counts is not documented (it is not used); a file without a ``"T"`` line is cut off
and refused. Columns
``Date`` (MM/DD/YYYY), ``Hour Ending`` (01-24; the repeated hour of the fall-back day is
``02X``, and ``03`` is absent on the spring-forward day), ``Location ID``, ``Location Name``
(the preliminary report has a single ``Location`` column), ``Location Type``,
``Locational Marginal Price`` and its energy, congestion and loss components, $/MWh.
Times are Eastern prevailing time (America/New_York).
"""

import datetime as dt
import re

from ._files import bad, csv_rows, header_index, to_float
from ._time import localize, zone
from .errors import LocationError, PriceSourceError
from .table import PriceTable

NAME = "isone"
LABEL = "ISO-NE"
TIMEZONE = zone("America/New_York")
DEFAULT_URL = "https://www.iso-ne.com"
INTERVAL_MIN = {"DA": 60, "RT": 60}

LOCATIONS = {
    ".H.INTERNAL_HUB": "Internal hub (Mass Hub)",
    ".Z.MAINE": "Maine load zone",
    ".Z.NEWHAMPSHIRE": "New Hampshire load zone",
    ".Z.VERMONT": "Vermont load zone",
    ".Z.CONNECTICUT": "Connecticut load zone",
    ".Z.RHODEISLAND": "Rhode Island load zone",
    ".Z.SEMASS": "Southeast Massachusetts load zone",
    ".Z.WCMASS": "West/Central Massachusetts load zone",
    ".Z.NEMASSBOST": "Northeast Massachusetts/Boston load zone",
}


def get_isone_prices(location, start_date, days=1, markets=("DA", "RT"), **kwargs):
    """ISO-NE prices at a location; see :func:`alm_sheet.prices.get_prices`."""
    from .fetch import get_prices
    return get_prices(NAME, location, start_date, days=days, markets=markets, **kwargs)


def read_isone_lmp_csv(data, market, where="ISO-NE LMP report", location=None, require_trailer=True):
    """Parse a WW_DALMP_ISO / lmp_rt_final / lmp_rt_prelim CSV into an hourly PriceTable.

    ``require_trailer``: refuse a file without its closing ``"T"`` line (cut off)."""
    header = None
    rows = []
    trailer = None
    last = 0
    for lineno, r in csv_rows(data, where):
        tag = r[0].upper()
        last = lineno
        if tag == "H" and header is None:
            header = r
            idx = header_index(r, {
                "date": ["Date"], "he": ["Hour Ending"],
                "loc": ["Location Name", "Location"],
                "lmp": ["Locational Marginal Price", "LMP"]}, where, lineno)
        elif tag == "D":
            if header is None:
                raise bad(where, lineno, "data row before the header row")
            if trailer is not None:
                raise bad(where, lineno, "data row after the \"T\" trailer line")
            if len(r) < len(header):
                raise bad(where, lineno, f"expected {len(header)} fields, found {len(r)} (truncated?)")
            if location is not None and r[idx["loc"]] != location:
                continue
            start = _start(r[idx["date"]], r[idx["he"]], where, lineno)
            rows.append((start, 60, market, r[idx["loc"]],
                         to_float(r[idx["lmp"]], where, lineno, "Locational Marginal Price"),
                         "ISONE_WW_DALMP" if market == "DA" else "ISONE_lmp_rt"))
        elif tag == "T":
            trailer = (lineno, r)
    if header is None:
        raise PriceSourceError(f"{where}: no \"H\" header row: not an ISO-NE LMP report", url=where)
    if require_trailer and trailer is None:
        raise bad(where, last, "no \"T\" trailer line (truncated download?)")
    return PriceTable.from_rows(rows, source=NAME, urls=[where])


def _start(date_text, he_text, where, lineno):
    try:
        day = dt.datetime.strptime(date_text, "%m/%d/%Y").date()
    except ValueError:
        raise bad(where, lineno, f"date {date_text!r} is not MM/DD/YYYY") from None
    m = re.fullmatch(r"(\d{1,2})(X?)", he_text.strip().upper())
    if not m or not 1 <= int(m.group(1)) <= 24:
        raise bad(where, lineno, f"hour ending {he_text!r} is not 01-24 or 02X")
    naive = dt.datetime.combine(day, dt.time(0)) + dt.timedelta(hours=int(m.group(1)) - 1)
    try:
        # "02X" is the second (standard time) 01:00-02:00 of the fall-back day.
        return localize(naive, TIMEZONE, fold=1 if m.group(2) else 0)
    except ValueError as exc:
        raise bad(where, lineno, str(exc)) from None


TREE_PAGES = {"da-lmp": "lmps-da-hourly", "lmp_rt_final": "lmps-rt-hourly-final",
              "lmp_rt_prelim": "lmps-rt-hourly-prelim"}


def tree_page(base, url):
    """The ISO Express page that lists the report at ``url`` (its Referer)."""
    key = next((k for k in TREE_PAGES if k in url), "da-lmp")
    return f"{base}/isoexpress/web/reports/pricing/-/tree/{TREE_PAGES[key]}"


def _load_page(client, page):
    """Load an ISO Express page for its session cookies (kept by the client's session)."""
    n = len(client.urls)
    try:
        client.get(page, what="ISO-NE report page", source=NAME)
    except PriceSourceError:
        pass  # best effort: the report request itself says what is wrong
    del client.urls[n:]  # the page is not where prices came from
    client.memo[("isone-page", page)] = True


def get_report(client, base, url, what):
    """GET an ISO Express CSV report with the site's session cookie and Referer; an HTML
    answer or a 403 is retried once after loading the report page again."""
    page = tree_page(base, url)
    if ("isone-page", page) not in client.memo:
        _load_page(client, page)
    for attempt in (1, 2):
        try:
            data = client.get(url, what=what, source=NAME, headers={"Referer": page})
        except PriceSourceError as exc:
            if exc.status == 403 and attempt == 1:
                _load_page(client, page)
                continue
            raise
        html = client.content_type == "text/html" or data.lstrip()[:1] == b"<"
        if not html:
            return data
        if attempt == 1:
            _load_page(client, page)
    raise PriceSourceError(f"{what}: got an HTML page instead of a CSV report from {client.urls[-1]} "
                           "(ISO Express wants a session, or the report has moved)", url=client.urls[-1])


def fetch_day(location, day, market, client):
    base = client.base_url(NAME, DEFAULT_URL)
    stamp = f"{day:%Y%m%d}"
    if market == "DA":
        candidates = [f"{base}/static-transform/csv/histRpts/da-lmp/WW_DALMP_ISO_{stamp}.csv"]
    else:
        candidates = [f"{base}/static-transform/csv/histRpts/rt-lmp/lmp_rt_final_{stamp}.csv",
                      f"{base}/static-transform/csv/histRpts/rt-lmp/lmp_rt_prelim_{stamp}.csv"]
    for i, url in enumerate(candidates):
        try:
            data = get_report(client, base, url, f"ISO-NE {market} {day}")
            break
        except PriceSourceError as exc:
            if exc.status == 404 and i + 1 < len(candidates):
                continue  # no final report yet: fall back to the preliminary one
            raise
    table = read_isone_lmp_csv(data, market, where=client.urls[-1], location=location)
    rows = [r for r in table.rows() if r[0].astimezone(TIMEZONE).date() == day]
    if not rows:
        raise LocationError(f"ISO-NE {market} {day}: location {location!r} is not in "
                               f"{client.urls[-1]} (see `alm-sheet locations --iso isone`)",
                               url=client.urls[-1])
    return PriceTable.from_rows(rows, source=NAME, urls=[client.urls[-1]])
