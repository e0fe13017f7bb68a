"""Parity with gridstatus: its own download and parsing code and alm-sheet's read every fixture
and must give the same hours and prices.

gridstatus (a test dependency; it needs pandas, alm-sheet does not) is pointed at the local
fixture server by rewriting its requests to the ISOs' hosts (fixtures/prices/gridstatus_bridge),
so it downloads, unzips and parses the same bytes over real HTTP. The day gridstatus changes how
it reads a format, or an ISO changes one and the fixtures are refreshed, this file says so.

Deliberate differences, each asserted below where it occurs:

* NYISO RT off-grid dispatch (10:07:30 in the 2026-08-15 file): gridstatus keeps it as an
  interval of its own, 10:02:30-10:07:30, overlapping the 5-minute grid; alm-sheet folds it
  onto the grid time-weighted (10:05-10:10 = mean of the 10:07:30 and 10:10 prices), so that
  hourly means weigh prices by the time they held.
* NYISO DA monthly archives (2020-08-01..03): gridstatus 0.37 reads DA only from the OASIS
  host, which has no file for those days; alm-sheet falls back to mis.nyiso.com's archive.
  Nothing to compare.
* CAISO no-data answer: gridstatus raises NoDataFoundException, alm-sheet a
  PriceSourceError with the OASIS message.
* ERCOT RT archive (RTMLZHBSPP): gridstatus 0.37 leaves the LZEW rows under the zone's own
  name there (see test_ercot_yearly_archives); alm-sheet names them <zone>_EW.
* CAISO 429: not compared (gridstatus sleeps and retries, then returns nothing; alm-sheet paces
  its requests and waits as the answer asks: tests/test_prices_live.py).
* ERCOT and ISO-NE location types (gridstatus's "Location Type" column) are not compared:
  alm-sheet has no such column.
"""

import datetime as dt
import io
import warnings
import zipfile

import pytest

# A hard import: gridstatus is in the test extras, and a missing parity suite must not pass.
import gridstatus  # noqa: E402
import pandas as pd  # noqa: E402  (gridstatus's dependency, tests only)
from gridstatus.base import Markets  # noqa: E402

from alm_sheet.prices import get_prices, isone  # noqa: E402
from alm_sheet.prices._files import unzip  # noqa: E402
from alm_sheet.prices._time import UTC  # noqa: E402
from alm_sheet.prices.caiso import read_caiso_oasis_zip  # noqa: E402
from alm_sheet.prices.ercot import (read_ercot_archive_xlsx, read_ercot_dam_csv,  # noqa: E402
                                    read_ercot_rtm_csv)
from alm_sheet.prices.isone import read_isone_lmp_csv  # noqa: E402
from alm_sheet.prices.nyiso import read_nyiso_lbmp_csv  # noqa: E402
from fixtures.prices.gridstatus_bridge import redirect  # noqa: E402
from fixtures.prices.server import FIXTURES, ercot_routes, fixture  # noqa: E402

NY_RT_2026 = "nyiso/oasis/RT_LBMP_ZONE/CSV/2026/08/15/realtime_zone-20260815.csv"


@pytest.fixture
def gs(price_server, monkeypatch):
    """gridstatus with its HTTP pointed at the fixture server; returns the server."""
    # ERCOT's settlement point list (another report) only sorts resource nodes from the
    # rest: not needed for hubs and load zones.
    monkeypatch.setattr(gridstatus.Ercot, "_get_settlement_point_mapping",
                        lambda self, verbose=False: pd.DataFrame({"RESOURCE_NODE": []}))
    warnings.simplefilter("ignore", DeprecationWarning)
    with redirect(monkeypatch, price_server.url):
        yield price_server


