"""ERCOT settlement point prices from the public MIS document lists (no account needed).

Recent days (ERCOT keeps a few days to a few weeks in the lists):

* DA: report NP4-190-CD "DAM Settlement Point Prices" (reportTypeId 12331), one zipped CSV per
  operating day, posted around 13:30 the day before: ``DeliveryDate,HourEnding,SettlementPoint,
  SettlementPointPrice,DSTFlag``.
* RT: report NP6-905-CD "Settlement Point Prices at Resource Nodes, Hubs and Load Zones"
  (reportTypeId 12301), one zipped CSV per 15-minute interval:
  ``DeliveryDate,DeliveryHour,DeliveryInterval,SettlementPointName,SettlementPointType,
  SettlementPointPrice,DSTFlag``.

Older days come from the yearly archives (hubs and load zones only), one xlsx per year in a
zip with a sheet per month: NP4-180-ER ``DAMLZHBSPP_<year>`` (reportTypeId 13060) and NP6-785-ER
``RTMLZHBSPP_<year>`` (reportTypeId 13061).

List: ``<base>/misapp/servlets/IceDocListJsonWS?reportTypeId=<id>``; file:
``<base>/misdownload/servlets/mirDownload?doclookupId=<DocID>``. Base URL
``https://www.ercot.com``, override with ``ALM_SHEET_ERCOT_URL``. (The newer
``api.ercot.com`` public API needs an account and key, so it is not used.)

Load zones appear twice in the RT files and the RT archive: ``SettlementPointType`` ``LZ``
(the zone's price) and ``LZEW`` (energy weighted). The LZEW row is named ``<zone>_EW``
(e.g. ``LZ_HOUSTON_EW``), as gridstatus names it, so each name has one price per interval.

The document list is asked for with a cache-buster parameter (``&_=<unix time>``) so that a
cache between here and ERCOT cannot hand back an old list. ``PublishDate`` is read as Central
wall-clock time (its offset is dropped: ERCOT does not always write the right one, e.g. in
the repeated hour, whose second-pass files carry ``xhr`` in their names).

Times: Hour Ending ``HE`` covers ``HE-1``..``HE`` local prevailing time (America/Chicago);
``DeliveryInterval`` 1-4 are the quarter hours of ``DeliveryHour``. On the fall-back day the
repeated hour (HE 02) appears twice: ``DSTFlag``/``Repeated Hour Flag`` ``N`` is the first
(CDT) pass, ``Y`` the second (CST). On the spring-forward day most files leave out HE 03 (the
hour starting at the skipped 02:00); some leave out HE 02 instead and keep HE 03, which is
then read as the hour *ending* 03:00 CDT, i.e. 01:00-02:00 CST (as gridstatus does).
The yearly archives hold one row without hour and interval per year: it is skipped.
"""

import datetime as dt
import io
import re
import time

from . import cache
from ._files import bad, csv_rows, decode, header_index, to_float, unzip
from ._time import UTC, localize, zone
from .errors import LocationError, PriceSourceError
from .table import PriceTable

NAME = "ercot"
LABEL = "ERCOT"
TIMEZONE = zone("America/Chicago")
DEFAULT_URL = "https://www.ercot.com"
INTERVAL_MIN = {"DA": 60, "RT": 15}
REPORT_DAM = 12331
REPORT_RTM = 12301
REPORT_DAM_ARCHIVE = 13060
REPORT_RTM_ARCHIVE = 13061

LOCATIONS = {
    "HB_HOUSTON": "Houston hub",
    "HB_NORTH": "North hub",
    "HB_SOUTH": "South hub",
    "HB_WEST": "West hub",
    "HB_PAN": "Panhandle hub",
    "HB_BUSAVG": "Hub bus average",
    "HB_HUBAVG": "Hub average",
    "LZ_HOUSTON": "Houston load zone",
    "LZ_NORTH": "North load zone",
    "LZ_SOUTH": "South load zone",
    "LZ_WEST": "West load zone",
    "LZ_AEN": "Austin Energy load zone",
    "LZ_CPS": "CPS Energy (San Antonio) load zone",
    "LZ_LCRA": "LCRA load zone",
    "LZ_RAYBN": "Rayburn load zone",
}
# The energy-weighted load zone prices (RT only: type LZEW in the files).
LOCATIONS.update({f"{k}_EW": f"{v}, energy weighted (RT only)"
                  for k, v in list(LOCATIONS.items()) if k.startswith("LZ_")})

