"""The MPC sheets of a workbook, in the contract style of :mod:`alm_sheet.contract`: cells and names
through any cell store (:func:`write_mpc_cells`), styling and charts for openpyxl (:func:`write_mpc_sheets`).

Sheet ``MPC``: summary cells (defined names below) and one row per hour: the price known at
that hour, the applied power and level, the room temperature, the cost at RT, and — to the
right — the snapshot of the whole plan solved at that hour (columns "+0 h" .. "+H−1 h": the
power planned for hours t..t+H−1) followed by the prices that plan was solved with.

Sheet ``MPC plans``: the plans made just before and at the hour with the largest RT−DA
surprise, by absolute hour, with a chart (paper Figs. 8–9); the ``MPC`` sheet has the chart of
applied power against DA and RT prices (Figs. 6–7).
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np

from .charts import add_secondary_axis, line_chart
from .errors import InfeasibleError, InputError
from .mpc import MpcOptions, MpcResult, run_mpc
from .sheetio import col_letter, read_inputs

MPC_SHEET = "MPC"
PLANS_SHEET = "MPC plans"
SUMMARY_FIRST_ROW = 3
HEADER_ROW = 18
FIRST_ROW = 19

# Summary cells, column B from SUMMARY_FIRST_ROW: (defined name, label, unit).
SUMMARY = (
    ("cost_projected_da", "Cost projected at DA prices (day-ahead plan)", "$"),
    ("cost_realized_rt", "Cost realized at RT prices (MPC, Σ RT·P applied)", "$"),
    ("cost_perfect_rt", "Hindsight optimum at RT prices", "$"),
    ("cost_inelastic_rt", "Inelastic baseline at RT prices", "$"),
    ("cost_da_plan_rt", "Day-ahead plan evaluated at RT prices", "$"),
    ("discomfort_mpc_f_h", "Discomfort of the MPC", "°F·h"),
    ("energy_mpc_kwh", "Energy of the MPC", "kWh"),
    ("peak_mpc_kw", "Peak power of the MPC", "kW"),
    ("mpc_horizon_h", "Horizon", "h"),
    ("mpc_horizon_mode", "Horizon mode", "fixed / shrink"),
    ("mpc_rt_hours_filled", "RT hours missing and filled", "h"),
    ("mpc_solver", "Solver", ""),
    ("mpc_solved_at", "Solved at", "local time"),
    ("mpc_plant", "Room (plant) model", "T(k+1) = ε·T + (1−ε)·(β·Tout + γ·P + g)"),
    ("mpc_forecast", "Outdoor forecast of the controller", "MPC and day-ahead plan; --forecast, noise, --adapt"),
)
SUMMARY_ROW = {name: SUMMARY_FIRST_ROW + i for i, (name, _, _) in enumerate(SUMMARY)}

# Hourly table: (defined name, header, letter, number format).
COLUMNS = (
    ("mpc_hour_start", "Hour start", "A", "yyyy-mm-dd hh:mm"),
    ("mpc_price_da", "DA price ($/MWh)", "B", "0.00"),
    ("mpc_price_rt", "RT price ($/MWh)", "C", "0.00"),
    ("mpc_rt_filled", "RT filled?", "D", "@"),
    ("mpc_price_known", "Price known at the hour", "E", "0.00"),
    ("mpc_power_kw", "Applied power (kW)", "F", "0.00"),
    ("mpc_level", "Level (0–20)", "G", "0"),
    ("mpc_temp_f", "Room temp. (°F)", "H", "0.00"),
    ("mpc_discomfort_hour", "Discomfort (°F·h)", "I", "0.000"),
    ("mpc_cost_rt_hour", "Cost at RT ($)", "J", "0.0000"),
    ("mpc_power_da_plan_kw", "DA-plan power (kW)", "K", "0.00"),
    ("mpc_power_perfect_kw", "Hindsight power (kW)", "L", "0.00"),
    ("mpc_power_inelastic_kw", "Inelastic power (kW)", "M", "0.00"),
    ("mpc_forecast_hours", "Window hours forecast", "N", "0"),
    ("mpc_objective", "Window optimum ($)", "O", "0.0000"),
    # What the board runs for the levels (min on/off included), replayed on the room.
    ("mpc_energy_board_hour", "Board delivers (kWh)", "P", "0.00"),
    ("mpc_temp_board_f", "Board temp. (°F)", "Q", "0.00"),
    ("mpc_cost_board_rt_hour", "Board cost at RT ($)", "R", "0.0000"),
    ("mpc_discomfort_board_hour", "Board discomfort (°F·h)", "S", "0.000"),
)
COLUMN_BY_NAME = {c[0]: c for c in COLUMNS}
PRINT_LAST_LETTER = "O"  # the MPC's own table; the snapshots stay off the page
PRINT_LAST_LETTER_BOARD = "S"  # ... and what the board runs of it (P..S), when the sheet has it
# Totals of the board's actuation above its columns (label P, value Q, unit R), right of the chart.
BOARD_SUMMARY_LETTERS = ("P", "Q", "R")
BOARD_SUMMARY = (
    ("mpc_energy_board_kwh", "Board energy", "kWh"),
    ("mpc_cost_board_rt", "Board cost at RT", "$"),
    ("mpc_discomfort_board_f_h", "Board discomfort", "°F·h"),
    ("mpc_board_actuation", "Board actuation", ""),
)
SNAPSHOT_FIRST_COL = 21  # U: planned power block, then one blank column, then the price block
OUTPUT_NAMES = tuple(n for n, _, _ in SUMMARY) + tuple(n for n, _, _ in BOARD_SUMMARY) + \
    tuple(c[0] for c in COLUMNS) + ("mpc_plan_power_kw", "mpc_plan_price")


def _ref(sheet, c1, r1, c2=None, r2=None):
    quoted = f"'{sheet}'" if " " in sheet else sheet
    ref = f"{quoted}!${c1}${r1}"
    return ref if c2 is None else f"{ref}:${c2}${r2}"


def _plain(values):
    return [None if isinstance(v, float) and not np.isfinite(v) else v for v in
            (x.item() if isinstance(x, np.generic) else x for x in values)]


def _plant_text(result: MpcResult) -> str:
    """The room the loop ran on, and the model when they differ (--plant-* options)."""
    from .mpc import plant_settings

    model, plant = result.settings, plant_settings(result.settings, result.options)
    per_hour = result.heat_gain_f is not None
    model_text = model.model_text(per_hour)
    plant_text = plant.model_text(per_hour and result.options.plant_heat_gain_f is None)
    return f"the model: {model_text}" if plant_text == model_text else f"{plant_text} (model: {model_text})"


def _forecast_text(result: MpcResult) -> str:
    """What the controller knew of the weather and the room (QA2 D12): the forecast (a file by its
    path), the measurement noise and seed, and the adaptation settings."""
    o = result.options
    source = getattr(getattr(o, "forecast", None), "source", None)
    text = f"file {source.path}" if source is not None and hasattr(source, "path") else str(result.forecast_name)
    if o.measurement_noise_f:
        text += f"; room measured with noise σ {o.measurement_noise_f:g} °F (seed {o.noise_seed})"
    if o.adapt:
        text += f"; adaptation λ {o.adapt_forgetting:g}, from {o.adapt_min_hours} h"
    return text


def write_mpc_cells(store, result: MpcResult, solved_at: str):
    """Write the MPC sheets' cells and defined names through any cell store (openpyxl, xlwings,
    LibreOffice). The store's ``add_sheet`` creates each sheet, or empties it when it exists."""
    store.add_sheet(MPC_SHEET)
    store.write_column(MPC_SHEET, "A", 1, ["Receding-horizon control (written by alm-sheet mpc; do not edit)"])
    n, horizon = result.n_hours, result.options.horizon_h
    values = {
        "cost_projected_da": result.cost_projected_da,
        "cost_realized_rt": result.cost_realized_rt,
        "cost_perfect_rt": result.cost_perfect_rt,
        "cost_inelastic_rt": result.cost_inelastic_rt,
        "cost_da_plan_rt": result.cost_da_plan_rt,
        "discomfort_mpc_f_h": result.discomfort_mpc_f_h,
        "energy_mpc_kwh": float(result.power_kw.sum()),
        "peak_mpc_kw": float(result.power_kw.max()),
        "mpc_horizon_h": int(horizon),
        "mpc_horizon_mode": result.options.horizon_mode,
        "mpc_rt_hours_filled": int(result.rt_filled.sum()),
        "mpc_solver": result.solver,
        "mpc_solved_at": solved_at,
        "mpc_plant": _plant_text(result),
        "mpc_forecast": _forecast_text(result),
    }
    for name, label, unit in SUMMARY:
        row = SUMMARY_ROW[name]
        store.write_column(MPC_SHEET, "A", row, [label])
        store.write_column(MPC_SHEET, "C", row, [unit])
        value = values[name]
        store.write_column(MPC_SHEET, "B", row, [value], "0.00" if isinstance(value, float) else None)
        store.set_name(name, _ref(MPC_SHEET, "B", row))
    has_board = result.energy_board_hour is not None  # None: a run log's result (run-report)
    board = {"mpc_energy_board_kwh": float(result.energy_board_hour.sum()),
             "mpc_cost_board_rt": result.cost_board_rt, "mpc_discomfort_board_f_h": result.discomfort_board_f_h,
             "mpc_board_actuation": result.board_actuation} if has_board else {}
    label_l, value_l, unit_l = BOARD_SUMMARY_LETTERS
    for name, label, unit in BOARD_SUMMARY if has_board else ():
        row = SUMMARY_FIRST_ROW + [b[0] for b in BOARD_SUMMARY].index(name)
        store.write_column(MPC_SHEET, label_l, row, [label])
        store.write_column(MPC_SHEET, unit_l, row, [unit or None])
        value = board[name]
        store.write_column(MPC_SHEET, value_l, row, [value], "0.00" if isinstance(value, float) else None)
        store.set_name(name, _ref(MPC_SHEET, value_l, row))

    last = FIRST_ROW + n - 1
    series = {
        "mpc_hour_start": list(result.hour_start),
        "mpc_price_da": result.price_da,
        "mpc_price_rt": result.price_rt,
        "mpc_rt_filled": ["filled" if f else "" for f in result.rt_filled],
        "mpc_price_known": result.price_known,
        "mpc_power_kw": result.power_kw,
        "mpc_level": [int(v) for v in result.level],
        "mpc_temp_f": result.temp_f,
        "mpc_discomfort_hour": result.discomfort_hour,
        "mpc_cost_rt_hour": result.cost_rt_hour,
        "mpc_power_da_plan_kw": result.power_da_plan_kw,
        "mpc_power_perfect_kw": result.power_perfect_kw,
        "mpc_power_inelastic_kw": result.power_inelastic_kw,
        "mpc_forecast_hours": [int(v) for v in result.n_forecast],
        "mpc_objective": result.objective,
    }
    if has_board:
        series.update({"mpc_energy_board_hour": result.energy_board_hour, "mpc_temp_board_f": result.temp_board_f,
                       "mpc_cost_board_rt_hour": result.cost_board_rt_hour,
                       "mpc_discomfort_board_hour": result.discomfort_board_hour})
    for name, header, letter, fmt in COLUMNS:
        if name not in series:
            continue
        values = _plain(series[name])
        if name == "mpc_hour_start":  # hour numbers stay numbers (a date format shows 24 as 1900-01-24)
            from .sheetio import hour_cells

            values, fmt = hour_cells(values)
        store.write_column(MPC_SHEET, letter, HEADER_ROW, [header])
        store.write_column(MPC_SHEET, letter, FIRST_ROW, values, fmt)
        store.set_name(name, _ref(MPC_SHEET, letter, FIRST_ROW, letter, last))

    # Snapshots: planned power, then the prices of the window it was solved with.
    blocks = (("mpc_plan_power_kw", "plan P +{j} h (kW)", result.snapshot_power_kw, SNAPSHOT_FIRST_COL,
               "Plan made at each hour: power for the next hours"),
              ("mpc_plan_price", "window price +{j} h", result.snapshot_price, SNAPSHOT_FIRST_COL + horizon + 1,
               "Prices that plan used (hour 0 = RT, then DA or forecast)"))
    for name, header, matrix, c0, title in blocks:
        store.write_column(MPC_SHEET, col_letter(c0), HEADER_ROW - 1, [title])
        for j in range(horizon):
            letter = col_letter(c0 + j)
            store.write_column(MPC_SHEET, letter, HEADER_ROW, [header.format(j=j)])
            store.write_column(MPC_SHEET, letter, FIRST_ROW, _plain(matrix[:, j].tolist()), "0.00")
        store.set_name(name, _ref(MPC_SHEET, col_letter(c0), FIRST_ROW, col_letter(c0 + horizon - 1), last))
    return _write_plans_cells(store, result)


