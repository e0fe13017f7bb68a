"""Formulas in input cells survive every run: 'optimize' in place keeps them, and the next command
(optimize again, report, push's plan check, mpc) computes them with the `formulas` engine."""

from pathlib import Path

import openpyxl
import pytest

from alm_sheet import contract as C

ROOT = Path(__file__).resolve().parents[1]
HOT = ROOT / "samples" / "ercot_houston_2023-08-15_hot.xlsx"
PMAX_ROW = C.INPUTS_FIRST_ROW + [s.name for s in C.SCALARS].index("p_max_kw")


def _with_formulas(path):
    """The hot sample with =B9*1.1 in Hourly!B10 and =10*2 (Pmax) on the Inputs sheet, as openpyxl
    saves them: formulas without stored results (what every in-place 'optimize' leaves)."""
    wb = openpyxl.load_workbook(HOT)
    wb["Hourly"]["B10"] = "=B9*1.1"
    wb["Hourly"]["D11"] = "=AVERAGE(D9:D10)+t_initial_f-t_initial_f"
    wb["Inputs"][f"B{PMAX_ROW}"] = "=10*2"
    wb.save(path)
    return path


def test_formula_inputs_are_computed_and_rerunning_gives_the_same_plan(tmp_path, run_cli):
    from alm_sheet.workbook import read_workbook

    src = _with_formulas(tmp_path / "f.xlsx")
    base_settings, base_hourly, _ = read_workbook(HOT)
    settings, hourly, _ = read_workbook(src)
    assert settings.p_max_kw == 20.0
    assert hourly.price_da[6] == pytest.approx(base_hourly.price_da[5] * 1.1)
    assert hourly.t_out_f[7] == pytest.approx((base_hourly.t_out_f[5] + base_hourly.t_out_f[6]) / 2)

    code, first, err = run_cli("optimize", src)
    assert code == 0, err
    wb = openpyxl.load_workbook(src)
    assert wb["Hourly"]["B10"].value == "=B9*1.1"  # the user's formula is kept
    code, second, err = run_cli("optimize", src)
    assert code == 0, err
    assert first.split("->")[0] == second.split("->")[0]  # same costs, savings and discomfort
    code, _, err = run_cli("report", src, "-o", tmp_path / "r.png")
    assert code == 0, err

    from alm_sheet.commands.board import _stored_levels
    from alm_sheet.workbook import _store

    levels, _hours = _stored_levels(_store(src), str(src), "level_elastic")
    assert len(levels) == 24


def test_a_formula_that_cannot_be_computed_names_its_cell(tmp_path, run_cli):
    src = tmp_path / "bad.xlsx"
    wb = openpyxl.load_workbook(HOT)
    wb["Hourly"]["B10"] = "=B9/0"
    wb.save(src)
    before = src.read_bytes()
    code, _, err = run_cli("optimize", src, "-o", tmp_path / "out.xlsx")
    assert code == 2
    assert "Hourly!B10" in err and "#DIV/0!" in err
    assert src.read_bytes() == before and not (tmp_path / "out.xlsx").exists()


@pytest.mark.libreoffice
def test_formulas_saved_by_libreoffice_keep_working_after_optimize(tmp_path, run_cli):
    from lo_helpers import convert

    (tmp_path / "lo").mkdir()
    src = _with_formulas(tmp_path / "lo" / "f.xlsx")
    saved = convert(src, "xlsx:Calc MS Excel 2007 XML", tmp_path / "saved")
    assert openpyxl.load_workbook(saved, data_only=True)["Hourly"]["B10"].value is not None
    code, first, err = run_cli("optimize", saved)
    assert code == 0, err
    for args in (("optimize", saved), ("report", saved, "-o", tmp_path / "r.pdf"),
                 ("mpc", saved, "-o", tmp_path / "m.xlsx")):
        code, out, err = run_cli(*args)
        assert code == 0, (args, err)
        if args[0] == "optimize":
            assert out.split("->")[0] == first.split("->")[0]


def test_hour_starts_as_formulas_are_dates(tmp_path, run_cli):
    """=A4+1/24 down the hour column: dates to the second, so the hours follow by one hour."""
    import datetime as dt

    from alm_sheet.workbook import read_workbook

    wb = openpyxl.load_workbook(HOT)
    hs = wb["Hourly"]
    for row in range(C.HOURLY_FIRST_ROW + 1, C.HOURLY_FIRST_ROW + 24):
        hs[f"A{row}"] = f"=A{row - 1}+1/24"
    src = tmp_path / "h.xlsx"
    wb.save(src)
    _, hourly, _ = read_workbook(src)
    assert hourly.hour_start[1] == dt.datetime(2023, 8, 15, 1) and hourly.hour_start[23] == dt.datetime(2023, 8, 15, 23)
    code, _, err = run_cli("optimize", src)
    assert code == 0, err
    code, _, err = run_cli("optimize", src)
    assert code == 0, err
