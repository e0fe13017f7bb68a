"""The button actions over the shared contract: same results as the CLI, errors in the status cell.

Desktop Excel cannot run here, so XlwingsStore is exercised over a minimal stand-in of the
xlwings object model (Book.names/sheets, Sheet.range/used_range, Range.value/formula/...)
backed by an openpyxl workbook; everything above the cell access is the real code path.
"""

import datetime as dt
import shutil
from pathlib import Path

import pytest

from alm_sheet import xl
from alm_sheet.cli import main
from alm_sheet.sheetio import col_index, read_output_column
from alm_sheet.workbook import OpenpyxlStore, open_workbook, save_workbook
from alm_sheet.xlsm import write_xlsm

ROOT = Path(__file__).resolve().parent.parent
SAMPLE = ROOT / "samples" / "ercot_houston_2023-08-15_hot.xlsx"
PLAIN = ("result_hour_start", "result_price", "power_elastic_kw", "temp_elastic_f", "level_elastic",
         "power_inelastic_kw", "temp_inelastic_f", "discomfort_elastic_hour", "comfort_note", "n_hours")


def _outputs(path):
    store = OpenpyxlStore(open_workbook(path), Path(path).name, path)
    return {name: read_output_column(store, name) for name in PLAIN}


@pytest.fixture
def xlsm_day(tmp_path):
    return write_xlsm(tmp_path / "day.xlsm")


def test_press_optimize_writes_what_the_cli_writes(tmp_path, xlsm_day):
    cli_copy = tmp_path / "cli.xlsm"
    shutil.copy(xlsm_day, cli_copy)
    assert main(["optimize", str(cli_copy)]) == 0

    wb = open_workbook(xlsm_day)
    store = OpenpyxlStore(wb, xlsm_day.name, xlsm_day)
    ok, message = xl.press("optimize", store)
    assert ok, message
    assert message.startswith("optimized 24 h: elastic $")
    save_workbook(wb, xlsm_day)
    assert _outputs(xlsm_day) == _outputs(cli_copy)
    status = open_workbook(xlsm_day)["Inputs"][wb.defined_names["alm_status"].attr_text.split("!")[1].replace("$", "")]
    assert "optimized 24 h" in status.value


def test_bad_input_goes_to_status_cell_and_dialog(xlsm_day):
    wb = open_workbook(xlsm_day)
    wb["Inputs"]["B7"] = "twenty"  # p_max_kw
    store = OpenpyxlStore(wb, xlsm_day.name, xlsm_day)
    alerts = []
    ok, message = xl.press("optimize", store, alerts.append)
    assert not ok
    assert message == "error: day.xlsm: Inputs!B7 (p_max_kw): holds text 'twenty', a number is needed"
    assert alerts == [message]
    ref = wb.defined_names["alm_status"].attr_text.split("!")[1].replace("$", "")
    assert wb["Inputs"][ref].value.endswith(message)


def test_press_code_is_the_exit_code_of_the_same_command(xlsm_day, tmp_path, run_cli):
    """What 'alm-sheet lo-press' exits with when a button fails: the command line's code."""
    wb = open_workbook(xlsm_day)
    store = OpenpyxlStore(wb, xlsm_day.name, xlsm_day)
    code, message = xl.press_code("optimize", store)
    assert code == 0 and message.startswith("optimized 24 h: elastic $")
    save_workbook(wb, xlsm_day)
    port = tmp_path / "no-such-port"
    code, message = xl.press_code("push_to_board", store, port=str(port))
    assert (code, message) == (5, f"error: no such port: {port} (see 'alm-sheet ports')")
    assert run_cli("push", xlsm_day, "--port", port)[0] == 5
    wb["Inputs"]["B7"] = "twenty"
    assert xl.press_code("optimize", store)[0] == 2


def test_push_without_port_says_where_to_put_it(xlsm_day, monkeypatch):
    monkeypatch.delenv(xl.PORT_ENV, raising=False)
    wb = open_workbook(xlsm_day)
    store = OpenpyxlStore(wb, xlsm_day.name, xlsm_day)
    assert xl.press("optimize", store)[0]
    ok, message = xl.press("push_to_board", store)
    assert not ok and "board_port" in message and xl.PORT_ENV in message