def _write_plans_cells(store, result: MpcResult):
    """Plans made at the hour before and at the biggest price surprise, by absolute hour (Figs. 8–9).

    Returns the (last row, number of columns) of that table, for the chart."""
    store.add_sheet(PLANS_SHEET)
    s = result.surprise_hour()
    made = [h for h in (s - 1, s) if h >= 0]
    horizon = result.options.horizon_h
    store.write_column(PLANS_SHEET, "A", 1, [
        f"How the plan changed when the RT price surprised: at {_hour_text(result, s)} RT was "
        f"{result.price_rt[s]:.2f} $/MWh against DA {result.price_da[s]:.2f} $/MWh"])
    headers = ["Hour", "DA price ($/MWh)", "RT price ($/MWh)"] + \
              [f"Plan made at {_hour_text(result, h)} (kW)" for h in made] + ["Applied power (kW)"]
    hours = range(made[0], min(made[-1] + horizon, result.n_hours))  # within the table
    columns = [[result.hour_start[k] for k in hours], [float(result.price_da[k]) for k in hours],
               [float(result.price_rt[k]) for k in hours]]
    for h in made:
        columns.append([result.snapshot_power_kw[h, k - h] if 0 <= k - h < horizon else np.nan for k in hours])
    columns.append([float(result.power_kw[k]) for k in hours])
    for j, (header, values) in enumerate(zip(headers, columns)):
        letter = col_letter(j + 1)
        fmt = ("yyyy-mm-dd hh:mm" if values and isinstance(values[0], dt.datetime) else "0") if j == 0 else "0.00"
        store.write_column(PLANS_SHEET, letter, 3, [header])
        store.write_column(PLANS_SHEET, letter, 4, _plain(values), fmt)
    return 3 + len(hours), len(headers)


