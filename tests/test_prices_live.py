"""What the real ISO servers do that the first fixtures did not (issue 12), over real HTTP.

Each test here was written before the fix and failed on the code of that time (see
/work/notes/isolive.md): ERCOT LZ/LZEW rows, NYISO's new OASIS host, ISO-NE's session cookie
and "T" trailer, CAISO's one-request-per-5-s limit, NYISO off-grid and advisory RT rows,
ERCOT's spring-forward files without HE02, archive null rows and the cached document list.
"""

import datetime as dt

import pytest

from alm_sheet.prices import PriceSourceError, get_prices, locations
from alm_sheet.prices.nyiso import read_nyiso_lbmp_csv
from fixtures.prices.server import (Response, caiso_rate_limited, caiso_routes, caiso_zip,
                                    ercot_routes, fixture, isone_routes)

NYISO_RT_TODAY = "nyiso/oasis/RT_LBMP_ZONE/CSV/2026/08/15/realtime_zone-20260815.csv"


# -- 1. ERCOT load zones: LZ and LZEW are two settlement points ---------------------------
def test_ercot_rt_load_zone_and_its_energy_weighted_twin(price_server):
    lz = get_prices("ercot", "LZ_HOUSTON", "2023-08-15", markets="RT")
    ew = get_prices("ercot", "LZ_HOUSTON_EW", "2023-08-15", markets="RT")
    hub = get_prices("ercot", "HB_HOUSTON", "2023-08-15", markets="RT")
    assert len(lz) == len(ew) == 96  # one row per interval, no duplicates
    assert len({t for t in lz.interval_start}) == 96
    # The fixture's LZ row is the hub + 0.11, the LZEW row the hub + 0.23.
    assert lz.price_per_mwh[0] == pytest.approx(hub.price_per_mwh[0] + 0.11)
    assert ew.price_per_mwh[0] == pytest.approx(hub.price_per_mwh[0] + 0.23)
    assert set(lz.location) == {"LZ_HOUSTON"} and set(ew.location) == {"LZ_HOUSTON_EW"}
    assert "LZ_HOUSTON_EW" in dict(locations("ercot"))


def test_ercot_rt_archive_load_zone_and_its_energy_weighted_twin(price_server):
    lz = get_prices("ercot", "LZ_NORTH", "2022-07-12", markets="RT", partial=True)
    ew = get_prices("ercot", "LZ_NORTH_EW", "2022-07-12", markets="RT", partial=True)
    hub = get_prices("ercot", "HB_NORTH", "2022-07-12", markets="RT", partial=True)
    assert len(lz) == len(ew) == len(hub) == 95
    assert list(lz.price_per_mwh - hub.price_per_mwh) == pytest.approx([0.11] * 95)
    assert list(ew.price_per_mwh - hub.price_per_mwh) == pytest.approx([0.23] * 95)


# -- 2. NYISO's new OASIS postings host ---------------------------------------------------
def test_nyiso_da_from_the_oasis_postings_host(price_server):
    table = get_prices("nyiso", "N.Y.C.", "2026-08-15", markets="DA")
    assert len(table) == 24
    assert table.urls[-1].endswith("/nyiso-oasis/DAM_LBMP_ZONE/CSV/2026/08/15/damlbmp_zone-20260815.csv")
    # Older days too come from the new host first (gridstatus reads DA there for all dates).
    old = get_prices("nyiso", "N.Y.C.", "2020-08-15", markets="DA")
    assert "/nyiso-oasis/DAM_LBMP_ZONE/CSV/2020/08/15/" in old.urls[-1]


def test_nyiso_host_override_is_its_own_setting(price_server, monkeypatch):
    monkeypatch.setenv("ALM_SHEET_NYISO_OASIS_URL", price_server.url + "/elsewhere")
    price_server.routes["/elsewhere/DAM_LBMP_ZONE/CSV/2026/08/15/damlbmp_zone-20260815.csv"] = fixture(
        "nyiso/oasis/DAM_LBMP_ZONE/CSV/2026/08/15/damlbmp_zone-20260815.csv")
    assert "/elsewhere/" in get_prices("nyiso", "N.Y.C.", "2026-08-15", markets="DA").urls[-1]


# -- 3. ISO-NE session cookie and Referer -------------------------------------------------
def test_isone_gets_a_session_cookie_and_sends_a_referer(price_server):
    table = get_prices("isone", ".Z.NEMASSBOST", "2020-08-15", markets="DA")
    assert len(table) == 24
    csv_requests = [h for _, p, h in price_server.requests if "WW_DALMP_ISO_20200815" in p]
    assert "/isone/isoexpress/web/reports/pricing/-/tree/lmps-da-hourly" in csv_requests[-1]["Referer"]


