"""Small items: help texts with descriptions and defaults, one set of solver names, location hints,
messages that name the right thing."""

import datetime as dt
import shutil
from pathlib import Path

import openpyxl
import pytest

from alm_sheet import contract as C

HOT = Path(__file__).resolve().parents[1] / "samples" / "ercot_houston_2023-08-15_hot.xlsx"


def _help(*argv):
    import contextlib
    import io

    from alm_sheet.cli import build_parser

    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit):
        build_parser().parse_args([*argv, "--help"])
    return " ".join(out.getvalue().split())


def test_help_texts_describe_options_and_give_defaults():
    assert "for a plan made for the report, used only when" in _help("report")
    assert "--soffice SOFFICE LibreOffice's program" in _help("lo-press")
    assert "interpolation (default 3)" in _help("mpc")
    board_sim = _help("board-sim")
    assert "(default: the one kept in --eeprom" in board_sim and "(default 1: real time)" in board_sim
    run = _help("run")
    assert "each board reply (default 0.3)" in run and "without reply (default 4)" in run


def test_every_command_takes_auto_cbc_and_highs():
    for command in ("optimize", "report", "mpc", "run"):
        text = _help(command)
        assert "auto" in text and "cbc" in text and "highs" in text, command


def test_optimize_with_auto_solver(tmp_path, run_cli):
    code, out, err = run_cli("optimize", HOT, "-o", tmp_path / "a.xlsx", "--solver", "auto")
    assert code == 0, err
    assert openpyxl.load_workbook(tmp_path / "a.xlsx")["Results"][f"B{C.SUMMARY_ROW['solver_name']}"].value == "highs"


def test_a_hub_named_by_part_gets_a_suggestion(run_cli):
    code, out, err = run_cli("fetch", "--iso", "caiso", "--location", "SP15", "--date", "2023-08-15", "-o", "x.csv")
    assert code == 2 and "did you mean TH_SP15_GEN-APND" in err


def test_new_names_every_kind_it_writes(tmp_path, run_cli):
    code, out, err = run_cli("new", tmp_path / "day.csv")
    assert code == 2 and ".xlsx" in err and ".xlsm" in err and ".ods" in err


def test_a_caiso_file_sets_the_workbooks_time_zone(tmp_path, run_cli):
    src = tmp_path / "caiso.csv"
    lines = ["timestamp,interval_min,market,location,price_per_mwh,source"]
    for h in range(24):
        lines.append(f"2023-08-15T{h:02d}:00:00-07:00,60,DA,TH_SP15_GEN-APND,{40 + h},CAISO")
    src.write_text("\n".join(lines) + "\n")
    book = tmp_path / "day.xlsx"
    shutil.copy(HOT, book)
    book.chmod(0o644)
    code, out, err = run_cli("fetch", "--file", src, "--market", "da", "--into", book)
    assert code == 0, err
    ws = openpyxl.load_workbook(book)["Inputs"]
    assert ws[f"B{C.INPUTS_FIRST_ROW + [s.name for s in C.SCALARS].index('timezone')}"].value == "America/Los_Angeles"
    hs = openpyxl.load_workbook(book)["Hourly"]
    assert hs[f"A{C.HOURLY_FIRST_ROW}"].value == dt.datetime(2023, 8, 15, 0, 0)


def _book(tmp_path, edit):
    wb = openpyxl.load_workbook(HOT)
    edit(wb)
    path = tmp_path / "e.xlsx"
    wb.save(path)
    return path


def test_merged_input_cells_are_named_as_merged(tmp_path, run_cli):
    book = _book(tmp_path, lambda wb: wb["Inputs"].merge_cells("B8:B9"))
    code, out, err = run_cli("optimize", book, "-o", tmp_path / "o.xlsx")
    assert code == 2 and "Inputs!B9" in err and "merged" in err and "B8:B9" in err


def test_a_comfort_limit_in_its_column_is_the_cell_named(tmp_path, run_cli):
    book = _book(tmp_path, lambda wb: wb["Hourly"].__setitem__(f"F{C.HOURLY_FIRST_ROW + 5}", 65.0))
    code, out, err = run_cli("optimize", book, "-o", tmp_path / "o.xlsx")
    assert code == 2 and f"Hourly!F{C.HOURLY_FIRST_ROW + 5}" in err, err


def test_excel_date_serials_get_a_hint(tmp_path, run_cli):
    def serials(wb):
        for k in range(24):
            cell = wb["Hourly"][f"A{C.HOURLY_FIRST_ROW + k}"]
            cell.value = 45153 + k / 24
            cell.number_format = "General"
    code, out, err = run_cli("optimize", _book(tmp_path, serials), "-o", tmp_path / "o.xlsx")
    assert code == 2 and "Excel date serials" in err and "2023-08-15 01:00" in err


def test_temperatures_that_look_like_celsius_are_warned_about(tmp_path, run_cli):
    def celsius(wb):
        for k in range(24):
            cell = wb["Hourly"][f"D{C.HOURLY_FIRST_ROW + k}"]
            cell.value = round((cell.value - 32) / 1.8, 1)
    code, out, err = run_cli("optimize", _book(tmp_path, celsius), "-o", tmp_path / "o.xlsx")
    assert code == 0 and "°C" in err and "t_out_f" in err


def test_a_sheet_scoped_copy_of_a_workbook_name_is_refused(tmp_path, run_cli):
    from openpyxl.workbook.defined_name import DefinedName

    def local(wb):
        wb["Results"].defined_names["p_max_kw"] = DefinedName("p_max_kw", attr_text="Results!$B$40")
    code, out, err = run_cli("optimize", _book(tmp_path, local), "-o", tmp_path / "o.xlsx")
    assert code == 2 and "p_max_kw" in err and "sheet Results" in err