ADAPT_SHEET = "MPC adaptation"


def write_mpc_sheets(store, result: MpcResult, solved_at: str):
    """Write (or replace) the MPC sheets, their defined names and charts into an openpyxl store."""
    from openpyxl.styles import Alignment, Font

    plans_last_row, plans_cols = write_mpc_cells(store, result, solved_at)
    wb = store.wb
    ws = wb[MPC_SHEET]
    bold = Font(bold=True)
    ws["A1"].font = Font(bold=True, size=14)
    ws.column_dimensions["A"].width = 46
    for _, _, letter, _ in COLUMNS:
        ws[f"{letter}{HEADER_ROW}"].font = bold
        ws[f"{letter}{HEADER_ROW}"].alignment = Alignment(wrap_text=True)
    ws.freeze_panes = f"B{FIRST_ROW}"
    # Units in C stay in their cells (the chart starts at E); the headers get room for two lines.
    ws.column_dimensions["B"].width = ws.column_dimensions["C"].width = 14
    ws.row_dimensions[HEADER_ROW].height = 45  # three lines of the narrow columns' headers
    _power_price_chart(ws, result.n_hours)
    ps = wb[PLANS_SHEET]
    ps["A1"].font = bold
    for cell in ps[3]:
        cell.font = bold
        cell.alignment = Alignment(wrap_text=True, vertical="bottom")
    ps.row_dimensions[3].height = 45  # "Plan made at 2023-08-12 17:00 (kW)" on three lines, not cut
    ps.column_dimensions["A"].width = 18
    for c in range(2, plans_cols + 1):
        ps.column_dimensions[col_letter(c)].width = 14
    _plans_chart(ps, plans_last_row, plans_cols)
    if result.options.adapt or result.compare:
        from .backtest import STRATEGY_LABELS, write_adaptation_sheet

        series = result.strategy_series()
        kpis = [(STRATEGY_LABELS[n], float((result.price_rt * series[n][0]).sum() / 1000.0), result.discomfort_of(n))
                for n in ("mpc", *result.compare)]
        write_adaptation_sheet(wb, result.adapt_log, ADAPT_SHEET, kpis)
    elif ADAPT_SHEET in wb.sheetnames:
        del wb[ADAPT_SHEET]  # a re-run without --adapt must not leave an old run's checks
    _print_layout(wb, result.n_hours, plans_last_row, plans_cols, board=result.energy_board_hour is not None)