def test_isone_html_answer_is_retried_after_a_new_cookie(price_server):
    path = "/isone/static-transform/csv/histRpts/da-lmp/WW_DALMP_ISO_20200815.csv"
    price_server.routes[path] = [
        Response(200, b"<html><body>Please enable cookies</body></html>", content_type="text/html"),
        Response(200, fixture("isone/WW_DALMP_ISO_20200815.csv"), content_type="text/csv")]
    assert len(get_prices("isone", ".Z.NEMASSBOST", "2020-08-15", markets="DA")) == 24
    assert price_server.count("WW_DALMP_ISO_20200815") == 2


def test_isone_still_html_names_the_problem(price_server):
    path = "/isone/static-transform/csv/histRpts/da-lmp/WW_DALMP_ISO_20200815.csv"
    price_server.routes[path] = Response(200, b"<html>maintenance</html>", content_type="text/html")
    with pytest.raises(PriceSourceError, match=r"HTML page instead of a CSV report.*WW_DALMP_ISO_20200815"):
        get_prices("isone", ".Z.NEMASSBOST", "2020-08-15", markets="DA")


# -- 4. ISO-NE "T" trailer and type row ---------------------------------------------------
def test_isone_real_layout_with_trailer_and_type_row(price_server):
    lines = fixture("isone/WW_DALMP_ISO_20200815.csv").decode().splitlines()
    assert lines[-1].startswith('"T"') and lines[5].startswith('"H","Date","HE","String"')
    table = get_prices("isone", ".Z.NEMASSBOST", "2020-08-15", markets="DA")
    assert len(table) == 24 and table.price_per_mwh[2] == pytest.approx(17.27)


def test_isone_file_cut_before_its_trailer_is_refused(price_server):
    path = "/isone/static-transform/csv/histRpts/da-lmp/WW_DALMP_ISO_20200815.csv"
    lines = fixture("isone/WW_DALMP_ISO_20200815.csv").decode().split("\r\n")
    price_server.routes[path] = Response(200, "\r\n".join(lines[:-3]).encode(), content_type="text/csv")
    with pytest.raises(PriceSourceError, match=r"no \"T\" trailer line \(truncated"):
        get_prices("isone", ".Z.NEMASSBOST", "2020-08-15", markets="DA")


# -- 5. CAISO: one request per 5 s, Retry-After -------------------------------------------
def test_caiso_requests_are_paced(price_server, monkeypatch):
    monkeypatch.setenv("ALM_SHEET_HTTP_CAISO_PACE", "0.5")
    # The server answers 429 to a request sooner than 0.4 s after the previous one (the
    # margin under the 0.5 s pace absorbs the time between sending and receiving).
    caiso_routes(price_server, min_gap_s=0.4)
    table = get_prices("caiso", "TH_NP15_GEN-APND", "2023-08-15", markets=("DA", "RT"))
    assert len(table.select(market="DA")) == 24 and len(table.select(market="RT")) == 288
    times = [t for t, p, _ in price_server.requests if "SingleZip" in p]
    assert len(times) == 2 and times[1] - times[0] >= 0.4


def test_caiso_default_pace_is_5_s(monkeypatch, tmp_path):
    from alm_sheet.prices import http

    monkeypatch.setenv("ALM_SHEET_CONFIG", str(tmp_path / "none.ini"))
    monkeypatch.delenv("ALM_SHEET_HTTP_CAISO_PACE", raising=False)
    assert http.pace_s("caiso") == 5.0 and http.pace_s("ercot") == 0.0


def test_retry_after_header_is_honoured(price_server):
    path = "/caiso/oasisapi/SingleZip"
    price_server.routes[path] = [caiso_rate_limited(retry_after=1), caiso_zip("dam_TH_NP15_20230815.zip")]
    get_prices("caiso", "TH_NP15_GEN-APND", "2023-08-15", markets="DA")
    times = [t for t, p, _ in price_server.requests if "SingleZip" in p]
    assert len(times) == 2 and times[1] - times[0] >= 1.0


def test_caiso_429_text_retry_after_5_seconds_is_honoured(price_server):
    # The real answer names the wait only in its text, without a Retry-After header.
    path = "/caiso/oasisapi/SingleZip"
    price_server.routes[path] = [caiso_rate_limited(), caiso_zip("dam_TH_NP15_20230815.zip")]
    get_prices("caiso", "TH_NP15_GEN-APND", "2023-08-15", markets="DA")
    times = [t for t, p, _ in price_server.requests if "SingleZip" in p]
    assert len(times) == 2 and times[1] - times[0] >= 5.0


