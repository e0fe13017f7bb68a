"""Every price source over real HTTP on 127.0.0.1, against files in each ISO's format."""

import csv
import datetime as dt
from pathlib import Path

import numpy as np
import pytest

from alm_sheet.prices import PriceSourceError, get_prices
from fixtures.prices.server import ercot_routes

SAMPLES = Path(__file__).resolve().parents[1] / "samples" / "prices"




def tidy_sample(name, market, location, day):
    """Rows of the committed tidy sample files for one local day: {timestamp: price}."""
    out = {}
    with open(SAMPLES / name) as f:
        for r in csv.DictReader(f):
            if r["market"] == market and r["location"] == location and r["timestamp"].startswith(day):
                out[r["timestamp"]] = float(r["price_per_mwh"])
    return out


def test_ercot_da_and_15min_rt_match_the_published_hourly_values(price_server):
    table = get_prices("ercot", "HB_HOUSTON", "2023-08-15", markets=("DA", "RT"))
    rt = table.select(market="RT")
    assert len(rt) == 96 and set(rt.interval_min.tolist()) == {15}
    hourly = table.to_hourly()
    for market in ("DA", "RT"):
        hours, values = hourly.series(market, "HB_HOUSTON")
        assert len(hours) == 24
        expected = tidy_sample("ercot_hubs_DA_RT_hourly_2020-2024_JunSep.csv", market, "HB_HOUSTON",
                               "2023-08-15")
        got = {h.isoformat(): v for h, v in zip(hours, values)}
        assert got.keys() == expected.keys()
        np.testing.assert_allclose([got[k] for k in expected], list(expected.values()), atol=1e-6)
    # 96 RT files + 2 document lists; the XML twins in the list are not downloaded.
    assert price_server.count("mirDownload") == 97
    assert hourly.select(market="RT").row_source[0] == "ERCOT_NP6-905_avg4x15"


def test_ercot_several_days_of_da(price_server):
    table = get_prices("ercot", "HB_NORTH", dt.date(2023, 8, 14), days=3, markets="DA")
    hours, values = table.series("DA", "HB_NORTH")
    assert len(hours) == 72
    assert hours[0].isoformat() == "2023-08-14T00:00:00-05:00"
    assert hours[-1].isoformat() == "2023-08-16T23:00:00-05:00"


def test_ercot_yearly_archive_and_a_real_missing_interval(price_server):
    da = get_prices("ercot", "LZ_HOUSTON", "2022-07-12", markets="DA")
    assert len(da) == 24 and da.row_source[0] == "ERCOT_NP4-180"
    # The real RT record of that day lacks one 15-minute interval (17:xx): named in the error.
    with pytest.raises(PriceSourceError, match=r"missing 1 of 96 15-min intervals.*17:00-05:00"):
        get_prices("ercot", "HB_NORTH", "2022-07-12", markets="RT")
    part = get_prices("ercot", "HB_NORTH", "2022-07-12", markets="RT", partial=True)
    assert len(part) == 95 and part.missing
    hourly = part.to_hourly()
    assert len(hourly) == 23
    (m, loc, start, n, expected), = hourly.incomplete_hours
    assert (m, loc, start.hour, n, expected) == ("RT", "HB_NORTH", 17, 3, 4)


def test_ercot_dst_days_23_and_25_hours(price_server):
    ercot_routes(price_server, dam_list="doclist_12331_dst.json")
    spring = get_prices("ercot", "HB_HOUSTON", "2023-03-12", markets="DA")
    assert len(spring) == 23
    assert [t.isoformat() for t in spring.interval_start[1:3]] == [
        "2023-03-12T01:00:00-06:00", "2023-03-12T03:00:00-05:00"]
    fall = get_prices("ercot", "HB_HOUSTON", "2023-11-05", markets="DA")
    assert len(fall) == 25
    # DSTFlag N then Y: the repeated 01:00 hour, first in CDT then in CST.
    assert [t.isoformat() for t in fall.interval_start[1:4]] == [
        "2023-11-05T01:00:00-05:00", "2023-11-05T01:00:00-06:00", "2023-11-05T02:00:00-06:00"]
    assert fall.price_per_mwh[2] != fall.price_per_mwh[1]