def test_push_before_optimize_asks_for_optimize(xlsm_day):
    store = OpenpyxlStore(open_workbook(xlsm_day), xlsm_day.name, xlsm_day)
    ok, message = xl.press("push_to_board", store)
    assert not ok and "level_elastic" in message


def test_fetch_needs_a_location(xlsm_day):
    store = OpenpyxlStore(open_workbook(xlsm_day), xlsm_day.name, xlsm_day)
    ok, message = xl.press("fetch_prices", store)
    assert not ok and "Inputs!B19 (location)" in message  # as the CLI names cells


# --------------------------------------------------------------------------- xlwings stand-in

class _Range:
    def __init__(self, ws, ref):
        self.ws = ws
        a, _, b = ref.partition(":")
        b = b or a
        self.ref = ref
        self.c1, self.r1 = _split(a)
        self.c2, self.r2 = _split(b.split(",")[0])

    def _cells(self):
        return [self.ws.cell(row=r, column=self.c1) for r in range(self.r1, self.r2 + 1)]

    def options(self, ndim=None):
        assert ndim == 1
        return self

    @property
    def value(self):
        return [c.value for c in self._cells()]

    @value.setter
    def value(self, rows):
        for cell, (v,) in zip(self._cells(), rows):
            cell.value = v[1:] if isinstance(v, str) and v.startswith("'") else v
            if isinstance(v, str) and v.startswith("'"):
                cell.data_type = "s"

    @property
    def formula(self):
        return [c.value for c in self._cells()]

    @formula.setter
    def formula(self, rows):
        for cell, (v,) in zip(self._cells(), rows):
            cell.value = v

    @property
    def number_format(self):
        return self._cells()[0].number_format

    @number_format.setter
    def number_format(self, fmt):
        for c in self._cells():
            c.number_format = fmt

    def clear_contents(self):
        for c in self._cells():
            c.value = None

    left = property(lambda self: 48.0 * (self.c1 - 1))
    top = property(lambda self: 15.0 * (self.r1 - 1))

    @property
    def last_cell(self):
        return type("Cell", (), {"row": self.r2})()


def _split(a):
    letters = "".join(ch for ch in a if ch.isalpha())
    return col_index(letters), int(a[len(letters):])


class _Series:  # Excel's Series object: only its SERIES formula
    def __init__(self, formula):
        self.Formula = formula


class _SeriesCollection(list):
    Count = property(len)

    def Item(self, k):  # noqa: N802 - COM names, 1-based
        return self[k - 1]


class _Chart:
    def __init__(self, charts, series=None, **box):
        self.charts, self.box, self.name, self.chart_type, self.source = charts, box, "", None, None
        self._series = series

    @property
    def api(self):  # xlwings on Windows: (xlwings' COM wrapper of the ChartObject, the Chart)
        if self._series is None:
            raise AttributeError("api")
        return None, type("Chart", (), {"SeriesCollection": lambda _self: self._series})()

    def set_source_data(self, rng):
        self.source = rng

    def delete(self):
        self.charts.remove(self)


class _Charts(list):
    def add(self, **box):
        chart = _Chart(self, **box)
        self.append(chart)
        return chart


class _Sheet:
    def __init__(self, ws):
        self.ws, self.name = ws, ws.title
        self.charts = _Charts()
        for k, chart in enumerate(ws._charts):  # the charts the workbook has, as Excel loads them
            series = [_Series(f"=SERIES({s.tx.strRef.f},{s.cat.numRef.f if s.cat else ''},{s.val.numRef.f},{j + 1})")
                      for j, s in enumerate(chart.series + [t for c in chart._charts[1:] for t in c.series])]
            self.charts.append(_Chart(self.charts, _SeriesCollection(series)))
            self.charts[-1].name = f"Chart {k + 1}"

    def range(self, ref):
        return _Range(self.ws, ref)

    def clear(self):  # xlwings: contents and formats of the whole sheet
        for row in self.ws.iter_rows():
            for cell in row:
                cell.value = None

    @property
    def used_range(self):
        return _Range(self.ws, f"A1:A{self.ws.max_row}")


class _Name:
    def __init__(self, wb, name):
        self.wb, self.name = wb, name

    @property
    def refers_to(self):
        return "=" + self.wb.defined_names[self.name].attr_text

    @refers_to.setter
    def refers_to(self, text):
        self.wb.defined_names[self.name].attr_text = text.lstrip("=")