def test_a_very_long_retry_after_is_reported_not_slept(price_server):
    price_server.routes["/caiso/oasisapi/SingleZip"] = caiso_rate_limited(retry_after=3600)
    with pytest.raises(PriceSourceError, match=r"HTTP 429 .*asks to retry after 3600 s"):
        get_prices("caiso", "TH_NP15_GEN-APND", "2023-08-15", markets="DA")
    assert price_server.count("SingleZip") == 1


def test_caiso_real_no_data_answer(price_server):
    with pytest.raises(PriceSourceError, match=r"OASIS error 1000: No data returned"):
        get_prices("caiso", "TH_SP15_GEN-APND", "2023-08-15", markets="DA")


# -- 6. NYISO RT: off-grid dispatch intervals and 15-min advisory rows --------------------
def test_nyiso_rt_off_grid_and_advisory_rows():
    table = read_nyiso_lbmp_csv(fixture(NYISO_RT_TODAY), "RT", location="N.Y.C.")
    starts = [t.replace(tzinfo=None) for t in table.interval_start]
    # RTD intervals only, on the 5-minute grid, the last one ending 14:35; no advisory rows.
    assert all(t.minute % 5 == 0 and t.second == 0 for t in starts)
    assert set(table.interval_min.tolist()) == {5}
    assert starts[-1] == dt.datetime(2026, 8, 15, 14, 30) and len(starts) == 14 * 12 + 7
    # 10:05-10:10 held two dispatches: 10:05-10:07:30 at 26.25, 10:07:30-10:10 at 20.25.
    k = starts.index(dt.datetime(2026, 8, 15, 10, 5))
    assert table.price_per_mwh[k] == pytest.approx((26.25 + 20.25) / 2)


def test_nyiso_rt_today_from_the_new_host_partial(price_server):
    table = get_prices("nyiso", "N.Y.C.", "2026-08-15", markets="RT", partial=True)
    assert len(table) == 14 * 12 + 7 and table.missing
    assert "missing 113 of 288 5-min intervals" in table.missing[0]
    assert max(t.replace(tzinfo=None) for t in table.interval_start) == dt.datetime(2026, 8, 15, 14, 30)


def test_nyiso_rt_today_uses_current_csv_for_the_newest_interval(price_server, monkeypatch):
    from alm_sheet.prices import nyiso

    monkeypatch.setattr(nyiso, "_today", lambda: dt.date(2026, 8, 15))
    table = get_prices("nyiso", "N.Y.C.", "2026-08-15", markets="RT", partial=True)
    assert price_server.count("RT_LBMP_ZONE/CSV/current.csv") == 1
    assert len(table) == 14 * 12 + 7 and not any("current.csv" in u for u in table.urls)
    # current.csv one interval behind the daily file (newest ends 14:30): the daily file's
    # 14:35 row ends off the quarter hour, so it is a dispatch, not an advisory row; the
    # quarter-hour rows from 14:45 on are still dropped. Same result as an up-to-date current.csv.
    lag = fixture("nyiso/oasis/RT_LBMP_ZONE/CSV/current.csv").decode().replace("14:35:00", "14:30:00")
    price_server.routes["/nyiso-oasis/RT_LBMP_ZONE/CSV/current.csv"] = lag.encode()
    lag = get_prices("nyiso", "N.Y.C.", "2026-08-15", markets="RT", partial=True, refresh=True)
    ends = [(t.astimezone(dt.timezone.utc) + dt.timedelta(minutes=5)) for t in lag.interval_start]
    assert max(ends).astimezone(nyiso.TIMEZONE).strftime("%H:%M") == "14:35"
    assert lag.rows() == table.rows()


# -- 7. ERCOT edge cases ------------------------------------------------------------------
def test_ercot_spring_forward_file_without_he02(price_server):
    ercot_routes(price_server, dam_list="doclist_12331_dst.json")
    table = get_prices("ercot", "HB_HOUSTON", "2024-03-10", markets="DA")
    assert len(table) == 23
    # HE03 is the hour ending 03:00 CDT, i.e. 01:00-02:00 CST.
    assert [t.isoformat() for t in table.interval_start[:3]] == [
        "2024-03-10T00:00:00-06:00", "2024-03-10T01:00:00-06:00", "2024-03-10T03:00:00-05:00"]