_RTM_NAME = re.compile(r"SPPHLZNP6905_(?:retry_)?(\d{8})_(\d{4})", re.IGNORECASE)


def get_ercot_prices(location, start_date, days=1, markets=("DA", "RT"), **kwargs):
    """ERCOT prices at a settlement point; see :func:`alm_sheet.prices.get_prices`."""
    from .fetch import get_prices
    return get_prices(NAME, location, start_date, days=days, markets=markets, **kwargs)


# -- parsing --------------------------------------------------------------------------------
def _start(day_text, hour, interval, repeated, where, lineno, he02_absent=False):
    """Interval start from delivery date, hour ending (1-24), quarter (1-4 or None).

    ``he02_absent``: the file has no hour ending 02 on this day, so on the spring-forward
    day hour ending 03 is the hour before the change (read from its end, 03:00 CDT)."""
    try:
        day = dt.datetime.strptime(day_text, "%m/%d/%Y").date()
    except ValueError:
        raise bad(where, lineno, f"delivery date {day_text!r} is not MM/DD/YYYY") from None
    if not 1 <= hour <= 24:
        raise bad(where, lineno, f"hour ending {hour} is out of range 1-24")
    minute = 0 if interval is None else 15 * (interval - 1)
    if interval is not None and not 1 <= interval <= 4:
        raise bad(where, lineno, f"delivery interval {interval} is out of range 1-4")
    naive = dt.datetime.combine(day, dt.time(0)) + dt.timedelta(hours=hour - 1, minutes=minute)
    flag = str(repeated).strip().upper()
    if flag not in ("Y", "N", ""):
        raise bad(where, lineno, f"DSTFlag {repeated!r} is not Y or N")
    try:
        return day, localize(naive, TIMEZONE, fold=1 if flag == "Y" else 0)
    except ValueError as exc:
        if he02_absent and hour == 3:
            end = localize(naive + dt.timedelta(hours=1), TIMEZONE)
            return day, (end.astimezone(UTC) - dt.timedelta(hours=1)).astimezone(TIMEZONE)
        raise bad(where, lineno, str(exc)) from None


def _hour(text, where, lineno):
    text = str(text).strip()
    m = re.fullmatch(r"(\d{1,2})(?::00)?", text)
    if not m:
        raise bad(where, lineno, f"hour {text!r} is not HH:00 or a number")
    return int(m.group(1))


def point_name(name, point_type):
    """The location name of a settlement point row: ``LZ_X_EW`` for an LZEW (energy-weighted
    load zone) row, the name itself otherwise."""
    t = str(point_type or "").strip().upper()
    return f"{name}_EW" if t in ("LZEW", "LZ_DCEW") else name


def read_ercot_dam_csv(data, where="ERCOT DAM file", location=None, day=None):
    """Parse an NP4-190-CD CSV (bytes or text) into an hourly DA :class:`PriceTable`."""
    rows = []
    it = csv_rows(data, where)
    first = next(it, None)
    if first is None:
        raise PriceSourceError(f"{where} is empty", url=where)
    idx = header_index(first[1], {
        "date": ["DeliveryDate"], "he": ["HourEnding"], "sp": ["SettlementPoint"],
        "price": ["SettlementPointPrice"], "dst": ["DSTFlag"]}, where, first[0])
    kept = []
    hours = {}
    for lineno, r in it:
        if len(r) < len(first[1]):
            raise bad(where, lineno, f"expected {len(first[1])} fields, found {len(r)} (truncated?)")
        he = _hour(r[idx["he"]], where, lineno)
        hours.setdefault(r[idx["date"]], set()).add(he)
        if location is not None and r[idx["sp"]] != location:
            continue
        kept.append((lineno, r, he))
    for lineno, r, he in kept:
        d, start = _start(r[idx["date"]], he, None, r[idx["dst"]], where, lineno,
                          he02_absent=2 not in hours[r[idx["date"]]])
        if day is not None and d != day:
            continue
        rows.append((start, 60, "DA", r[idx["sp"]],
                     to_float(r[idx["price"]], where, lineno, "SettlementPointPrice"), "ERCOT_NP4-190"))
    return PriceTable.from_rows(rows, source=NAME, urls=[where])