class _Names:
    def __init__(self, wb):
        self.wb = wb

    def __iter__(self):
        return iter([_Name(self.wb, n) for n in self.wb.defined_names])

    def add(self, name, refers_to):
        from openpyxl.workbook.defined_name import DefinedName

        self.wb.defined_names[name] = DefinedName(name, attr_text=refers_to.lstrip("="))


class _Sheets(list):
    def __init__(self, wb, sheets):
        super().__init__(sheets)
        self.wb = wb

    def __getitem__(self, key):
        if isinstance(key, str):
            return next(s for s in self if s.name == key)
        return super().__getitem__(key)

    def add(self, name, after=None):  # xlwings: book.sheets.add(name, after=sheet)
        sheet = _Sheet(self.wb.create_sheet(name))
        self.append(sheet)
        return sheet


class _Book:
    def __init__(self, wb, name):
        self.wb, self.name = wb, name
        self.names = _Names(wb)
        self.sheets = _Sheets(wb, [_Sheet(ws) for ws in wb.worksheets])


def test_xlwings_store_gives_the_cli_results(tmp_path):
    day = tmp_path / "hot.xlsx"
    shutil.copy(SAMPLE, day)
    cli_copy = tmp_path / "cli.xlsx"
    shutil.copy(SAMPLE, cli_copy)
    assert main(["optimize", str(cli_copy)]) == 0

    wb = open_workbook(day)
    store = xl.XlwingsStore(_Book(wb, day.name))
    ok, message = xl.press("optimize", store)
    assert ok, message
    save_workbook(wb, day)
    assert _outputs(day) == _outputs(cli_copy)
    assert wb["Results"]["F19"].value == "=B19*C19*$B$12"  # cost formulas go in as formulas
    assert wb.defined_names["comfort_note"].attr_text == "Results!$M$19:$M$42"
    charts = store.book.sheets["Results"].charts
    assert [c.name for c in charts] == ["Chart 1", "Chart 2", "Chart 3"]  # the template's, kept


def test_xlwings_store_draws_line_charts_when_there_are_none(tmp_path):
    day = tmp_path / "hot.xlsx"
    shutil.copy(SAMPLE, day)
    wb = open_workbook(day)
    wb["Results"]._charts = []  # a workbook whose charts were deleted
    store = xl.XlwingsStore(_Book(wb, day.name))
    assert xl.press("optimize", store)[0]
    charts = store.book.sheets["Results"].charts
    assert [c.name for c in charts] == ["alm_power", "alm_temperature", "alm_price"]
    assert charts[0].source.ref == "A18:A42,C18:C42,G18:G42" and charts[0].chart_type == "line"
    xl.press("optimize", store)  # pressing again keeps them
    assert len(charts) == 3


def test_xlwings_store_keeps_formula_like_text_as_text(tmp_path):
    day = tmp_path / "t.xlsm"
    write_xlsm(day)
    wb = open_workbook(day)
    store = xl.XlwingsStore(_Book(wb, day.name))
    store.write_column("Results", "M", 19, ["=1+1"])
    assert wb["Results"]["M19"].value == "=1+1" and wb["Results"]["M19"].data_type == "s"


def test_excel_entry_points_call_the_button_actions(monkeypatch, tmp_path):
    day = tmp_path / "hot.xlsx"
    shutil.copy(SAMPLE, day)
    wb = open_workbook(day)
    book = _Book(wb, day.name)
    monkeypatch.setattr(xl, "_caller", lambda: (book, xl.XlwingsStore(book)))
    ok, message = xl.optimize()
    assert ok and "savings" in message
    assert read_output_column(OpenpyxlStore(wb, "x"), "n_hours") == [24]


