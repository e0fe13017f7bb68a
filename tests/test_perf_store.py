"""The fast paths of the big-file work keep what users see: the openpyxl cell store writes the
same cells as openpyxl's own setters (values, types, number formats, after a save and a reload),
clears and reads without making cells, the tidy price CSV reads odd-but-valid fields as before,
and the garbage collector is back on after a command, even a failed one."""

from __future__ import annotations

import datetime as dt
import gc

import numpy as np
import openpyxl
import pytest

from alm_sheet.errors import InputError
from alm_sheet.prices.local import read_tidy_csv
from alm_sheet.workbook import OpenpyxlStore, gc_paused, optimize_workbook

VALUES = [1.5, 7, np.float64(2.25), np.int64(3), True, None, "text", "=1+1", "=SUM(A1:A2)", float("nan"),
          dt.datetime(2023, 8, 15, 14), "", -0.0, 12345.678]


def _cells(path, sheet):
    ws = openpyxl.load_workbook(path)[sheet]
    return [(c.coordinate, repr(c.value), c.data_type, c.number_format, c.font.b)
            for row in ws.iter_rows() for c in row if c.value is not None or c.has_style]


@pytest.mark.parametrize("number_format", [None, "0.00", "yyyy-mm-dd hh:mm"])
@pytest.mark.parametrize("formula", [False, True])
def test_store_writes_what_openpyxl_writes(tmp_path, number_format, formula):
    ours, plain = openpyxl.Workbook(), openpyxl.Workbook()
    for wb in (ours, plain):
        ws = wb.active
        ws.title = "S"
        ws["B3"] = "old"  # an existing cell is overwritten
        ws["B4"].number_format = "0.000"  # and a styled one keeps its other style
        ws["B4"].font = openpyxl.styles.Font(bold=True)
    OpenpyxlStore(ours, "ours").write_column("S", "B", 2, VALUES, number_format, formula=formula)
    ws = plain["S"]
    for k, value in enumerate(VALUES):
        cell = ws.cell(row=2 + k, column=2)
        cell.value = value.item() if isinstance(value, np.generic) else value
        if isinstance(value, str) and not formula:
            cell.data_type = "s"
        if number_format:
            cell.number_format = number_format
    ours.save(tmp_path / "ours.xlsx")
    plain.save(tmp_path / "plain.xlsx")
    assert _cells(tmp_path / "ours.xlsx", "S") == _cells(tmp_path / "plain.xlsx", "S")
    assert openpyxl.load_workbook(tmp_path / "ours.xlsx")["S"]["B4"].font.b  # bold kept


def test_store_reads_and_clears_without_making_cells():
    wb = openpyxl.Workbook()
    ws = wb.active
    ws["C2"], ws["C5"] = 1.0, "x"
    store = OpenpyxlStore(wb, "wb")
    assert store.read_column(ws.title, "C", 1, 6) == [None, 1.0, None, None, "x", None]
    store.clear(ws.title, ["A", "C"], 1, 6)
    assert store.read_column(ws.title, "C", 1, 6) == [None] * 6
    assert sorted(ws._cells) == [(2, 3), (5, 3)]  # no empty cells made for the gaps (or column A)
    assert ws["C5"].data_type == "n"


def test_tidy_csv_odd_fields(tmp_path):
    path = tmp_path / "p.csv"
    path.write_text("timestamp,interval_min,market,location,price_per_mwh,source\n"
                    "2023-08-15T00:00:00-05:00,60,DA,HB_X,$12.50,S\n"
                    "\n"
                    " , , , , , \n"
                    "2023-08-15T01:00:00-05:00 , 60 , DA , HB_X , (3.5) ,S\n"
                    "2023-08-15T02:00:00-05:00,60,DA,HB_X, 7 ,S\n"
                    "2023-08-15T02:00:00-05:00,60,RT,HB_X,1 000,S\n")
    table = read_tidy_csv(path)
    assert table.price_per_mwh.tolist() == [12.5, -3.5, 7.0, 1000.0]
    assert [h.hour for h in table.interval_start] == [0, 1, 2, 2]
    assert table.interval_start[2] == table.interval_start[3]
    for bad, message in (("nan", "price 'nan' is not a finite number"), ("inf", "price 'inf' is not a finite number"),
                         ("12,5", "expected"), ("abc", "price 'abc' is not a number")):
        path.write_text("timestamp,interval_min,market,location,price_per_mwh,source\n"
                        "2023-08-15T00:00:00-05:00,60,DA,HB_X,1,S\n"
                        f"2023-08-15T01:00:00-05:00,60,DA,HB_X,{bad},S\n" if bad != "12,5" else
                        "timestamp,interval_min,market,location,price_per_mwh,source\n"
                        "2023-08-15T00:00:00-05:00,60,DA,HB_X,1,S\n2023-08-15T01:00:00-05:00,60,DA,HB_X\n")
        with pytest.raises(InputError, match=f"p.csv, line 3: {message}"):
            read_tidy_csv(path)


def test_gc_back_on_after_a_command(tmp_path, samples_dir=None):
    from pathlib import Path

    sample = Path(__file__).resolve().parents[1] / "samples" / "ercot_houston_2023-08-15_hot.xlsx"
    assert gc.isenabled()
    optimize_workbook(sample, tmp_path / "out.xlsx")
    assert gc.isenabled()
    (tmp_path / "bad.xlsx").write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(InputError):
        optimize_workbook(tmp_path / "bad.xlsx", tmp_path / "out2.xlsx")
    assert gc.isenabled()
    gc.disable()
    try:
        with gc_paused():
            pass
        assert not gc.isenabled()  # a caller's choice is kept
    finally:
        gc.enable()
