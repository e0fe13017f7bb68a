"""``fetch --into`` leaves no stale or mixed table, ``--file`` takes the requested days, unknown
locations are refused before any download (real HTTP on 127.0.0.1, real workbooks)."""

import datetime as dt
import shutil
from pathlib import Path

import pytest

from alm_sheet import workbook

SAMPLES = Path(__file__).resolve().parents[1] / "samples"
ISONE_TIDY = SAMPLES / "prices" / "isone_DA_NEMASSBOST_RT_INTERNAL_HUB_hourly_2020-08-01_2020-09-30.csv"
FETCH_ERCOT = ["fetch", "--iso", "ercot", "--location", "HB_HOUSTON", "--date", "2023-08-15"]


def values(book, name):
    return workbook.read_named_values(book, name)


def filled(vals):
    return [v for v in vals if v is not None]


def scalar(book, name):
    return values(book, name)[0]


@pytest.fixture
def week(tmp_path, run_cli):
    """The 168-h ERCOT week sample (2023-08-10..16, DA and RT), optimized."""
    book = tmp_path / "week.xlsx"
    shutil.copy(SAMPLES / "ercot_houston_2023-08-10_week_da_rt.xlsx", book)
    book.chmod(0o644)
    code, _, err = run_cli("optimize", book)
    assert code == 0, err
    assert scalar(book, "solver_status") == "Optimal"
    return book


def test_unknown_location_is_refused_before_any_download(price_server, run_cli, tmp_path):
    code, out, err = run_cli("fetch", "--iso", "isone", "--location", ".Z.NOPE", "--date", "2020-08-15")
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("alm-sheet: error: --location: ISO-NE has no hub or zone '.Z.NOPE'")
    assert "alm-sheet locations --iso isone" in err and "--any-location" in err
    code, out, err = run_cli(*FETCH_ERCOT[:4], "hb_houston", "--date", "2023-08-15")
    assert code == 2 and "did you mean HB_HOUSTON?" in err
    assert price_server.hits == []


def test_any_location_is_checked_against_the_downloaded_file(price_server, run_cli):
    code, out, err = run_cli("fetch", "--iso", "ercot", "--location", "HB_NOSUCH", "--any-location",
                             "--date", "2023-08-15", "--market", "da")
    assert code == 2 and err.count("\n") == 1
    assert "settlement point 'HB_NOSUCH' is not in http://127.0.0.1" in err
    assert price_server.hits  # accepted up front, refused by the file


def test_one_day_into_an_optimized_week_replaces_the_table_and_marks_the_plan_stale(
        price_server, week, run_cli):
    old_hours = values(week, "hour_start")
    old_temps = values(week, "t_out_f")
    day = [k for k, h in enumerate(old_hours) if h is not None and h.date() == dt.date(2023, 8, 15)]
    assert len(day) == 24 and len(filled(values(week, "price_rt_per_mwh"))) == 168
    code, out, err = run_cli(*FETCH_ERCOT, "--market", "da", "--into", week)
    assert code == 0, err
    assert ("alm-sheet: wrote 24 h (2023-08-15 00:00 to 2023-08-15 23:00) of DA prices for "
            f"HB_HOUSTON (ERCOT) into {week}") in err
    assert "note: the fetched 24 h replace the 168-h table" in err
    assert "note: RT prices cleared (RT was not fetched)" in err
    assert "Results plan is now marked stale" in err
    hours = filled(values(week, "hour_start"))
    assert len(hours) == 24 and hours[0] == dt.datetime(2023, 8, 15, 0, 0)
    assert filled(values(week, "price_da_per_mwh"))[:2] == [27.68, 24.66]
    assert filled(values(week, "price_rt_per_mwh")) == []
    # Same time stamps, so that day's temperatures are kept (matched by hour, not by row).
    assert filled(values(week, "t_out_f")) == [old_temps[k] for k in day]
    assert scalar(week, "location") == "HB_HOUSTON"
    assert scalar(week, "timezone") == "America/Chicago"
    status = scalar(week, "solver_status")
    assert status.startswith("stale: inputs changed by fetch at ") and "run 'alm-sheet optimize'" in status
    # The stale plan cannot reach the board; optimize makes it pushable again.
    code, out, err = run_cli("push", week, "--port", "loop://")
    assert code == 2 and err.count("\n") == 1
    assert err.startswith(f"alm-sheet: error: {week}: the plan cannot be pushed, solver status is "
                          '"stale: inputs changed by fetch at ')
    code, out, err = run_cli("optimize", week)
    assert code == 0, err
    assert len(filled(values(week, "level_elastic"))) == 24


