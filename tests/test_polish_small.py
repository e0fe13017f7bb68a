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
    assert "(default: the factory code 1234" in board_sim and "(default 1: real time)" in board_sim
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
