"""Fleet outputs: per-home scorecard CSV, aggregate hourly Parquet/CSV, and the summary workbook.

- scorecard CSV: one row per home of FLEET.csv in line order (``SCORE_COLUMNS``, plus
  ``cost_uncoordinated_usd``/``peak_uncoordinated_kw`` with a cap); a home that did not run has
  its error in ``status`` and empty numbers;
- hourly: ``hour_start`` (UTC instant; ISO with the local offset in CSV), ``price_per_mwh`` (mean
  settlement price over the homes), ``load_baseline_kw``, ``load_program_kw``, and
  ``cap_price_per_mwh`` (the cap's shadow price) when a cap is set. Parquet through pyarrow, CSV
  when the name ends in ``.csv``;
- workbook (openpyxl, no formulas): Summary (KPIs as defined names, the peaks and their hours, a
  chart baseline peak vs program peak: the rebound), Hourly (aggregate load against price,
  chart), Savings (distribution of per-home savings, chart), Homes (the scorecard),
  Coordination (per day: rounds, duality gap, cost) with a cap.

Defined names (workbook scope): ``fleet_homes``, ``fleet_homes_failed``, ``fleet_home_days``,
``fleet_cost_baseline``, ``fleet_cost_program``, ``fleet_savings_pct``, ``fleet_energy_baseline_kwh``,
``fleet_energy_program_kwh``, ``fleet_peak_baseline_kw``, ``fleet_peak_baseline_hour``,
``fleet_peak_program_kw``, ``fleet_peak_program_hour``, ``fleet_discomfort_f_h``,
``fleet_discomfort_baseline_f_h``; with a cap ``fleet_peak_cap_kw``, ``fleet_cost_uncoordinated``,
``fleet_coordination_cost`` (energy + penalty × discomfort added), ``fleet_coordination_energy_cost``,
``fleet_coordination_discomfort_f_h``, ``fleet_coordination_gap``, ``fleet_peak_uncoordinated_kw``,
``fleet_coordination_iterations``, ``fleet_coordination_tol``; per hour ``fleet_hour_start``, ``fleet_price_per_mwh``,
``fleet_load_baseline_kw``, ``fleet_load_program_kw`` (and ``fleet_cap_price_per_mwh``).
"""

from __future__ import annotations

import csv
import datetime as dt
import io

import numpy as np

from ..atomic import atomic_path
from ..backtest import csv_text
from .simulate import SCORE_COLUMNS

UTC = dt.timezone.utc
COORD_COLUMNS = ("cost_uncoordinated_usd", "peak_uncoordinated_kw")


def score_columns(result):
    return SCORE_COLUMNS + (COORD_COLUMNS if result.cap_price_per_mwh is not None else ())


def _fmt(value):
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)  # round-trips exactly: the CSV holds the same numbers as the run
    if isinstance(value, str):
        return csv_text(value)
    return value


def write_scorecard_csv(result, target):
    """Per-home scorecard, streamed from the spool into the (atomic) target."""
    with atomic_path(target) as tmp:
        write_scorecard_file(result, tmp)


def write_scorecard_file(result, path):
    cols = score_columns(result)
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(cols)
        for row in result.rows():
            writer.writerow([_fmt(row.get(c)) for c in cols])


def hourly_columns(result):
    cols = {
        "hour_start": list(result.hour_start),
        "price_per_mwh": result.price_per_mwh,
        "load_baseline_kw": result.load_baseline_kw,
        "load_program_kw": result.load_program_kw,
    }
    if result.cap_price_per_mwh is not None:
        cols["cap_price_per_mwh"] = result.cap_price_per_mwh
    return cols


def write_hourly(result, target, as_csv=None):
    """Aggregate hourly load, atomically: Parquet (pyarrow), or CSV when ``target`` ends in .csv."""
    with atomic_path(target) as tmp:
        write_hourly_file(result, tmp, str(target).lower().endswith(".csv") if as_csv is None else as_csv)