def _print_layout(wb, n, plans_last_row, plans_cols, board=False):
    """MPC: the hourly table (A..O, and the board's columns P..S when ``board``) one landscape page
    wide, the plan snapshots right of it left out; MPC plans: table and chart on one page wide;
    Inputs and Hourly as optimize sets them."""
    from .printing import fit_to_page_width
    from .workbook import input_print_layout

    last = PRINT_LAST_LETTER_BOARD if board else PRINT_LAST_LETTER
    fit_to_page_width(wb[MPC_SHEET], last, FIRST_ROW + n - 1, title_rows=f"{HEADER_ROW}:{HEADER_ROW}")
    # The chart is 18 cm wide from two columns right of the table: about eleven default columns.
    fit_to_page_width(wb[PLANS_SHEET], col_letter(plans_cols + 12), max(plans_last_row, 20))
    input_print_layout(wb, n)


def _power_price_chart(ws, n):
    """Applied power against DA and RT prices (paper Figs. 6–7)."""
    from openpyxl.chart import Reference

    from .charts import hour_axis, skip_labels

    last = FIRST_ROW + n - 1
    cats = Reference(ws, min_col=1, min_row=FIRST_ROW, max_row=last)
    x_format, skip = hour_axis(ws.cell(FIRST_ROW, 1).value, ws.cell(last, 1).value, n)
    power = line_chart(ws, "MPC power against DA and RT prices (Figs. 6–7)", "kW", [6], HEADER_ROW, last, cats,
                       x_title=None, x_format=x_format, y_min=0, size=(8, 18))  # (LO repeats an x title on top)
    skip_labels(power, skip)
    add_secondary_axis(power, ws, [2, 3], HEADER_ROW, last, "$/MWh")
    ws.add_chart(power, "E2")


