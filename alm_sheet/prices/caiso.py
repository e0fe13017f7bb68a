"""CAISO LMPs from the public OASIS API (no account needed).

``<base>/oasisapi/SingleZip?queryname=...&startdatetime=YYYYMMDDTHH:MM-0000&enddatetime=...
&version=...&market_run_id=...&node=<node>&resultformat=6`` returns a zip with one CSV
(``resultformat=6``), or a zip with an ``INVALID_REQUEST.xml``-style error message.

* DA: ``queryname=PRC_LMP``, ``market_run_id=DAM``, ``version=12``: hourly.
* RT: ``queryname=PRC_INTVL_LMP``, ``market_run_id=RTM``, ``version=3``: 5-minute real-time
  dispatch; averaged to hourly by :meth:`PriceTable.to_hourly`.

Columns include ``INTERVALSTARTTIME_GMT``, ``INTERVALENDTIME_GMT`` (ISO 8601, GMT),
``OPR_DT``, ``OPR_HR``, ``NODE``, ``MARKET_RUN_ID``, ``LMP_TYPE`` (one row per component:
``LMP`` total, ``MCE`` energy, ``MCC`` congestion, ``MCL`` loss, ``MGHG`` greenhouse gas) and
the value in ``MW`` (PRC_LMP) or ``VALUE`` (PRC_INTVL_LMP), $/MWh. Only ``LMP`` rows are used.
Times are converted to America/Los_Angeles. OASIS allows one request every 5 s and answers
429 ("retry after 5 seconds") to a faster one: requests to CAISO are paced 5 s apart by
default (``ALM_SHEET_HTTP_CAISO_PACE`` / ``caiso_pace_s``), and a 429 waits as long as it asks
(:mod:`alm_sheet.prices.http`). A query without data is answered with a zip holding an XML
report (``ERR_CODE`` 1000, "No data returned for the specified selection"), named
``...xml.zip`` in ``Content-Disposition``; its message is raised as the error.

Base URL ``https://oasis.caiso.com``, override with ``ALM_SHEET_CAISO_URL``.
"""

import datetime as dt
import re

from ._files import all_members, bad, csv_rows, decode, header_index, to_float
from ._time import UTC, day_bounds_utc, zone
from .errors import LocationError, PriceSourceError
from .table import PriceTable

NAME = "caiso"
LABEL = "CAISO"
TIMEZONE = zone("America/Los_Angeles")
DEFAULT_URL = "https://oasis.caiso.com"
INTERVAL_MIN = {"DA": 60, "RT": 5}
QUERIES = {"DA": ("PRC_LMP", "DAM", 12), "RT": ("PRC_INTVL_LMP", "RTM", 3)}

LOCATIONS = {
    "TH_NP15_GEN-APND": "NP15 trading hub (Northern California)",
    "TH_SP15_GEN-APND": "SP15 trading hub (Southern California)",
    "TH_ZP26_GEN-APND": "ZP26 trading hub (Central California)",
    "DLAP_PGAE-APND": "PG&E default load aggregation point",
    "DLAP_SCE-APND": "SCE default load aggregation point",
    "DLAP_SDGE-APND": "SDG&E default load aggregation point",
    "DLAP_VEA-APND": "VEA default load aggregation point",
}


def get_caiso_prices(location, start_date, days=1, markets=("DA", "RT"), **kwargs):
    """CAISO prices at a node; see :func:`alm_sheet.prices.get_prices`."""
    from .fetch import get_prices
    return get_prices(NAME, location, start_date, days=days, markets=markets, **kwargs)


def read_caiso_oasis_zip(data, market, where="CAISO OASIS answer", location=None):
    """Parse an OASIS SingleZip answer (zip bytes) into a PriceTable of ``LMP`` rows."""
    members = all_members(data, where)
    csvs = {n: b for n, b in members.items() if n.lower().endswith(".csv")}
    if not csvs:
        xml = next((b for n, b in members.items() if n.lower().endswith(".xml")), b"")
        text = decode(xml, where) if xml else ""
        m = re.search(r"<(?:\w+:)?ERR_DESC>(.*?)</(?:\w+:)?ERR_DESC>", text, re.S)
        code = re.search(r"<(?:\w+:)?ERR_CODE>(.*?)</(?:\w+:)?ERR_CODE>", text, re.S)
        if m:
            raise PriceSourceError(f"{where}: OASIS error {code.group(1).strip() if code else ''}: "
                                   f"{m.group(1).strip()}".replace("  ", " "), url=where)
        raise PriceSourceError(f"{where}: the zip holds no CSV file", url=where)
    rows = []
    for name in sorted(csvs):
        rows.extend(_read_csv(csvs[name], market, f"{where}!{name}", location))
    return PriceTable.from_rows(rows, source=NAME, urls=[where])


def _read_csv(body, market, where, location):
    it = csv_rows(body, where)
    first = next(it, None)
    if first is None:
        return []
    header = first[1]
    idx = header_index(header, {"start": ["INTERVALSTARTTIME_GMT"], "end": ["INTERVALENDTIME_GMT"],
                                "node": ["NODE", "NODE_ID"], "type": ["LMP_TYPE"],
                                "value": ["MW", "VALUE", "PRC"]}, where, first[0])
    out = []
    for lineno, r in it:
        if len(r) < len(header):
            raise bad(where, lineno, f"expected {len(header)} fields, found {len(r)} (truncated?)")
        if r[idx["type"]].upper() != "LMP":
            continue
        if location is not None and r[idx["node"]] != location:
            continue
        try:
            start = dt.datetime.fromisoformat(r[idx["start"]].replace("Z", "+00:00"))
            end = dt.datetime.fromisoformat(r[idx["end"]].replace("Z", "+00:00"))
        except ValueError:
            raise bad(where, lineno, f"interval time {r[idx['start']]!r} is not ISO 8601") from None
        if start.tzinfo is None:
            start, end = start.replace(tzinfo=UTC), end.replace(tzinfo=UTC)
        minutes = int((end - start).total_seconds() // 60)
        if minutes not in (5, 15, 60):
            raise bad(where, lineno, f"interval of {minutes} minutes is not 5, 15 or 60")
        out.append((start.astimezone(TIMEZONE), minutes, market, r[idx["node"]],
                    to_float(r[idx["value"]], where, lineno, "price"),
                    "CAISO_PRC_LMP" if market == "DA" else "CAISO_PRC_INTVL_LMP"))
    return out


def fetch_day(location, day, market, client):
    base = client.base_url(NAME, DEFAULT_URL)
    start, end = day_bounds_utc(day, TIMEZONE)
    query, run, version = QUERIES[market]
    params = {"queryname": query, "startdatetime": f"{start:%Y%m%dT%H:%M}-0000",
              "enddatetime": f"{end:%Y%m%dT%H:%M}-0000", "version": version,
              "market_run_id": run, "node": location, "resultformat": 6}
    data = client.get(f"{base}/oasisapi/SingleZip", params=params, what=f"CAISO {market} {day}",
                      source=NAME)
    where = client.urls[-1]
    table = read_caiso_oasis_zip(data, market, where=where, location=location)
    rows = {r[0].astimezone(UTC): r for r in table.rows() if r[0].astimezone(TIMEZONE).date() == day}
    if not rows:
        raise LocationError(f"CAISO {market} {day}: node {location!r} is not in {where} "
                               "(see `alm-sheet locations --iso caiso`)", url=where)
    return PriceTable.from_rows(rows.values(), source=NAME, urls=[where])
