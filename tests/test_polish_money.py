"""Money is printed −$2.62; savings against a zero or negative baseline are an amount, not a %;
the report has dates on multi-day axes and a daily view for a year."""

import datetime as dt
from pathlib import Path

import numpy as np
import openpyxl

from alm_sheet import contract as C

HOT = Path(__file__).resolve().parents[1] / "samples" / "ercot_houston_2023-08-15_hot.xlsx"


def test_money_and_savings_texts():
    from alm_sheet.money import money, savings_text

    assert money(-2.62) == "\u2212$2.62" and money(1234.5) == "$1,234.50" and money(-0.001) == "$0.00"
    assert savings_text(250.64, 209.01) == "16.6 %"
    assert savings_text(-1.20, -4.30) == "saves $3.10; no % against a baseline of \u2212$1.20"
    assert savings_text(0.0, 0.0) == "saves $0.00; no % against a baseline of $0.00"


def _negative_day(tmp_path):
    wb = openpyxl.load_workbook(HOT)
    for k in range(24):
        wb["Hourly"][f"B{C.HOURLY_FIRST_ROW + k}"] = -30.0 - k
    book = tmp_path / "neg.xlsx"
    wb.save(book)
    return book


def test_the_cli_prints_negative_money_and_no_meaningless_percentage(tmp_path, run_cli):
    book = _negative_day(tmp_path)
    code, out, err = run_cli("optimize", book)
    assert code == 0, err
    assert "elastic \u2212$" in out and "$-" not in out
    assert "no % against a baseline of \u2212$" in out


def test_report_summary_uses_the_same_forms(tmp_path):
    from alm_sheet.plan import make_plan
    from alm_sheet.report import summary_text
    from alm_sheet.workbook import read_workbook

    settings, hourly, _ = read_workbook(_negative_day(tmp_path))
    text = summary_text(make_plan(settings, hourly), "t")
    assert "\u2212$" in text and "$-" not in text and "no % against" in text


def test_a_year_is_reported_day_by_day(tmp_path):
    from alm_sheet.plan import make_plan
    from alm_sheet.report import daily_view, render_report
    from alm_sheet.settings import HourlyInputs, Settings, expand_comfort

    n = 24 * 365
    hours = [dt.datetime(2023, 1, 1) + dt.timedelta(hours=k) for k in range(n)]
    k = np.arange(n)
    s = Settings()
    lo, hi = expand_comfort(s, n)
    hourly = HourlyInputs(hours, 30 + 20 * np.sin(k / 24 * 2 * np.pi), 80 + 10 * np.sin(k / 24 * 2 * np.pi), lo, hi)
    plan = make_plan(s, hourly, "highs")
    days, series = daily_view(plan, hours)
    assert len(days) == 365 and days[0] == dt.date(2023, 1, 1)
    assert np.isclose(series["energy_elastic_kwh"].sum(), plan.energy_elastic_kwh)
    out = render_report(plan, hours, "year", tmp_path / "y.png")
    assert out.stat().st_size > 10_000