def read_ercot_rtm_csv(data, where="ERCOT RTM file", location=None, day=None):
    """Parse an NP6-905-CD CSV (bytes or text) into a 15-minute RT :class:`PriceTable`."""
    rows = []
    it = csv_rows(data, where)
    first = next(it, None)
    if first is None:
        raise PriceSourceError(f"{where} is empty", url=where)
    idx = header_index(first[1], {
        "date": ["DeliveryDate"], "hour": ["DeliveryHour"], "interval": ["DeliveryInterval"],
        "sp": ["SettlementPointName", "SettlementPoint"], "price": ["SettlementPointPrice"],
        "dst": ["DSTFlag"]}, where, first[0])
    kind = header_index(first[1], {"type": ["SettlementPointType"]}, where, first[0]) \
        if "settlementpointtype" in [h.lower() for h in first[1]] else {}
    kept = []
    hours = {}
    for lineno, r in it:
        if len(r) < len(first[1]):
            raise bad(where, lineno, f"expected {len(first[1])} fields, found {len(r)} (truncated?)")
        hour = _hour(r[idx["hour"]], where, lineno)
        hours.setdefault(r[idx["date"]], set()).add(hour)
        name = point_name(r[idx["sp"]], r[kind["type"]] if kind else "")
        if location is not None and name != location:
            continue
        kept.append((lineno, r, hour, name))
    for lineno, r, hour, name in kept:
        d, start = _start(r[idx["date"]], hour, _hour(r[idx["interval"]], where, lineno),
                          r[idx["dst"]], where, lineno, he02_absent=2 not in hours[r[idx["date"]]])
        if day is not None and d != day:
            continue
        rows.append((start, 15, "RT", name,
                     to_float(r[idx["price"]], where, lineno, "SettlementPointPrice"), "ERCOT_NP6-905"))
    return PriceTable.from_rows(rows, source=NAME, urls=[where])


def read_ercot_archive_xlsx(data, market, where="ERCOT archive", location=None, month=None):
    """Parse a yearly NP4-180-ER (DA) or NP6-785-ER (RT) workbook (bytes of the xlsx).

    ``month`` (1-12) reads only that month's sheet; the sheets are named Jan..Dec.
    """
    import openpyxl  # edge dependency, only needed for archives

    try:
        wb = openpyxl.load_workbook(io.BytesIO(data), read_only=True, data_only=True)
    except Exception as exc:  # noqa: BLE001 - openpyxl raises many types for a bad file
        raise PriceSourceError(f"{where} is not a readable xlsx workbook: {exc}", url=where) from None
    try:
        sheets = wb.sheetnames
        if month is not None:
            abbr = dt.date(2000, month, 1).strftime("%b").lower()
            sheets = [s for s in sheets if s.strip().lower()[:3] == abbr]
            if not sheets:
                raise PriceSourceError(f"{where}: no sheet for {abbr.title()} "
                                       f"(sheets: {', '.join(wb.sheetnames)})", url=where)
        rows = []
        for name in sheets:
            rows.extend(_archive_sheet(wb[name], market, f"{where}, sheet {name}", location))
    finally:
        wb.close()
    return PriceTable.from_rows(rows, source=NAME, urls=[where])