def test_ercot_archive_spring_forward_without_he02(price_server):
    table = get_prices("ercot", "HB_HOUSTON", "2022-03-13", markets="DA")
    assert len(table) == 23 and table.row_source[0] == "ERCOT_NP4-180"
    assert [t.isoformat() for t in table.interval_start[1:3]] == [
        "2022-03-13T01:00:00-06:00", "2022-03-13T03:00:00-05:00"]


def test_ercot_archive_null_row_is_skipped(price_server):
    part = get_prices("ercot", "HB_NORTH", "2022-07-12", markets="RT", partial=True)
    assert len(part) == 95


def test_ercot_document_list_has_a_cache_buster(price_server):
    get_prices("ercot", "HB_HOUSTON", "2023-08-15", markets="DA")
    lists = [p for p in price_server.hits if "IceDocListJsonWS" in p]
    assert lists and all("&_=" in p for p in lists)


# -- alm-sheet sources check --------------------------------------------------------------
def test_sources_check_one_line_per_source(price_server, run_cli, monkeypatch):
    """Healthy (ERCOT), an HTML answer (ISO-NE), 429 (CAISO) and moved (NYISO: 404 everywhere)."""
    monkeypatch.setenv("ALM_SHEET_HTTP_RETRIES", "0")
    html = Response(200, b"<html><body>Site maintenance</body></html>", content_type="text/html")
    price_server.routes["/isone/static-transform/csv/histRpts/da-lmp/WW_DALMP_ISO_20230815.csv"] = html
    price_server.routes["/caiso/oasisapi/SingleZip"] = caiso_rate_limited(retry_after=0)
    for path in [p for p in price_server.routes if p.startswith(("/nyiso/", "/nyiso-oasis/"))]:
        del price_server.routes[path]
    code, out, err = run_cli("sources", "check", "--date", "2023-08-15")
    lines = out.splitlines()
    assert code == 5 and len(lines) == 5, out
    by_label = {l.split()[0]: l for l in lines[:4]}
    assert by_label["ERCOT"].split()[1:3] == ["ok", "ok"] and "24 hours parsed" in by_label["ERCOT"]
    assert by_label["ISO-NE"].split()[1:3] == ["FAIL", "HTML"]
    assert by_label["NYISO"].split()[1:3] == ["FAIL", "moved"] and "HTTP 404" in by_label["NYISO"]
    assert by_label["CAISO"].split()[1:3] == ["FAIL", "rate-limited"] and "429" in by_label["CAISO"]
    assert all(" s  " in l for l in lines[:4])  # how long each took
    assert lines[4] == ("verdict: 3 of 4 sources failing: ISO-NE (HTML), NYISO (moved), "
                        "CAISO (rate-limited)")


def test_sources_check_one_healthy_source(price_server, run_cli):
    code, out, _ = run_cli("sources", "check", "--iso", "ercot", "--date", "2023-08-15")
    assert code == 0 and out.splitlines()[-1] == "verdict: 1 source healthy"
    code, out, _ = run_cli("sources", "check", "--iso", "caiso", "--date", "2023-08-15")
    assert code == 0 and "CAISO   ok" in out


def test_sources_check_unreachable(price_server, run_cli, monkeypatch):
    monkeypatch.setenv("ALM_SHEET_HTTP_RETRIES", "0")
    monkeypatch.setenv("ALM_SHEET_ISONE_URL", "http://127.0.0.1:9/isone")  # nothing listens there
    code, out, _ = run_cli("sources", "check", "--iso", "isone", "--date", "2020-08-15")
    assert code == 5 and out.splitlines()[0].split()[1:3] == ["FAIL", "unreachable"]


def test_sources_check_bad_date(run_cli):
    code, _, err = run_cli("sources", "check", "--date", "yesterday")
    assert code == 2 and "--date" in err


def test_sources_check_names_a_format_change(price_server, run_cli):
    import io
    import zipfile

    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:  # ERCOT renamed a column
        zf.writestr("cdr.00012331.DAMSPNP4190.csv",
                    "DeliveryDate,HourEnding,SettlementPointName,SettlementPointPrice,DSTFlag\n"
                    "08/15/2023,01:00,HB_HOUSTON,27.20,N\n")
    download = price_server.routes["/ercot/misdownload/servlets/mirDownload"]
    price_server.routes["/ercot/misdownload/servlets/mirDownload"] = (
        lambda q: Response(200, buf.getvalue()) if q.get("doclookupId") == "929370110" else download(q))
    code, out, _ = run_cli("sources", "check", "--iso", "ercot", "--date", "2023-08-15")
    first = out.splitlines()[0]
    assert code == 5 and first.split()[1:3] == ["FAIL", "format"]
    assert "no column 'SettlementPoint' in the header" in first and "has the format changed?" in first