def test_isone_da_rt_final_and_prelim(price_server):
    da = get_prices("isone", ".Z.NEMASSBOST", "2020-08-15", markets="DA")
    expected = tidy_sample("isone_DA_NEMASSBOST_RT_INTERNAL_HUB_hourly_2020-08-01_2020-09-30.csv",
                           "DA", ".Z.NEMASSBOST", "2020-08-15")
    np.testing.assert_allclose(da.price_per_mwh, list(expected.values()))
    assert da.interval_start[0].isoformat() == "2020-08-15T00:00:00-04:00"  # hour ending 01
    rt = get_prices("isone", ".H.INTERNAL_HUB", "2020-08-15", days=2, markets="RT")
    assert len(rt) == 48
    assert any("lmp_rt_final_20200815" in u for u in rt.urls)
    assert any("lmp_rt_prelim_20200816" in u for u in rt.urls)  # no final report yet
    expected = tidy_sample("isone_INTERNAL_HUB_RT_hourly_2020-2024_JunSep.csv", "RT",
                           ".H.INTERNAL_HUB", "2020-08-16")
    np.testing.assert_allclose(rt.price_per_mwh[24:], list(expected.values()))


def test_isone_dst_days(price_server):
    spring = get_prices("isone", ".Z.NEMASSBOST", "2020-03-08", markets="DA")
    assert len(spring) == 23
    fall = get_prices("isone", ".Z.NEMASSBOST", "2020-11-01", markets="DA")
    assert len(fall) == 25
    # "02X" is the repeated hour in standard time.
    assert fall.interval_start[2].isoformat() == "2020-11-01T01:00:00-05:00"
    assert fall.interval_start[1].isoformat() == "2020-11-01T01:00:00-04:00"


def test_nyiso_5min_rt_averages_to_the_hourly_record(price_server):
    table = get_prices("nyiso", "N.Y.C.", "2020-08-15", markets=("DA", "RT"))
    rt = table.select(market="RT")
    assert len(rt) == 288 and rt.interval_start[0].isoformat() == "2020-08-15T00:00:00-04:00"
    hours, values = table.series("RT", "N.Y.C.")
    expected = tidy_sample("nyiso_NYC_RT_hourly_2020-2024_JunSep.csv", "RT", "N.Y.C.", "2020-08-15")
    assert [h.isoformat() for h in hours] == list(expected)
    np.testing.assert_allclose(values, list(expected.values()), atol=1e-9)
    da_hours, da = table.series("DA", "N.Y.C.")
    expected = tidy_sample("nyiso_NYC_DA_RT_hourly_2020-08-01_2020-09-30.csv", "DA", "N.Y.C.",
                           "2020-08-15")
    np.testing.assert_allclose(da, list(expected.values()))


def test_nyiso_monthly_archive_and_dst(price_server):
    old = get_prices("nyiso", "N.Y.C.", "2020-08-02", markets="DA")
    assert len(old) == 24 and "20200801damlbmp_zone_csv.zip" in old.urls[-1]
    assert price_server.count("20200802damlbmp_zone.csv") == 1  # tried the daily file first
    assert len(get_prices("nyiso", "N.Y.C.", "2020-03-08", markets="DA")) == 23
    fall = get_prices("nyiso", "N.Y.C.", "2020-11-01", markets="DA")
    assert len(fall) == 25
    assert [t.utcoffset().total_seconds() / 3600 for t in fall.interval_start[1:3]] == [-4, -5]


def test_caiso_dam_and_5min_rtm(price_server):
    table = get_prices("caiso", "TH_NP15_GEN-APND", "2023-08-15", markets=("DA", "RT"))
    da = table.select(market="DA")
    assert len(da) == 24 and da.interval_start[0].isoformat() == "2023-08-15T00:00:00-07:00"
    # Only LMP_TYPE=LMP rows (the components MCE/MCC/MCL/MGHG are skipped).
    assert da.price_per_mwh[0] == pytest.approx(27.47)
    rt = table.select(market="RT")
    assert len(rt) == 288 and set(rt.interval_min.tolist()) == {5}
    hours, values = table.series("RT", "TH_NP15_GEN-APND")
    assert len(hours) == 24


def test_caiso_error_answer_is_reported(price_server):
    with pytest.raises(PriceSourceError, match="No data returned for the specified selection"):
        get_prices("caiso", "TH_SP15_GEN-APND", "2023-08-15", markets="DA")


def test_unknown_location_names_the_file(price_server):
    with pytest.raises(PriceSourceError, match=r"'HB_NOWHERE' is not in .*mirDownload"):
        get_prices("ercot", "HB_NOWHERE", "2023-08-15", markets="DA")
    with pytest.raises(PriceSourceError, match=r"zone 'QUEENS' is not in .*/DAM_LBMP_ZONE/.*damlbmp_zone-20200815.csv"):
        get_prices("nyiso", "QUEENS", "2020-08-15", markets="DA")


def test_future_ercot_day_is_not_published(price_server):
    with pytest.raises(PriceSourceError, match="not published yet"):
        get_prices("ercot", "HB_HOUSTON", "2023-08-20", markets="DA")