def _archive_sheet(ws, market, where, location):
    it = ws.iter_rows(values_only=True)
    header = next(it, None)
    if header is None:
        return []
    header = [str(h or "").strip() for h in header]
    spec = {"date": ["Delivery Date"], "sp": ["Settlement Point Name", "Settlement Point"],
            "price": ["Settlement Point Price"], "dst": ["Repeated Hour Flag", "DSTFlag"]}
    if market == "DA":
        spec["he"] = ["Hour Ending"]
    else:
        spec["he"] = ["Delivery Hour"]
        spec["interval"] = ["Delivery Interval"]
    idx = header_index(header, spec, where, 1)
    kind = header.index("Settlement Point Type") if "Settlement Point Type" in header else None
    kept = []
    hours = {}
    for rowno, r in enumerate(it, start=2):
        if r is None or all(v is None or str(v).strip() == "" for v in r):
            continue
        if all(r[idx[k]] is None or str(r[idx[k]]).strip() == "" for k in ("he", "interval") if k in idx):
            continue  # the archive's one row per year without hour and interval
        date_value = r[idx["date"]]
        date_text = (date_value.strftime("%m/%d/%Y") if isinstance(date_value, (dt.date, dt.datetime))
                     else str(date_value).strip())
        hour = _hour(r[idx["he"]] if not isinstance(r[idx["he"]], float) else int(r[idx["he"]]),
                     where, rowno)
        hours.setdefault(date_text, set()).add(hour)
        name = point_name(str(r[idx["sp"]]).strip(), r[kind] if kind is not None else "")
        if location is not None and name != location:
            continue
        kept.append((rowno, r, date_text, hour, name))
    out = []
    for rowno, r, date_text, hour, name in kept:
        interval = None if market == "DA" else _hour(int(r[idx["interval"]]) if isinstance(
            r[idx["interval"]], float) else r[idx["interval"]], where, rowno)
        _, start = _start(date_text, hour, interval, r[idx["dst"]] or "N", where, rowno,
                          he02_absent=2 not in hours[date_text])
        out.append((start, 60 if market == "DA" else 15, market, name,
                    to_float(r[idx["price"]], where, rowno, "Settlement Point Price"),
                    "ERCOT_NP4-180" if market == "DA" else "ERCOT_NP6-785"))
    return out


# -- document lists -------------------------------------------------------------------------
def _doc_list(client, report_type):
    key = ("ercot-doclist", report_type)
    if key not in client.memo:
        base = client.base_url(NAME, DEFAULT_URL)
        url = f"{base}/misapp/servlets/IceDocListJsonWS"
        # The cache-buster keeps a proxy or CDN from answering with an old list.
        data = client.get_json(url, params={"reportTypeId": report_type, "_": int(time.time())},
                               what=f"ERCOT document list {report_type}", source=NAME)
        try:
            docs = data["ListDocsByRptTypeRes"].get("DocumentList") or []
        except (KeyError, TypeError, AttributeError):
            raise PriceSourceError(f"ERCOT document list {report_type} ({client.urls[-1]}): "
                                   "no ListDocsByRptTypeRes.DocumentList", url=client.urls[-1]) from None
        if isinstance(docs, dict):  # a single document comes back as an object
            docs = [docs]
        out = []
        for entry in docs:
            doc = entry.get("Document", entry) if isinstance(entry, dict) else None
            if not doc or "DocID" not in doc:
                continue
            try:
                published = dt.datetime.fromisoformat(doc.get("PublishDate", ""))
            except ValueError:
                continue
            # Central wall-clock time; the written offset is not trusted (see the docstring).
            fold = 1 if "xhr" in doc.get("FriendlyName", "").lower() else 0
            published = published.replace(tzinfo=TIMEZONE, fold=fold)
            out.append({"id": str(doc["DocID"]), "friendly": doc.get("FriendlyName", ""),
                        "name": doc.get("ConstructedName", ""), "published": published})
        client.memo[key] = out
    return client.memo[key]


def _download(client, doc, what):
    base = client.base_url(NAME, DEFAULT_URL)
    url = f"{base}/misdownload/servlets/mirDownload"
    data = client.get(url, params={"doclookupId": doc["id"]}, what=what, source=NAME)
    return data, client.urls[-1]


def _is_csv(doc):
    return doc["friendly"].lower().endswith("_csv") or doc["name"].lower().endswith("_csv.zip")


def _csv_member(data, where):
    members = unzip(data, where)
    if not members:
        raise PriceSourceError(f"{where}: the zip holds no CSV file", url=where)
    name = sorted(members)[0]
    return decode(members[name], where)