def write_hourly_file(result, path, as_csv: bool):
    cols = hourly_columns(result)
    if as_csv:
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(list(cols))
        for k in range(len(cols["hour_start"])):
            writer.writerow([cols["hour_start"][k].isoformat()] + [repr(float(cols[c][k])) for c in list(cols)[1:]])
        path.write_text(buf.getvalue(), encoding="utf-8")
        return
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays = {"hour_start": pa.array([h.astimezone(UTC) for h in cols["hour_start"]], type=pa.timestamp("s", tz="UTC"))}
    arrays.update({c: pa.array(np.asarray(v, dtype=float)) for c, v in cols.items() if c != "hour_start"})
    pq.write_table(pa.table(arrays), str(path))


def read_hourly(path):
    """{column: list} of an hourly file written by :func:`write_hourly` (tests, scripts)."""
    if str(path).lower().endswith(".csv"):
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
        return {c: [r[c] if c == "hour_start" else float(r[c]) for r in rows] for c in (rows[0] if rows else {})}
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pydict()


def _peak(load, hour_start):
    k = int(np.argmax(load))
    return float(load[k]), hour_start[k]


def summary_values(result):
    """[(defined name, label, value, unit)] of the Summary sheet."""
    t = result.totals
    hs = [h.replace(tzinfo=None) for h in result.hour_start]
    peak_b, hour_b = _peak(result.load_baseline_kw, hs)
    peak_p, hour_p = _peak(result.load_program_kw, hs)
    base = t["cost_baseline_usd"]
    values = [
        ("fleet_homes", "Homes run", t["homes"], "homes"),
        ("fleet_homes_failed", "Homes not run (see Homes: status)", t["homes_failed"], "homes"),
        ("fleet_home_days", "Home-days", t["home_days"], "home-days"),
        ("fleet_cost_baseline", "Cost, thermostat baseline", base, "$"),
        ("fleet_cost_program", "Cost, program", t["cost_program_usd"], "$"),
        ("fleet_savings_pct", "Savings vs the baseline", 0.0 if base == 0 else
         (base - t["cost_program_usd"]) / abs(base) * 100.0, "%"),
        ("fleet_energy_baseline_kwh", "Energy, baseline", t["energy_baseline_kwh"], "kWh"),
        ("fleet_energy_program_kwh", "Energy, program", t["energy_program_kwh"], "kWh"),
        ("fleet_peak_baseline_kw", "Aggregate peak, baseline", peak_b, "kW"),
        ("fleet_peak_baseline_hour", "Hour of the baseline peak", hour_b, "local"),
        ("fleet_peak_program_kw", "Aggregate peak, program", peak_p, "kW"),
        ("fleet_peak_program_hour", "Hour of the program peak (the rebound)", hour_p, "local"),
        ("fleet_discomfort_f_h", "Discomfort, program (all homes)", t["discomfort_program_f_h"], "°F·h"),
        ("fleet_discomfort_baseline_f_h", "Discomfort, baseline (all homes)", t["discomfort_baseline_f_h"], "°F·h"),
    ]
    if result.cap_price_per_mwh is not None:
        peak_u, _ = _peak(result.load_uncoordinated_kw, hs)
        values += [
            ("fleet_peak_cap_kw", "Fleet peak cap", t["fleet_peak_cap_kw"], "kW"),
            ("fleet_peak_uncoordinated_kw", "Aggregate peak, uncoordinated program", peak_u, "kW"),
            ("fleet_cost_uncoordinated", "Cost, uncoordinated program", t["cost_uncoordinated_usd"], "$"),
            ("fleet_coordination_cost", "Cost of coordination: energy cost + discomfort penalty it adds",
             t["coordination_cost_usd"], "$"),
            ("fleet_coordination_energy_cost", "Energy cost it adds (program − uncoordinated)",
             t["coordination_energy_cost_usd"], "$"),
            ("fleet_coordination_discomfort_f_h", "Discomfort it adds (program − uncoordinated)",
             t["coordination_discomfort_f_h"], "°F·h"),
            ("fleet_coordination_gap", "Coordination cost: at most this above the optimum (duality gap)",
             t["coordination_gap_usd"], "$"),
            ("fleet_coordination_iterations", "Price rounds (all days)", t["coordination_iterations"], "rounds"),
            ("fleet_coordination_tol", "Tolerance: duality gap ≤ tol × coordination cost (+ 1e-6 $ per home)",
             t["coordination_tol"], "relative"),
        ]
    return values


