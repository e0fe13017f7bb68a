"""One meaning for hour numbers everywhere: an hour number h is the hour that starts at h mod 24
o'clock (0..23 is a day from midnight, 24 the next midnight). optimize writes them back as numbers
(not 1900 dates), push puts the row of now's hour of day first (with a note), mpc and backtest use
h mod 24 as the hour of day; and push --from-hour K keeps row K's hour of day."""

import datetime as dt
import shutil
from pathlib import Path

import numpy as np
import openpyxl
import pytest
from clock_helpers import SAMPLE_TZ, at_one_hour

from alm_sheet import contract as C
from alm_sheet.board import BoardClient
from alm_sheet.workbook import read_named_values

HOT = Path(__file__).resolve().parents[1] / "samples" / "ercot_houston_2023-08-15_hot.xlsx"
CODE = 4321


def _numbered(path, first=0, n=24, general=True):
    """The hot sample with hour numbers first..first+n-1 in the hour column (General cells, or typed
    into the template's date-formatted cells)."""
    wb = openpyxl.load_workbook(HOT)
    hs = wb["Hourly"]
    prices = [hs[f"B{C.HOURLY_FIRST_ROW + k % 24}"].value for k in range(n)]
    temps = [hs[f"D{C.HOURLY_FIRST_ROW + k % 24}"].value for k in range(n)]
    for k in range(n):
        row = C.HOURLY_FIRST_ROW + k
        cell = hs[f"A{row}"]
        cell.value = first + k
        if general:
            cell.number_format = "General"
        else:
            cell.number_format = "yyyy-mm-dd hh:mm"
        hs[f"B{row}"], hs[f"D{row}"] = prices[k], temps[k]
    wb.save(path)
    return path


@pytest.mark.parametrize("general", [True, False])
def test_hour_numbers_are_written_back_as_numbers(tmp_path, run_cli, general):
    book = _numbered(tmp_path / "n.xlsx", n=48, general=general)
    code, _, err = run_cli("optimize", book)
    assert code == 0, err
    wb = openpyxl.load_workbook(book)
    rs, hs = wb["Results"], wb["Hourly"]
    shown = [rs[f"A{C.RESULTS_FIRST_ROW + k}"] for k in range(48)]
    assert [c.value for c in shown] == list(range(48))  # 24 stays 24, not 1900-01-24
    assert not any(c.is_date for c in shown)
    assert not any(hs[f"A{C.HOURLY_FIRST_ROW + k}"].is_date for k in range(48))
    for chart in rs._charts:
        assert "yy" not in (chart.x_axis.number_format or "") and "hh" not in (chart.x_axis.number_format or "")
    # Read back, the plan is current: push's check passes.
    from alm_sheet.commands.board import _stored_levels
    from alm_sheet.workbook import _store

    levels, hours = _stored_levels(_store(book), str(book), "level_elastic")
    assert len(levels) == 48


def test_an_hour_number_table_is_pushed_by_hour_of_day(tmp_path, vboard, run_cli):
    book = _numbered(tmp_path / "n.xlsx", n=24, general=False)
    assert run_cli("optimize", book)[0] == 0
    levels = read_named_values(book, "level_elastic")
    hour, (code, out, err) = at_one_hour(lambda: run_cli("push", book, "--port", vboard.port, "--code", CODE))
    assert code == 0, err
    assert f"pushed {24 - hour} h from {hour:02d}:00" in out
    assert "hour numbers" in err and f"row {hour} (hour {hour}) starts at {hour:02d}:00" in err
    with BoardClient(vboard.port) as board:
        assert board.read_schedule() == (hour, levels[hour:])


def test_from_hour_keeps_the_tables_hour_of_day(tmp_path, vboard, run_cli):
    book = tmp_path / "hot.xlsx"
    shutil.copy(HOT, book)
    book.chmod(0o644)
    assert run_cli("optimize", book)[0] == 0
    levels = read_named_values(book, "level_elastic")
    hour, (code, out, err) = at_one_hour(lambda: run_cli("push", book, "--port", vboard.port, "--code", CODE,
                                                          "--from-hour", 0))
    assert code == 0, err
    # Row k runs at k:00: the rows before now's hour are over today, the board plays row `hour` now.
    assert out.startswith(f"pushed {24 - hour} h from {hour:02d}:00")
    with BoardClient(vboard.port) as board:
        assert board.read_schedule() == (hour, levels[hour:])  # each level at its own hour of day
    hour, (code, out, err) = at_one_hour(lambda: run_cli("push", book, "--port", vboard.port, "--code", CODE,
                                                          "--from-hour", 5, "--hours", 3, "--no-activate"))
    assert code == 0, err
    first = hour if 5 <= hour < 8 else 5  # later today or tomorrow at 05:00 (protocol 2 waits for it)
    with BoardClient(vboard.port) as board:
        assert board.read_schedule() == (first, levels[first:8])
    hour, (code, out, err) = at_one_hour(lambda: run_cli("push", book, "--port", vboard.port, "--code", CODE,
                                                          "--from-hour", 20 if dt.datetime.now(SAMPLE_TZ).hour < 12 else 2,
                                                          "--hours", 2))
    # Rows that do not include now's hour of day cannot run now: said, not silently shifted.
    assert code == 2 and "--no-activate" in err and "--start-hour" in err and err.count("\n") == 1


def test_mpc_and_backtest_take_the_hour_of_day_from_the_number():
    from alm_sheet.mpc import calendar

    day, hod = calendar([float(h) for h in range(5, 5 + 48)])
    assert hod[0] == 5 and hod[19] == 0 and day[18] == 0 and day[19] == 1
    assert np.array_equal(hod, np.arange(5, 53) % 24)


def test_backtest_comfort_profile_reads_hour_numbers_in_date_cells(tmp_path):
    from alm_sheet.backtest import _hour_of_day_by_row
    from alm_sheet.workbook import _store

    book = _numbered(tmp_path / "n.xlsx", first=6, n=24, general=False)
    assert _hour_of_day_by_row(_store(book), [0, 1, 18]) == {0: 6, 1: 7, 18: 0}


def test_the_mpc_sheet_shows_hour_numbers_as_numbers(tmp_path, run_cli):
    book = _numbered(tmp_path / "n.xlsx", n=48, general=True)
    wb = openpyxl.load_workbook(book)
    for k in range(48):
        wb["Hourly"][f"C{C.HOURLY_FIRST_ROW + k}"] = 30.0 + k % 24
    wb.save(book)
    code, _, err = run_cli("mpc", book, "--da-publish-hour", "none")
    assert code == 0, err
    ms = openpyxl.load_workbook(book)["MPC"]
    from alm_sheet.mpc_sheet import FIRST_ROW

    cells = [ms[f"A{FIRST_ROW + k}"] for k in range(48)]
    assert [c.value for c in cells] == list(range(48)) and not any(c.is_date for c in cells)