# -- fetching -------------------------------------------------------------------------------
def fetch_day(location, day, market, client):
    """Intervals of local ``day`` at ``location``: recent lists first, then the yearly archive."""
    if market == "DA":
        docs = [d for d in _doc_list(client, REPORT_DAM) if _is_csv(d)]
        # The DAM for day D is posted on D-1; a later posting for the same day is a correction.
        wanted = sorted((d for d in docs if d["published"].astimezone(TIMEZONE).date()
                         == day - dt.timedelta(days=1)), key=lambda d: d["published"])
        newest = max((d["published"].astimezone(TIMEZONE).date() for d in docs), default=None)
        parse = read_ercot_dam_csv
    else:
        docs = [d for d in _doc_list(client, REPORT_RTM) if _is_csv(d)]
        wanted = sorted((d for d in docs if _rtm_belongs(d, day)), key=lambda d: d["published"])
        newest = max((_rtm_time(d).date() for d in docs if _rtm_time(d)), default=None)
        parse = read_ercot_rtm_csv
    if not wanted:
        if newest is not None and (day > newest if market == "RT" else day - dt.timedelta(days=1) > newest):
            raise PriceSourceError(
                f"ERCOT {market} {location} {day}: not published yet (the newest "
                f"{'DAM' if market == 'DA' else 'RTM'} file in the ERCOT list is from {newest})")
        return _from_archive(location, day, market, client)
    tables = []
    for doc in wanted:
        data, url = _download(client, doc, f"ERCOT {market} {day}")
        text = _csv_member(data, url)
        tables.append(parse(text, where=url, location=location, day=day))
    rows = {}
    for t in tables:  # later postings (corrections, retries) replace earlier ones
        for r in t.rows():
            rows[r[0].astimezone(UTC)] = r
    if not rows:
        raise LocationError(
            f"ERCOT {market} {day}: settlement point {location!r} is not in {tables[-1].urls[-1]}"
            + _known_hint(location), url=tables[-1].urls[-1])
    return PriceTable.from_rows(rows.values(), source=NAME, urls=[t.urls[-1] for t in tables])


def _known_hint(location):
    if location.upper() in LOCATIONS and location not in LOCATIONS:
        return f" (names are upper case: {location.upper()})"
    return " (see `alm-sheet locations --iso ercot`)"


def _rtm_time(doc):
    m = _RTM_NAME.search(doc["friendly"]) or _RTM_NAME.search(doc["name"])
    if not m:
        return None
    return dt.datetime.strptime(m.group(1) + m.group(2), "%Y%m%d%H%M")


def _rtm_belongs(doc, day):
    """The file name carries the interval *end* (local wall clock): 00:15 .. 24:00 of ``day``."""
    t = _rtm_time(doc)
    if t is None:
        return False
    return (t.date() == day and t.time() != dt.time(0)) or (
        t.date() == day + dt.timedelta(days=1) and t.time() == dt.time(0))


def _from_archive(location, day, market, client):
    report = REPORT_DAM_ARCHIVE if market == "DA" else REPORT_RTM_ARCHIVE
    stem = ("DAMLZHBSPP_" if market == "DA" else "RTMLZHBSPP_") + str(day.year)
    docs = [d for d in _doc_list(client, report)
            if stem.lower() in (d["friendly"] + d["name"]).lower()]
    if not docs:
        raise PriceSourceError(
            f"ERCOT {market} {day}: older than the recent-file list and no {stem} archive "
            f"in report {report} ({client.urls[-1] if client.urls else ''})")
    doc = max(docs, key=lambda d: d["published"])
    key = ("ercot-archive", report, doc["id"], day.month, location)
    if key not in client.memo:
        blob_key = f"{report}-{doc['id']}.zip"
        data = cache.load_blob(NAME, blob_key)
        where = f"ERCOT archive {stem} (doclookupId={doc['id']})"
        if data is None:
            data, where = _download(client, doc, f"ERCOT {market} archive {stem}")
            members = unzip(data, where, suffixes=(".xlsx",))  # validate before caching
            cache.store_blob(NAME, blob_key, data)
        else:
            members = unzip(data, where, suffixes=(".xlsx",))
        if not members:
            raise PriceSourceError(f"{where}: the zip holds no xlsx workbook", url=where)
        xlsx = members[sorted(members)[0]]
        client.memo[key] = read_ercot_archive_xlsx(xlsx, market, where=where,
                                                   location=location, month=day.month)
    table = client.memo[key]
    rows = [r for r in table.rows() if r[0].astimezone(TIMEZONE).date() == day]
    if not rows:
        any_loc = any(True for _ in table.rows())
        if not any_loc:
            raise LocationError(
                f"ERCOT {market} {day}: {location!r} is not in the {stem} archive (it has hubs "
                f"and load zones only){_known_hint(location)}", url=table.urls[-1])
    return PriceTable.from_rows(rows, source=NAME, urls=list(table.urls))