def _plans_chart(ps, last, n_cols):
    """Chart of the plans before/after the surprise with the RT price (Figs. 8–9)."""
    from openpyxl.chart import Reference

    from .charts import hour_axis, skip_labels

    cats = Reference(ps, min_col=1, min_row=4, max_row=last)
    start, end = ps.cell(4, 1).value, ps.cell(last, 1).value
    x_format, skip = hour_axis(start, end, last - 3)
    if isinstance(start, dt.datetime) and x_format == "hh:mm" and isinstance(end, dt.datetime) \
            and end.date() != start.date():
        x_format = "mm-dd hh:mm"  # a window across midnight: say which day
    chart = line_chart(ps, "Plan before and after the price surprise (Figs. 8–9)", "kW", range(4, n_cols + 1), 3,
                       last, cats, x_title=None, x_format=x_format, size=(8, 18))
    skip_labels(chart, max(skip, 3))
    add_secondary_axis(chart, ps, [3], 3, last, "$/MWh")
    ps.add_chart(chart, f"{col_letter(n_cols + 2)}3")


def _hour_text(result, k):
    h = result.hour_start[k]
    return f"{h:%Y-%m-%d %H:%M}" if hasattr(h, "strftime") else f"hour {k}"


def bind_forecast(options: MpcOptions, hour_start, timezone, label) -> MpcOptions:
    """``options`` with a forecast FILE (``--forecast PATH``) read and tied to the table's hours,
    which need date-times and the Inputs time zone to be matched with the issue times."""
    import dataclasses
    from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

    from .forecast import FORECAST_KINDS, make_forecast

    kind = options.forecast
    if not isinstance(kind, (str, Path)) or kind in FORECAST_KINDS:
        return options
    if not hour_start or not isinstance(hour_start[0], dt.datetime) or not timezone:
        raise InputError(f"{label}: --forecast FILE needs date-times in the hour column and the Inputs timezone "
                         "(to match the forecasts' issue times)", where="--forecast")
    try:
        zone = ZoneInfo(timezone)
    except (ZoneInfoNotFoundError, ValueError):
        raise InputError(f"{label}: unknown time zone {timezone!r}", where="--forecast") from None
    hours = [h.replace(tzinfo=zone) if h.tzinfo is None else h for h in hour_start]
    return dataclasses.replace(options, forecast=make_forecast(kind, hours))