def test_new_hours_get_no_temperatures_of_another_day(price_server, tmp_path, run_cli):
    book = tmp_path / "new.xlsx"
    workbook.new_workbook(book)  # the template's example day is 2023-06-06
    code, out, err = run_cli(*FETCH_ERCOT, "--into", book)
    assert code == 0, err
    assert ("note: 24 of the 24 fetched hours were not in the table: their outdoor temperatures "
            "were cleared, fill Hourly!D4:D27 before 'alm-sheet optimize'") in err
    assert filled(values(book, "t_out_f")) == []
    code, out, err = run_cli("optimize", book)
    assert code == 2 and "Hourly!D4 (t_out_f): is empty" in err


def test_reuse_by_hour_copies_the_old_profile_and_says_so(price_server, tmp_path, run_cli):
    book = tmp_path / "new.xlsx"
    workbook.new_workbook(book)
    profile = filled(values(book, "t_out_f"))
    code, out, err = run_cli(*FETCH_ERCOT, "--into", book, "--reuse-by-hour")
    assert code == 0, err
    assert "copied by clock hour from 2023-06-06; replace them with that day's weather" in err
    assert filled(values(book, "t_out_f")) == profile
    code, out, err = run_cli("optimize", book)
    assert code == 0, err


def test_rt_only_into_a_workbook_of_other_days_is_refused(price_server, tmp_path, run_cli):
    # RT alone fills the RT column of the table's own hours; the template's day has none of them.
    book = tmp_path / "b.xlsx"
    workbook.new_workbook(book)
    before = book.read_bytes()
    code, out, err = run_cli(*FETCH_ERCOT, "--market", "rt", "--into", book)
    assert code == 2 and "the real-time prices are for none of the table's hours" in err
    assert book.read_bytes() == before


def test_file_with_date_takes_only_that_day(tmp_path, run_cli):
    book = tmp_path / "x.xlsx"
    workbook.new_workbook(book)
    code, out, err = run_cli("fetch", "--file", ISONE_TIDY, "--location", ".Z.NEMASSBOST",
                             "--date", "2020-08-20", "--into", book, "--reuse-by-hour")
    assert code == 0, err
    assert f"wrote 24 h (2020-08-20 00:00 to 2020-08-20 23:00) of DA prices for .Z.NEMASSBOST from {ISONE_TIDY}" in err
    hours = filled(values(book, "hour_start"))
    assert hours[0] == dt.datetime(2020, 8, 20) and len(hours) == 24
    assert scalar(book, "location") == ".Z.NEMASSBOST"
    code, out, err = run_cli("fetch", "--file", ISONE_TIDY, "--location", ".Z.NEMASSBOST",
                             "--date", "2020-08-20", "--days", "3", "-o", tmp_path / "three.csv")
    assert code == 0, err
    assert len((tmp_path / "three.csv").read_text().splitlines()) == 1 + 72


