"""report draws the workbook's own plan; it solves only when there is none or it is stale, and says so."""

import shutil
from pathlib import Path

import openpyxl

from alm_sheet import contract as C

HOT = Path(__file__).resolve().parents[1] / "samples" / "ercot_houston_2023-08-15_hot.xlsx"
PMAX_ROW = C.INPUTS_FIRST_ROW + [s.name for s in C.SCALARS].index("p_max_kw")


def test_report_uses_the_results_and_says_when_it_cannot(tmp_path, run_cli, monkeypatch):
    book = tmp_path / "hot.xlsx"
    shutil.copy(HOT, book)
    book.chmod(0o644)
    # Never optimized: a plan is made for the report, and the report says so.
    code, out, err = run_cli("report", book, "-o", tmp_path / "a.png")
    assert code == 0, err
    assert "never optimized" in err and "not in the workbook" in err
    assert run_cli("optimize", book)[0] == 0
    # Current: drawn from the Results, no solver run at all.
    import alm_sheet.plan

    def no_solve(*a, **k):
        raise AssertionError("report solved again")

    monkeypatch.setattr(alm_sheet.plan, "make_plan", no_solve)
    code, out, err = run_cli("report", book, "-o", tmp_path / "b.png")
    assert code == 0 and err == "", err
    monkeypatch.undo()
    # Edited after optimize: the report names both costs.
    wb = openpyxl.load_workbook(book)
    wb["Inputs"][f"B{PMAX_ROW}"] = 12.0
    wb.save(book)
    code, out, err = run_cli("report", book, "-o", tmp_path / "c.png")
    assert code == 0, err
    assert "inputs changed" in err and "the Results show $209.01, this report shows $" in err