def savings_histogram(values, width_pct=5.0):
    """(bin starts %, counts) of per-home savings, bins of ``width_pct`` covering every value."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if not v.size:
        return np.array([]), np.array([], dtype=int)
    lo = np.floor(v.min() / width_pct) * width_pct
    hi = max(np.floor(v.max() / width_pct) * width_pct, lo)
    starts = np.arange(lo, hi + width_pct / 2, width_pct)
    counts = np.bincount(np.clip(((v - lo) // width_pct).astype(int), 0, len(starts) - 1), minlength=len(starts))
    return starts, counts


def write_workbook(result, target, info=None):
    """The summary workbook (see module doc), saved atomically.

    openpyxl's write-only mode: rows are streamed to the file as they are appended, so a fleet of
    10,000 homes needs no more memory than one of 100 (the Homes sheet is read from the spool)."""
    import openpyxl
    from openpyxl.cell import WriteOnlyCell
    from openpyxl.chart import BarChart, Reference
    from openpyxl.styles import Font
    from openpyxl.utils import get_column_letter
    from openpyxl.workbook.defined_name import DefinedName

    from ..atomic import atomic_path
    from ..charts import add_secondary_axis, line_chart
    from ..workbook import REPRODUCIBLE_TIME

    bold = Font(bold=True)
    wb = openpyxl.Workbook(write_only=True)
    wb.properties.creator = "alm-sheet"
    wb.properties.created = wb.properties.modified = dt.datetime(*REPRODUCIBLE_TIME)

    def name(n, ref):
        wb.defined_names[n] = DefinedName(n, attr_text=ref)

    def cell(ws, value, font=None, number_format=None):
        c = WriteOnlyCell(ws, value=value)
        if isinstance(value, str):
            c.data_type = "s"  # text from the data is never a formula
        if font is not None:
            c.font = font
        if number_format:
            c.number_format = number_format
        return c

    # Summary
    ws = wb.create_sheet("Summary")
    ws.column_dimensions["A"].width = 48
    ws.column_dimensions["B"].width = 20
    strategy = result.totals["strategy"]
    ws.append([cell(ws, "alm-sheet fleet summary", Font(bold=True, size=14))])
    ws.append([cell(ws, f"Strategy {strategy}: costs at {'DA' if strategy == 'day-ahead' else 'RT'} prices; savings "
                        f"against the thermostat baseline holding each home's set point.")])
    ws.append([])
    r = 3
    values = summary_values(result)
    for key, label, value, unit in values:
        r += 1
        fmt = "yyyy-mm-dd hh:mm" if isinstance(value, dt.datetime) else "#,##0.00" if isinstance(value, float) else None
        ws.append([cell(ws, label), cell(ws, value, number_format=fmt), cell(ws, unit)])
        name(key, f"Summary!$B${r}")
    ws.append([])
    ws.append([cell(ws, "Data", bold)])
    r += 2
    for key, value in (info or {}).items():
        ws.append([cell(ws, str(key)), cell(ws, str(value))])
        r += 1
    # The rebound: the peaks side by side.
    by_name = {k: v for k, _, v, _ in values}
    hs_local = [h.replace(tzinfo=None) for h in result.hour_start]
    peaks = [(f"baseline, {_peak(result.load_baseline_kw, hs_local)[1]:%m-%d %H:%M}", "fleet_peak_baseline_kw"),
             (f"program, {_peak(result.load_program_kw, hs_local)[1]:%m-%d %H:%M}", "fleet_peak_program_kw")]
    if result.cap_price_per_mwh is not None:
        peaks.insert(1, (f"uncoordinated, {_peak(result.load_uncoordinated_kw, hs_local)[1]:%m-%d %H:%M}",
                         "fleet_peak_uncoordinated_kw"))
    ws.append([])
    ws.append([cell(ws, "peak", bold), cell(ws, "kW", bold)])
    pr = r + 2
    for label, key in peaks:
        ws.append([cell(ws, label), cell(ws, by_name[key])])
    chart = BarChart()
    chart.title = "Aggregate peak and its hour: baseline vs program (the rebound)"
    chart.y_axis.title = "kW"
    chart.y_axis.scaling.min = 0
    chart.add_data(Reference(ws, min_col=2, min_row=pr, max_row=pr + len(peaks)), titles_from_data=True)
    chart.set_categories(Reference(ws, min_col=1, min_row=pr + 1, max_row=pr + len(peaks)))
    chart.x_axis.delete = chart.y_axis.delete = False
    chart.height, chart.width = 7.5, 12
    ws.add_chart(chart, "E4")

    # Hourly
    hs = wb.create_sheet("Hourly")
    cols = hourly_columns(result)
    header = list(cols)
    if result.load_uncoordinated_kw is not None:
        header.insert(4, "load_uncoordinated_kw")
        cols["load_uncoordinated_kw"] = result.load_uncoordinated_kw
    hs.column_dimensions["A"].width = 18
    hs.freeze_panes = "B2"
    hs.append([cell(hs, c, bold) for c in header])
    n = len(result.hour_start)
    for k in range(n):
        hs.append([cell(hs, result.hour_start[k].replace(tzinfo=None), number_format="yyyy-mm-dd hh:mm")]
                  + [float(cols[c][k]) for c in header[1:]])
    for i, c in enumerate(header):
        letter = get_column_letter(i + 1)
        name(f"fleet_{c}", f"Hourly!${letter}$2:${letter}${n + 1}")
    loads = [header.index(c) + 1 for c in header if c.startswith("load_")]
    chart = line_chart(hs, "Aggregate load against price", "kW", loads, 1, n + 1,
                       Reference(hs, min_col=1, min_row=2, max_row=n + 1), x_title="Hour",
                       x_format="mm-dd hh:mm", size=(9, 24))
    add_secondary_axis(chart, hs, [2], 1, n + 1, "$/MWh")
    hs.add_chart(chart, f"{get_column_letter(len(header) + 2)}2")

    # Homes (the scorecard, streamed from the spool) and the savings distribution
    home_ws = wb.create_sheet("Homes")
    home_ws.freeze_panes = "B2"
    sc = score_columns(result)
    home_ws.append([cell(home_ws, c, bold) for c in sc])
    savings = []
    for row in result.rows():
        home_ws.append([cell(home_ws, row.get(c)) if isinstance(row.get(c), str) else row.get(c) for c in sc])
        if row["status"] == "ok":
            savings.append(row["savings_pct"])
    sv = wb.create_sheet("Savings")
    sv.append([cell(sv, c, bold) for c in ("savings_from_pct", "savings_to_pct", "homes")])
    starts, counts = savings_histogram(savings)
    for s0, cnt in zip(starts, counts):
        sv.append([float(s0), float(s0 + 5.0), int(cnt)])
    if len(starts):
        m = len(starts) + 1
        name("fleet_savings_from_pct", f"Savings!$A$2:$A${m}")
        name("fleet_savings_homes", f"Savings!$C$2:$C${m}")
        chart = BarChart()
        chart.title = "Distribution of savings per home"
        chart.x_axis.title = "savings vs baseline, % (bin start)"
        chart.y_axis.title = "homes"
        chart.add_data(Reference(sv, min_col=3, min_row=1, max_row=m), titles_from_data=True)
        chart.set_categories(Reference(sv, min_col=1, min_row=2, max_row=m))
        chart.x_axis.delete = chart.y_axis.delete = False
        chart.height, chart.width = 8, 16
        sv.add_chart(chart, "E2")

    if result.coordination:
        cs = wb.create_sheet("Coordination")
        keys = ["day", "iterations", "converged", "gap_usd", "coordination_cost_usd", "peak_kw", "cap_held"]
        cs.append([cell(cs, k, bold) for k in keys])
        for c in result.coordination:
            c = dict(c, cap_held=not c.get("infeasible"))
            cs.append([cell(cs, str(c[k])) if k == "day" else bool(c[k]) if k in ("converged", "cap_held") else c[k]
                       for k in keys])
        cs.append([])
        cs.append([cell(cs, f"Column generation on Σ P(k) ≤ {result.totals['fleet_peak_cap_kw']:g} kW (each home "
                            f"its own LP at price + λ); stops when the duality gap ≤ "
                            f"{result.totals['coordination_tol']:g} × the day's coordination cost + 1e-6 $ per home; "
                            f"λ = cap_price_per_mwh (Hourly) is the cap's shadow price.")])
    with atomic_path(target) as tmp:
        wb.save(tmp)
