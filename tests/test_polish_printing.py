"""Printing and charts: print areas, fit to one page wide, charts clear of cells and page breaks,
dated axes on multi-day charts, the price unit, temperatures at the hour end (as in the report)."""

import subprocess
from pathlib import Path

import openpyxl
import pytest

from alm_sheet import contract as C

ROOT = Path(__file__).resolve().parents[1]
HOT = ROOT / "samples" / "ercot_houston_2023-08-15_hot.xlsx"
WEEK = ROOT / "samples" / "ercot_houston_2023-08-10_week_da_rt.xlsx"


def _optimized(tmp_path, sample=HOT, name="hot.xlsx"):
    from alm_sheet.workbook import optimize_workbook

    book = tmp_path / name
    optimize_workbook(sample, book)
    return book


def _anchor_rows_cols(chart):
    frm = chart.anchor._from
    return frm.row + 1, frm.col + 1  # 1-based


def test_sheets_print_one_page_wide_with_print_areas(tmp_path):
    wb = openpyxl.load_workbook(_optimized(tmp_path))
    for name in (C.INPUTS_SHEET, C.HOURLY_SHEET, C.RESULTS_SHEET):
        ws = wb[name]
        assert ws.print_area, name
        assert ws.sheet_properties.pageSetUpPr.fitToPage and ws.page_setup.fitToWidth == 1, name
    rs = wb[C.RESULTS_SHEET]
    # the plan (A..M) and what the board runs of it (N..Q, issue #11) on the page
    assert C.RESULT_BY_NAME["discomfort_board_hour"].letter == "Q"
    assert rs.print_area.replace("$", "").endswith(f":Q{C.RESULTS_FIRST_ROW + 23}"), rs.print_area
    assert rs.print_title_rows and str(C.RESULTS_HEADER_ROW) in rs.print_title_rows
    assert rs.row_dimensions[C.RESULTS_HEADER_ROW].height >= 28  # two lines of header fit: no overlap with row 17


def test_result_charts_sit_above_the_table_and_right_of_the_summary(tmp_path):
    rs = openpyxl.load_workbook(_optimized(tmp_path))[C.RESULTS_SHEET]
    assert len(rs._charts) == 3
    for chart in rs._charts:
        row, col = _anchor_rows_cols(chart)
        assert col >= 5 and row >= 2  # right of the summary's labels, values and units (A..C, spill into D)
        assert row + chart.height / 0.53 <= C.RESULTS_HEADER_ROW  # ends above the table header
        assert col <= 13  # starts inside the print area (A..Q), left of the board totals (N3:P6)


def test_charts_name_the_price_unit_and_draw_temperatures_at_the_hour_end(tmp_path):
    rs = openpyxl.load_workbook(_optimized(tmp_path))[C.RESULTS_SHEET]
    fig4 = next(c for c in rs._charts if "Fig. 4" in _title(c))
    fig5 = next(c for c in rs._charts if "Fig. 5" in _title(c))
    from openpyxl.xml.functions import tostring

    assert "Price ($/MWh)" in tostring(fig5._write()).decode()
    cats = fig4.series[0].cat.numRef.f if fig4.series[0].cat.numRef is not None else fig4.series[0].cat.strRef.f
    assert cats.endswith(f"$A${C.RESULTS_FIRST_ROW + 1}:$A${C.RESULTS_FIRST_ROW + 24}")


def test_multi_day_charts_show_dates_a_label_a_day(tmp_path):
    rs = openpyxl.load_workbook(_optimized(tmp_path, WEEK, "week.xlsx"))[C.RESULTS_SHEET]
    for chart in rs._charts:
        fmt = chart.x_axis.numFmt.formatCode if chart.x_axis.numFmt is not None else ""
        assert "dd" in fmt, fmt
        assert chart.x_axis.tickLblSkip == 24


def _title(chart):
    return "".join(r.t for p in chart.title.tx.rich.p for r in (p.r or []))


def _axis_title(axis):
    return "".join(r.t for p in axis.title.tx.rich.p for r in (p.r or []))


@pytest.mark.libreoffice
def test_a_day_prints_as_three_pages_in_libreoffice(tmp_path):
    from lo_helpers import convert

    pdf = convert(_optimized(tmp_path), "pdf", tmp_path / "pdf")
    info = subprocess.run(["pdfinfo", str(pdf)], capture_output=True, text=True, check=True).stdout
    pages = int(next(line.split()[-1] for line in info.splitlines() if line.startswith("Pages:")))
    assert pages == 3  # Inputs, Hourly, Results: one page each, charts not cut
