"""fetch --into takes a DA+RT day with a short RT gap, under the same rule as mpc (--max-gap)."""

import csv
import shutil
from pathlib import Path

import openpyxl

from alm_sheet import contract as C

ROOT = Path(__file__).resolve().parents[1]
PRICES = ROOT / "samples" / "prices" / "ercot_hubs_DA_RT_hourly_2020-2024_JunSep.csv"
HOT = ROOT / "samples" / "ercot_houston_2023-08-15_hot.xlsx"


def _day_without_rt(path, missing_hours):
    with open(PRICES, newline="") as fh:
        reader = csv.DictReader(fh)
        rows = [r for r in reader if r["location"] == "HB_HOUSTON" and r["timestamp"].startswith("2023-08-15")]
        fields = reader.fieldnames
    rows = [r for r in rows if not (r["market"] == "RT" and int(r["timestamp"][11:13]) in missing_hours)]
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    return path


def _book(tmp_path):
    book = tmp_path / "day.xlsx"
    shutil.copy(HOT, book)
    book.chmod(0o644)
    return book


def test_one_missing_rt_hour_is_imported_and_mpc_fills_it(tmp_path, run_cli):
    src = _day_without_rt(tmp_path / "p.csv", {12})
    book = _book(tmp_path)
    code, out, err = run_cli("fetch", "--file", src, "--location", "HB_HOUSTON", "--date", "2023-08-15",
                             "--market", "da,rt", "--into", book)
    assert code == 0, err
    assert "RT has no price for 1 hour" in err and "left empty" in err
    hs = openpyxl.load_workbook(book)["Hourly"]
    rt = [hs[f"C{C.HOURLY_FIRST_ROW + k}"].value for k in range(24)]
    assert rt[12] is None and all(v is not None for k, v in enumerate(rt) if k != 12)
    code, out, err = run_cli("mpc", book, "-o", tmp_path / "m.xlsx")
    assert code == 0, err


def test_a_long_rt_gap_is_refused_naming_max_gap(tmp_path, run_cli):
    src = _day_without_rt(tmp_path / "p.csv", {10, 11, 12, 13, 14})
    book = _book(tmp_path)
    before = book.read_bytes()
    code, out, err = run_cli("fetch", "--file", src, "--location", "HB_HOUSTON", "--date", "2023-08-15",
                             "--market", "da,rt", "--into", book)
    assert code == 2 and err.count("\n") == 1 and "--max-gap" in err
    assert book.read_bytes() == before
    code, out, err = run_cli("fetch", "--file", src, "--location", "HB_HOUSTON", "--date", "2023-08-15",
                             "--market", "da,rt", "--into", book, "--max-gap", 5)
    assert code == 0, err


def _rt_only(path, missing_hours):
    _day_without_rt(path, missing_hours)
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0]] + [line for line in lines[1:] if ",RT," in line]) + "\n")
    return path


def test_rt_alone_fills_the_rt_column_of_the_tables_hours(tmp_path, run_cli):
    src = _rt_only(tmp_path / "rt.csv", {12})
    book = _book(tmp_path)
    da_before = [openpyxl.load_workbook(book)["Hourly"][f"B{C.HOURLY_FIRST_ROW + k}"].value for k in range(24)]
    code, out, err = run_cli("fetch", "--file", src, "--location", "HB_HOUSTON", "--market", "rt", "--into", book)
    assert code == 0, err
    hs = openpyxl.load_workbook(book)["Hourly"]
    assert [hs[f"B{C.HOURLY_FIRST_ROW + k}"].value for k in range(24)] == da_before  # DA untouched
    rt = [hs[f"C{C.HOURLY_FIRST_ROW + k}"].value for k in range(24)]
    assert rt[12] is None and all(v is not None for k, v in enumerate(rt) if k != 12)
    assert "RT prices for 23 of the table's 24 hours" in err
    code, out, err = run_cli("mpc", book, "-o", tmp_path / "m.xlsx")
    assert code == 0, err


def test_rt_alone_for_other_days_is_refused(tmp_path, run_cli):
    src = _rt_only(tmp_path / "rt.csv", set())
    book = tmp_path / "mild.xlsx"
    from alm_sheet.workbook import new_workbook

    new_workbook(book)  # 2023-06-06
    before = book.read_bytes()
    code, out, err = run_cli("fetch", "--file", src, "--location", "HB_HOUSTON", "--market", "rt", "--into", book)
    assert code == 2 and "none of the table's hours" in err and err.count("\n") == 1
    assert book.read_bytes() == before