def mpc_on_store(store, options: MpcOptions = MpcOptions(), now=None, progress=None) -> MpcResult:
    """Run the MPC over a workbook's hourly table and write the MPC sheets, through any cell store
    (an openpyxl store also gets the styling and charts)."""
    from . import contract as C
    from .sheetio import parse_ref

    settings, hourly, _info = read_inputs(store)
    options = bind_forecast(options, hourly.hour_start, _info.get("timezone"), store.label)
    rt_ref = parse_ref(store.name_ref("price_rt_per_mwh") or "") or (C.HOURLY_SHEET, "C", C.HOURLY_FIRST_ROW,
                                                                        "C", C.HOURLY_LAST_ROW)

    def where(k):
        sheet, letter, r1 = rt_ref[0], rt_ref[1], rt_ref[2]
        return f"{store.label}: {sheet}!{letter}{r1 + k} (price_rt_per_mwh)"

    try:
        result = run_mpc(settings, hourly, options, progress=progress, where=where)
    except InfeasibleError as exc:
        raise InfeasibleError(f"{store.label}: {exc}") from None
    stamp = (now or dt.datetime.now()).strftime("%Y-%m-%d %H:%M:%S")
    if hasattr(store, "wb"):
        write_mpc_sheets(store, result, stamp)
    else:
        write_mpc_cells(store, result, stamp)
    return result


def run_mpc_store(store) -> str:
    """The Run MPC button: MPC over the open workbook, a one-line status message back. It plans on
    the same outdoor forecast as ``alm-sheet mpc`` by default (persistence), not the observed future."""
    result = mpc_on_store(store, MpcOptions(forecast="persistence"))
    return (f"MPC over {result.n_hours} h: projected at DA ${result.cost_projected_da:,.2f}, realized at RT "
            f"${result.cost_realized_rt:,.2f}, hindsight ${result.cost_perfect_rt:,.2f}, inelastic "
            f"${result.cost_inelastic_rt:,.2f}")


def mpc_workbook(path, out_path=None, options: MpcOptions = MpcOptions(), now=None, progress=None) -> MpcResult:
    """Read a workbook, run the MPC over its hourly table, write the MPC sheets (atomically)."""
    from .workbook import _store, save_workbook

    store = _store(path)
    result = mpc_on_store(store, options, now, progress)
    save_workbook(store.wb, out_path or path)
    return result


def build_study_workbook(target, prices_path, weather_path, start, days, da_location, rt_location, station,
                         timezone, location_text, **overrides):
    """A sample workbook: the template filled with ``days`` days of real DA+RT prices and weather
    (used by samples/build_samples.py). RT hours missing in the data are left empty."""
    from .backtest import load_season
    from .settings import Settings
    from .workbook import write_template

    settings = Settings()
    season = load_season([prices_path], weather_path, da_location, start, days, settings, station, timezone,
                         rt_location=rt_location)
    h = season.hourly
    rt_prices = [None if not np.isfinite(v) else float(v) for v in h.price_rt]
    write_template(Path(target), hours=list(h.hour_start), prices=[float(v) for v in h.price_da],
                   t_out=[float(v) for v in h.t_out_f], rt_prices=rt_prices,
                   settings_overrides={"timezone": timezone, "location": location_text, **overrides})