def gs_rows(df, price="LMP", location="Location"):
    """{(location, interval start UTC, minutes): price} of a gridstatus frame."""
    out = {}
    for loc, start, end, value in zip(df[location], df["Interval Start"], df["Interval End"], df[price]):
        t = start.to_pydatetime().astimezone(UTC)
        out[(str(loc), t, int((end - start).total_seconds() // 60))] = round(float(value), 6)
    return out


def alm_rows(table):
    return {(loc, start.astimezone(UTC), minutes): round(price, 6)
            for start, minutes, _, loc, price, _ in table.rows()}


def assert_same(ours, theirs):
    assert ours.keys() == theirs.keys(), (sorted(ours.keys() - theirs.keys())[:5],
                                          sorted(theirs.keys() - ours.keys())[:5])
    diff = {k: (ours[k], theirs[k]) for k in ours if abs(ours[k] - theirs[k]) > 1e-6}
    assert not diff, list(diff.items())[:5]


def member(zip_bytes, suffix=".csv"):
    members = unzip(zip_bytes, "fixture", suffixes=(suffix,))
    return members[sorted(members)[0]]


# -- ERCOT --------------------------------------------------------------------------------
@pytest.mark.parametrize("day, dam_list", [("2023-08-14", None), ("2023-08-15", None),
                                           ("2023-08-16", None), ("2023-03-12", "dst"),
                                           ("2023-11-05", "dst"), ("2024-03-10", "dst")])
def test_ercot_dam(gs, day, dam_list):
    if dam_list:
        ercot_routes(gs, dam_list="doclist_12331_dst.json")
    theirs = gs_rows(gridstatus.Ercot().get_spp(day, market=Markets.DAY_AHEAD_HOURLY), price="SPP")
    doc = [p for p in gs.hits if "mirDownload" in p][-1].rsplit("=", 1)[1]
    ours = alm_rows(read_ercot_dam_csv(member(fixture(f"ercot/docs/{doc}.zip"))))
    assert_same(ours, theirs)
    assert len({k[1] for k in ours}) == {"2023-03-12": 23, "2024-03-10": 23, "2023-11-05": 25}.get(day, 24)
    # And the whole alm-sheet download path gives the same for one hub.
    one = alm_rows(get_prices("ercot", "HB_HOUSTON", day, markets="DA"))
    assert one == {k: v for k, v in theirs.items() if k[0] == "HB_HOUSTON"}


def test_ercot_rtm_97_interval_files_with_lz_and_lzew(gs):
    theirs = gs_rows(gridstatus.Ercot().get_spp("2023-08-15", market=Markets.REAL_TIME_15_MIN),
                     price="SPP")
    ours = {}
    for path in sorted((FIXTURES / "ercot" / "docs").glob("9294*.zip")):
        ours.update(alm_rows(read_ercot_rtm_csv(member(path.read_bytes()), day=dt.date(2023, 8, 15))))
    assert_same(ours, theirs)
    assert len(theirs) == 96 * 23 and {"LZ_HOUSTON", "LZ_HOUSTON_EW"} <= {k[0] for k in ours}
    one = alm_rows(get_prices("ercot", "LZ_HOUSTON_EW", "2023-08-15", markets="RT"))
    assert one == {k: v for k, v in theirs.items() if k[0] == "LZ_HOUSTON_EW"}


def test_ercot_yearly_archives(gs):
    df = gridstatus.Ercot().get_rtm_spp(2022)
    xlsx = member(fixture("ercot/docs/870000002.zip"), ".xlsx")
    ours = alm_rows(read_ercot_archive_xlsx(xlsx, "RT"))
    # Deliberate difference: in the archive gridstatus 0.37 does not tell LZEW from LZ (it
    # looks for a "SettlementPointType" column, the archive spells it "Settlement Point
    # Type"), so each load zone has two rows per interval under one name; alm-sheet names the
    # energy-weighted one <zone>_EW as gridstatus does for the interval files.
    both = {}
    for loc, start, value in zip(df["Location"], df["Interval Start"], df["SPP"]):
        both.setdefault((str(loc), start.to_pydatetime().astimezone(UTC), 15), []).append(round(float(value), 6))
    for key, values in both.items():
        if key[0].startswith("LZ_"):
            ew = (key[0] + "_EW",) + key[1:]
            assert sorted(values) == sorted([ours[key], ours[ew]]), key
        else:
            assert values == [ours[key]], key
    assert {k for k in ours if not k[0].endswith("_EW")} == both.keys()
    theirs = gs_rows(gridstatus.Ercot().get_dam_spp(2022), price="SPP")
    xlsx = member(fixture("ercot/docs/870000001.zip"), ".xlsx")
    assert_same(alm_rows(read_ercot_archive_xlsx(xlsx, "DA")), theirs)


# -- ISO-NE -------------------------------------------------------------------------------
@pytest.mark.parametrize("day", ["2020-08-15", "2020-08-16", "2020-03-08", "2020-11-01"])
def test_isone_da(gs, day):
    theirs = gs_rows(gridstatus.ISONE().get_lmp_day_ahead_hourly(day))
    ours = alm_rows(get_prices("isone", ".Z.NEMASSBOST", day, markets="DA"))
    assert_same(ours, theirs)


def test_isone_rt_prelim(gs):
    theirs = gs_rows(gridstatus.ISONE().get_lmp_real_time_hourly("2020-08-16"))
    assert_same(alm_rows(get_prices("isone", ".H.INTERNAL_HUB", "2020-08-16", markets="RT")), theirs)


def test_isone_rt_final(gs):
    # gridstatus 0.37 has no method for the final hourly report: its reader and its LMP
    # processing are called on the file as its other methods do. (Processed as an hourly
    # day-ahead-style file: for real-time it would merge in the DA file's location columns,
    # which the final report, unlike the preliminary one, already has.)
    from gridstatus.isone import _make_request

    url = f"{isone.DEFAULT_URL}/static-transform/csv/histRpts/rt-lmp/lmp_rt_final_20200815.csv"
    iso = gridstatus.ISONE()
    df = iso._process_lmp(_make_request(url, skiprows=[0, 1, 2, 3, 5], verbose=False),
                          Markets.DAY_AHEAD_HOURLY, iso.default_timezone, "ALL")
    theirs = gs_rows(df)
    ours = alm_rows(read_isone_lmp_csv(fixture("isone/lmp_rt_final_20200815.csv"), "RT"))
    assert_same(ours, theirs)


# -- NYISO --------------------------------------------------------------------------------
def nyiso_gs(day, market):
    return gridstatus.NYISO().get_lmp(day, market=market, location_type="zone")


@pytest.mark.parametrize("day", ["2020-08-15", "2020-08-16", "2020-03-08", "2020-11-01", "2026-08-15"])
def test_nyiso_da(gs, day):
    theirs = gs_rows(nyiso_gs(day, Markets.DAY_AHEAD_HOURLY))
    path = f"DAM_LBMP_ZONE/CSV/{day.replace('-', '/')}/damlbmp_zone-{day.replace('-', '')}.csv"
    ours = alm_rows(read_nyiso_lbmp_csv(fixture(f"nyiso/oasis/{path}"), "DA"))
    assert_same(ours, theirs)
    assert alm_rows(get_prices("nyiso", "N.Y.C.", day, markets="DA")) == {
        k: v for k, v in theirs.items() if k[0] == "N.Y.C."}


def test_nyiso_rt_2020_from_the_monthly_archive(gs):
    # Older than a week: gridstatus reads the month's zip on mis.nyiso.com.
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("20200815realtime_zone.csv", fixture("nyiso/20200815realtime_zone.csv"))
    gs.routes["/nyiso/public/csv/realtime/20200801realtime_zone_csv.zip"] = buf.getvalue()
    theirs = gs_rows(nyiso_gs("2020-08-15", Markets.REAL_TIME_5_MIN))
    ours = alm_rows(read_nyiso_lbmp_csv(fixture("nyiso/20200815realtime_zone.csv"), "RT"))
    assert_same(ours, theirs)
    assert len(theirs) == 288 * 11


def test_nyiso_rt_today_with_off_grid_and_advisory_rows(gs):
    theirs = gs_rows(nyiso_gs("2026-08-15", Markets.REAL_TIME_5_MIN))
    ours = alm_rows(read_nyiso_lbmp_csv(fixture(NY_RT_2026), "RT"))
    # Both drop the RTC advisory rows: nothing after the newest RTD interval (ends 14:35).
    newest = dt.datetime(2026, 8, 15, 18, 30, tzinfo=UTC)  # 14:30 EDT, interval start
    assert max(k[1] for k in theirs) == max(k[1] for k in ours) == newest
    # The deliberate difference: the off-grid dispatch ending 10:07:30 EDT.
    off_grid = {k: v for k, v in theirs.items() if k[1].minute % 5 or k[1].second}
    assert {k[1] for k in off_grid} == {dt.datetime(2026, 8, 15, 14, 2, 30, tzinfo=UTC)}
    folded = dt.datetime(2026, 8, 15, 14, 5, tzinfo=UTC)  # 10:05-10:10 EDT
    for zone in {k[0] for k in ours}:
        held_2_5_min = off_grid[(zone, dt.datetime(2026, 8, 15, 14, 2, 30, tzinfo=UTC), 5)]
        assert ours[(zone, folded, 5)] == pytest.approx((held_2_5_min + theirs[(zone, folded, 5)]) / 2)
    same = {k: v for k, v in theirs.items() if k not in off_grid and k[1] != folded}
    assert_same({k: v for k, v in ours.items() if k[1] != folded}, same)


# -- CAISO --------------------------------------------------------------------------------
@pytest.mark.parametrize("market, ours_market, name", [
    ("DAY_AHEAD_HOURLY", "DA", "dam_TH_NP15_20230815.zip"),
    ("REAL_TIME_5_MIN", "RT", "rtm_TH_NP15_20230815.zip")])
def test_caiso(gs, market, ours_market, name):
    df = gridstatus.CAISO().get_lmp("2023-08-15", market=market, locations=["TH_NP15_GEN-APND"], sleep=0)
    theirs = gs_rows(df)
    assert_same(alm_rows(read_caiso_oasis_zip(fixture(f"caiso/{name}"), ours_market)), theirs)
    assert alm_rows(get_prices("caiso", "TH_NP15_GEN-APND", "2023-08-15", markets=ours_market)) == theirs


def test_caiso_no_data(gs):
    from alm_sheet.prices import PriceSourceError

    with pytest.raises(gridstatus.base.NoDataFoundException):
        gridstatus.CAISO().get_lmp("2023-08-15", market="DAY_AHEAD_HOURLY",
                                   locations=["TH_SP15_GEN-APND"], sleep=0)
    with pytest.raises(PriceSourceError, match="No data returned"):
        get_prices("caiso", "TH_SP15_GEN-APND", "2023-08-15", markets="DA")