def test_xlwings_store_moves_the_template_charts_to_all_hours(tmp_path):
    from alm_sheet.workbook import read_workbook, write_hourly_inputs

    _settings, hourly, _ = read_workbook(SAMPLE)
    n = 36
    day = tmp_path / "two_days.xlsx"
    write_hourly_inputs(SAMPLE, {"hour_start": [hourly.hour_start[0] + dt.timedelta(hours=k) for k in range(n)],
                                 "price_da_per_mwh": [float(hourly.price_da[k % 24]) for k in range(n)],
                                 "t_out_f": [float(hourly.t_out_f[k % 24]) for k in range(n)]}, day)
    book = _Book(open_workbook(day), day.name)
    charts = book.sheets["Results"].charts
    before = [[s.Formula for s in c._series] for c in charts]
    assert before[0][0] == "=SERIES('Results'!C18,'Results'!$A$19:$A$42,'Results'!$C$19:$C$42,1)"
    ok, message = xl.press("optimize", xl.XlwingsStore(book))
    assert ok and message.startswith("optimized 36 h")
    assert [c.name for c in charts] == ["Chart 1", "Chart 2", "Chart 3"]  # kept, none added
    after = [[s.Formula for s in c._series] for c in charts]
    # Every range now covers the 36 rows; Fig. 4's categories (the hour ends) keep starting a row later.
    assert before[1][0] == "=SERIES('Results'!D18,'Results'!$A$20:$A$43,'Results'!$D$19:$D$42,1)"
    assert after == [[f.replace("$42", "$54").replace("$43", "$55") for f in fs] for fs in before]
    assert [len(fs) for fs in after] == [2, 4, 2]  # the price series on the second axis stays


def test_press_run_mpc_writes_what_alm_sheet_mpc_writes(tmp_path, capsys):
    """The button plans as `alm-sheet mpc` does with its defaults (persistence outdoor forecast)."""
    from alm_sheet.mpc_sheet import OUTPUT_NAMES, mpc_workbook

    week = Path(__file__).resolve().parents[1] / "samples" / "ercot_houston_2023-08-10_week_da_rt.xlsx"
    cli = tmp_path / "cli.xlsx"
    capsys.readouterr()
    assert main(["mpc", str(week), "-o", str(cli)]) == 0
    printed = capsys.readouterr().out.splitlines()
    book = _Book(open_workbook(week), week.name)
    ok, message = xl.press("run_mpc", xl.XlwingsStore(book))
    assert ok, message
    assert message.startswith("MPC over 168 h: projected at DA $")
    assert f"{week}: {message}, discomfort " in printed[0], (message, printed[0])
    # ... which is not the plan on the observed future (the library's default): the forecast matters here.
    perfect = mpc_workbook(week, tmp_path / "perfect.xlsx")
    assert f"realized at RT ${perfect.cost_realized_rt:,.2f}," not in message
    pressed = tmp_path / "pressed.xlsx"
    save_workbook(book.wb, pressed)
    for name in OUTPUT_NAMES:
        if name == "mpc_solved_at":
            continue
        assert _values_of(pressed, name) == _values_of(cli, name), name


def _values_of(path, name):
    """Every value under a defined name (one cell, a column or a block), row by row."""
    import openpyxl

    wb = openpyxl.load_workbook(path)
    (sheet, ref), = wb.defined_names[name].destinations
    return [[c.value for c in row] for row in wb[sheet][ref.replace("$", "")]] if ":" in ref else \
        wb[sheet][ref.replace("$", "")].value




def test_press_fetch_prices_fills_the_table_and_marks_the_plan_stale(tmp_path, price_server):
    from alm_sheet.workbook import optimize_workbook, read_workbook

    day = tmp_path / "hot.xlsx"
    optimize_workbook(Path(__file__).resolve().parents[1] / "samples" / "ercot_houston_2023-08-15_hot.xlsx", day)
    wb = open_workbook(day)
    for row in range(4, 28):  # forget the prices: the button must bring them back from the ISO
        wb["Hourly"][f"B{row}"] = 1.0
        wb["Hourly"][f"C{row}"] = None
    store = OpenpyxlStore(wb, day.name, day)
    ok, message = xl.press("fetch_prices", store)
    assert ok, message
    assert message.startswith("fetched 24 h of DA/RT prices for HB_HOUSTON (ercot) from 2023-08-15; the Results plan "
                              "is now marked stale")
    save_workbook(wb, day)
    _, hourly, _ = read_workbook(day)
    assert hourly.price_da.max() == pytest.approx(3279.51)  # the real DA peak at 19:00
    assert hourly.price_rt[17] == pytest.approx(56.9475)  # mean of the four 15-min RT prices
    assert hourly.t_out_f.max() == 104.0  # same hours: the temperatures stay
    status = read_output_column(OpenpyxlStore(open_workbook(day), day.name, day), "solver_status")[0]
    assert status.startswith("stale: inputs changed by fetch")