def test_file_date_outside_the_file_is_a_clear_error(tmp_path, run_cli):
    book = tmp_path / "x.xlsx"
    workbook.new_workbook(book)
    before = book.read_bytes()
    code, out, err = run_cli("fetch", "--file", ISONE_TIDY, "--location", ".Z.NEMASSBOST",
                             "--date", "2021-08-20", "--into", book)
    assert code == 2 and err.count("\n") == 1
    assert err.strip() == (f"alm-sheet: error: {ISONE_TIDY}: has no prices for 2021-08-20 "
                           "(it covers 2020-08-01 to 2020-09-30, 61 days)")
    assert book.read_bytes() == before


def test_paste_message_names_the_file_not_a_placeholder(tmp_path, run_cli):
    paste = tmp_path / "paste.txt"
    paste.write_text("hour\tprice\n" + "".join(f"{h}\t{20 + h}\n" for h in range(1, 25)))
    book = tmp_path / "f2.xlsx"
    workbook.new_workbook(book)
    code, out, err = run_cli("fetch", "--file", paste, "--date", "2023-06-06", "--tz", "America/Chicago",
                             "--market", "da", "--into", book)
    assert code == 0, err
    first = err.splitlines()[0]
    assert first == f"alm-sheet: wrote 24 h (2023-06-06 00:00 to 2023-06-06 23:00) of DA prices from {paste} into {book}"
    assert "local" not in err
    # Same day as the template: its temperatures line up and are kept; the location is unknown.
    assert len(filled(values(book, "t_out_f"))) == 24 and scalar(book, "location") in (None, "")
    assert filled(values(book, "price_da_per_mwh"))[:2] == [21, 22]


def _hour_numbers(path):
    path.write_text("hour,price\n" + "".join(f"{h},{20 + h}.5\n" for h in range(1, 25)))
    return path


def test_paste_of_hour_numbers_into_a_workbook_uses_its_time_zone(tmp_path, run_cli):
    paste = _hour_numbers(tmp_path / "paste.txt")
    book = tmp_path / "fx.xlsm"
    assert run_cli("new", book)[0] == 0
    assert scalar(book, "timezone") == "America/Chicago"
    code, out, err = run_cli("fetch", "--file", paste, "--date", "2023-08-16", "--into", book)
    assert code == 0, err
    assert err.splitlines()[0] == (f"alm-sheet: wrote 24 h (2023-08-16 00:00 to 2023-08-16 23:00) of DA prices "
                                   f"from {paste} into {book}")
    hours = filled(values(book, "hour_start"))
    assert hours[0] == dt.datetime(2023, 8, 16, 0) and hours[-1] == dt.datetime(2023, 8, 16, 23)
    assert filled(values(book, "price_da_per_mwh"))[:2] == [21.5, 22.5]
    # Without a workbook there is no zone to take: ask for --tz.
    code, out, err = run_cli("fetch", "--file", paste, "--date", "2023-08-16", "-o", tmp_path / "p.csv")
    assert code == 2 and "give the time zone of the hours (--tz" in err
    assert not (tmp_path / "p.csv").exists()


def test_unknown_workbook_time_zone_names_its_cell(tmp_path, run_cli):
    import openpyxl

    paste = _hour_numbers(tmp_path / "paste.txt")
    book = tmp_path / "fx.xlsx"
    workbook.new_workbook(book)
    wb = openpyxl.load_workbook(book)
    sheet, cell = workbook._store(book).name_ref("timezone").replace("$", "").split("!")
    wb[sheet][cell].value = "Mars/Olympus"
    wb.save(book)
    before = book.read_bytes()
    code, out, err = run_cli("fetch", "--file", paste, "--date", "2023-08-16", "--into", book)
    assert code == 2 and err == (f"alm-sheet: error: {book}: {sheet}!{cell} (timezone): time zone 'Mars/Olympus' "
                                 "is not known (use an IANA name like America/Chicago, or give --tz)\n")
    assert book.read_bytes() == before
    # --tz overrides the workbook's zone.
    code, out, err = run_cli("fetch", "--file", paste, "--date", "2023-08-16", "--tz", "America/Chicago",
                             "--into", book)
    assert code == 0, err
