"""Season backtest: run the receding-horizon loop over real prices and weather and score it.

Inputs are the tidy CSVs of ``samples/`` (prices: ``alm_sheet.prices.read_prices``; 15-minute
RT prices are averaged to clock hours by ``PriceTable.to_hourly()``, which drops hours with
missing intervals; weather: :func:`alm_sheet.weather.read_weather`). The hour grid runs from
local midnight of ``start`` for ``days`` days in steps of one real hour.

The scorecard compares four strategies on the true plant, all costs at RT prices
(BOPTEST-style KPIs: energy kWh, cost $, peak kW, discomfort °F·h):

- ``inelastic``: the thermostat holding the set point (the paper's inelastic load);
- ``da_plan``: each day planned at midnight on its DA prices and applied open-loop;
- ``mpc``: the hourly receding-horizon loop (:func:`alm_sheet.mpc.run_mpc`);
- ``hindsight``: the optimum with every RT price known in advance (a lower bound).

Savings are against the inelastic baseline: (baseline − strategy) / |baseline| · 100.

Comfort: the constants of the settings, or a profile by hour of day read from the per-hour
comfort cells of a settings workbook (:func:`read_comfort_profile`; rule in docs/mpc.md). The
model's heat gain g likewise: the constant, or the workbook's ``heat_gain_hourly_f`` column by
hour of day (:func:`read_heat_gain_profile`).

Text from the data (locations, station names, file names) is written as text cells, never
formulas, and prefixed with ``'`` in the CSV when it starts like a formula (``= + - @``).
"""

from __future__ import annotations

import csv
import datetime as dt
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Optional
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

import numpy as np

from .atomic import write_text_atomic
from .errors import InputError
from .mpc import MpcOptions, MpcResult, fill_gaps, run_mpc
from .plan import hourly_cost
from .settings import MAX_HOURS, HourlyInputs, Settings, expand_comfort

STRATEGIES = ("inelastic", "da_plan", "mpc", "hindsight")
# Added next to "mpc" when the run has them: the MPC adapting its model online (--adapt) and the
# MPC knowing the true plant (--plant-* given): what a wrong model costs and what adaptation wins back.
EXTRA_STRATEGIES = ("mpc_adapt", "mpc_true")
PROFILE_HOURS = 24
TEXT_COLUMNS = ("location", "rt_location", "station")  # scorecard columns that hold text from the data
# A spreadsheet app runs CSV text that starts with one of these as a formula (CSV injection).
FORMULA_PREFIXES = ("=", "+", "-", "@", "\t", "\r")
STRATEGY_LABELS = {
    "inelastic": "Inelastic (thermostat)",
    "da_plan": "Day-ahead plan at RT",
    "mpc": "MPC (hourly)",
    "hindsight": "Hindsight optimum",
    "mpc_adapt": "MPC adapting its model",
    "mpc_true": "MPC knowing the true plant",
}


def strategies_of(result: MpcResult) -> tuple:
    """The strategies of ``result``'s scorecard: the four, then mpc_adapt / mpc_true when run."""
    return STRATEGIES + tuple(s for s in EXTRA_STRATEGIES if s in result.compare)
KPIS = (("energy_kwh", "kWh"), ("cost_usd", "$"), ("peak_kw", "kW"), ("discomfort_f_h", "°F·h"))
# Weather station used for a price location when --station is not given.
DEFAULT_STATION = {
    "HB_HOUSTON": "KIAH",
    "LZ_HOUSTON": "KIAH",
    "HB_NORTH": "KDFW",
    ".H.INTERNAL_HUB": "KBOS",
    ".Z.NEMASSBOST": "KBOS",
}
UTC = dt.timezone.utc


@dataclass
class SeasonData:
    hourly: HourlyInputs  # hour_start: naive local datetimes
    location: str
    station: str
    rt_missing: int  # RT hours absent from the files (before filling)
    weather_filled: int
    sources: list
    rt_location: str = ""
    hours_utc: Optional[list] = None  # the grid's hour starts, aware (UTC)


@dataclass(frozen=True)
class ComfortProfile:
    """Comfort bounds by local hour of day (index 0 is 00:00–01:00), °F; NaN: the constant applies."""

    min_f: np.ndarray
    max_f: np.ndarray
    source: str  # the cells it was read from, for the Summary sheet

    def expand(self, settings: Settings, hour_of_day):
        """Per-hour (comfort_min_f, comfort_max_f) arrays for hours with these hours of day."""
        hod = np.asarray(hour_of_day, dtype=int)
        return expand_comfort(settings, len(hod), self.min_f[hod], self.max_f[hod])


def read_comfort_profile(store, settings: Settings, per_hour: dict) -> Optional[ComfortProfile]:
    """The per-hour comfort cells of a settings workbook as a profile by hour of day, or None.

    The cells are those :func:`alm_sheet.sheetio.read_inputs` uses: the Hourly columns
    ``comfort_min_hourly_f`` / ``comfort_max_hourly_f``, and ``comfort_min_f`` / ``comfort_max_f``
    when they name a range (``per_hour`` from ``read_settings``); a filled Hourly cell wins over
    the range. Row k is the hour of day of its hour start when the table has date-times, else
    hour k mod 24. Every filled cell of one hour of day must hold the same value (a day typed
    once, or copied down the table); empty hours take the constants. An InputError names the cell.
    """
    from .sheetio import _cell, _number, _resolve

    cells = {}  # bound -> {row k: (°F, cell text)}
    sources = []
    for bound in ("min", "max"):
        found = {}
        refs = [(f"comfort_{bound}_hourly_f", _resolve(store, f"comfort_{bound}_hourly_f", required=False))]
        if f"comfort_{bound}_f" in per_hour:
            refs.append((f"comfort_{bound}_f", per_hour[f"comfort_{bound}_f"][1:]))
        for name, ref in refs:
            if ref is None:
                continue
            sheet, letter, r1, r2 = ref
            used = []  # sheet rows this source gave a value for
            for k, raw in enumerate(store.read_column(sheet, letter, r1, min(r2, store.last_used_row(sheet)))):
                value = _number(store, raw, sheet, letter, r1 + k, name, allow_empty=True)
                if value is not None and k not in found:
                    found[k] = (value, _cell(store, sheet, letter, r1 + k, name))
                    used.append(r1 + k)
            if used:
                span = f"{letter}{used[0]}" + (f":{letter}{used[-1]}" if used[-1] > used[0] else "")
                sources.append(f"{sheet}!{span} ({name})")
        cells[bound] = found
    rows = sorted(set(cells["min"]) | set(cells["max"]))
    if not rows:
        return None
    hour_of_row = _hour_of_day_by_row(store, rows)
    profile = {}
    for bound, found in cells.items():
        values, first = np.full(PROFILE_HOURS, np.nan), {}
        for k in sorted(found):
            value, where = found[k]
            h = hour_of_row[k]
            if h in first and value != values[h]:
                raise InputError(f"holds {value:g} °F for {h:02d}:00, but {first[h]} holds {values[h]:g} °F; the "
                                 f"backtest applies one comfort profile by hour of day (24 rows, or the same "
                                 f"value every day)", where=where)
            values[h] = value
            first.setdefault(h, where)
        profile[bound] = (values, first)
    lo, hi = expand_comfort(settings, PROFILE_HOURS, profile["min"][0], profile["max"][0])
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        h = int(bad[0])
        where = profile["min"][1].get(h) or profile["max"][1][h]
        raise InputError(f"comfort_min_f ({lo[h]:g}) is greater than comfort_max_f ({hi[h]:g}) at {h:02d}:00",
                         where=where)
    return ComfortProfile(profile["min"][0], profile["max"][0], f"{store.label}: " + "; ".join(sources))


@dataclass(frozen=True)
class HeatGainProfile:
    """The model's heat gain g by local hour of day (index 0 is 00:00–01:00), °F, every hour
    filled (hours without a cell hold the constant ``heat_gain_f``)."""

    heat_gain_f: np.ndarray
    source: str

    def expand(self, hour_of_day):
        """g per hour (°F) for hours with these hours of day."""
        return self.heat_gain_f[np.asarray(hour_of_day, dtype=int)]


def read_heat_gain_profile(store, settings: Settings) -> Optional[HeatGainProfile]:
    """The Hourly column ``heat_gain_hourly_f`` of a settings workbook as a profile by hour of
    day, or None when the workbook has no such column or it is empty. The same rule as
    :func:`read_comfort_profile`: row k is the hour of day of its hour start (date-times) or
    k mod 24, and every filled cell of one hour of day must hold the same value."""
    from .sheetio import _cell, _number, _resolve
    from .settings import HEAT_GAIN_RANGE_F

    name = "heat_gain_hourly_f"
    ref = _resolve(store, name, required=False)
    if ref is None:
        return None
    sheet, letter, r1, r2 = ref
    found = {}
    for k, raw in enumerate(store.read_column(sheet, letter, r1, min(r2, store.last_used_row(sheet)))):
        value = _number(store, raw, sheet, letter, r1 + k, name, allow_empty=True)
        if value is not None:
            where = _cell(store, sheet, letter, r1 + k, name)
            if not HEAT_GAIN_RANGE_F[0] <= value <= HEAT_GAIN_RANGE_F[1]:
                raise InputError(f"heat_gain_hourly_f {value:g} is outside -200..200 °F", where=where)
            found[k] = (value, where)
    if not found:
        return None
    rows = sorted(found)
    hour_of_row = _hour_of_day_by_row(store, rows)
    values = np.full(PROFILE_HOURS, float(settings.heat_gain_f))
    first = {}
    for k in rows:
        value, where = found[k]
        h = hour_of_row[k]
        if h in first and value != values[h]:
            raise InputError(f"holds {value:g} °F for {h:02d}:00, but {first[h]} holds {values[h]:g} °F; a heat "
                             f"gain profile is one value per hour of day (24 rows, or the same value every day)",
                             where=where)
        values[h] = value
        first.setdefault(h, where)
    span = f"{letter}{r1 + rows[0]}" + (f":{letter}{r1 + rows[-1]}" if rows[-1] > rows[0] else "")
    return HeatGainProfile(values, f"{store.label}: {sheet}!{span} ({name})")


def _hour_of_day_by_row(store, rows):
    """{row k: hour of day}: the hour of its hour start in a date-time table, h mod 24 for an hour
    number h (docs/hours.md), else (no hour column filled) k mod 24."""
    from .sheetio import _cell, _resolve, hour_of_day, hour_value

    ref = _resolve(store, "hour_start", required=False)
    starts = []
    if ref is not None:
        sheet, letter, r1, r2 = ref
        starts = [hour_value(v) for v in store.read_column(sheet, letter, r1, min(r2, r1 + rows[-1]))]
    if starts and all(isinstance(starts[k] if k < len(starts) else None, float) for k in rows):
        return {k: hour_of_day(starts[k]) for k in rows}
    if not any(isinstance(v, dt.datetime) for v in starts):
        return {k: k % PROFILE_HOURS for k in rows}
    out = {}
    for k in rows:
        start = starts[k] if k < len(starts) else None
        if not isinstance(start, dt.datetime):
            raise InputError("needs a date-time hour start: its row has a per-hour comfort value",
                             where=_cell(store, sheet, letter, r1 + k, "hour_start"))
        out[k] = start.hour
    return out


def _hourly_by_utc(paths, location, market, tables=None):
    """{UTC hour: price} of one market at one location over ``paths`` (``tables``: the files
    already read, {path: PriceTable}, so DA and RT do not parse a big CSV twice)."""
    from .prices import read_prices

    out = {}
    for path in paths:
        table = tables[path] if tables is not None and path in tables else read_prices(path, location=None)
        if tables is not None:
            tables[path] = table
        if location not in table.locations():
            continue
        hours, prices = table.series(market, location)
        for h, p in zip(hours, prices):
            out.setdefault(h.astimezone(UTC), float(p))  # the first file that has an hour wins
    return out


def _location_hint(location, tables):
    """' (the files have A, B, ...; did you mean 'X'?)': what a wrong location could be instead."""
    import difflib

    known = sorted(set().union(*(t.locations() for t in tables.values())))
    if not known:
        return " (the files have no locations)"
    case = [k for k in known if k.lower() == str(location).lower()]
    close = case or difflib.get_close_matches(str(location).upper(), known, n=1, cutoff=0.6)
    shown = ", ".join(known[:12]) + (f", ... ({len(known)} in all)" if len(known) > 12 else "")
    hint = ("; locations are case-sensitive" if case else "") + (f"; did you mean {close[0]!r}?" if close else "")
    return f" (the files have {shown}{hint})"


def load_season(price_paths, weather_path, location: str, start, days: int, settings: Settings,
                station: Optional[str] = None, timezone: Optional[str] = None, max_gap_h: int = 3,
                rt_location: Optional[str] = None, comfort_profile: Optional[ComfortProfile] = None,
                heat_gain_profile: Optional[HeatGainProfile] = None) -> SeasonData:
    """Align DA, RT and outdoor temperature on an hourly grid (see module doc).

    ``rt_location`` takes the RT prices from another location (ISO-NE samples: DA at
    .Z.NEMASSBOST, RT at .H.INTERNAL_HUB); default: ``location``. ``comfort_profile`` sets the
    comfort bounds by local hour of day (default: the constants of ``settings``), and
    ``heat_gain_profile`` the model's heat gain g (default: the constant ``heat_gain_f``).
    """
    from .weather import read_weather

    price_paths = [Path(p) for p in ([price_paths] if isinstance(price_paths, (str, Path)) else price_paths)]
    start = start if isinstance(start, dt.date) else _parse_date(start)
    if not 1 <= days <= MAX_HOURS // 24:
        raise InputError(f"days must be 1..{MAX_HOURS // 24}, got {days}", where="--days")
    tables = {}
    da = _hourly_by_utc(price_paths, location, "DA", tables)
    rt = _hourly_by_utc(price_paths, rt_location or location, "RT", tables)
    names = ", ".join(str(p) for p in price_paths)
    if not da and not rt:
        raise InputError(f"no prices for location {location!r}{_location_hint(location, tables)}", where=names)
    if station is None:
        station = DEFAULT_STATION.get(location)
    weather = read_weather(weather_path, station)
    temps = weather.by_utc()

    # Local midnight of the start date, in the given zone or the data's own UTC offset.
    if timezone:
        try:
            tz = ZoneInfo(timezone)
        except (ZoneInfoNotFoundError, ValueError):
            raise InputError(f"time zone {timezone!r} is not known (use e.g. America/Chicago)",
                             where="--timezone") from None
    else:
        any_hour = next(iter(da or rt))
        tz = _first_offset(price_paths, location) or any_hour.tzinfo
    first = dt.datetime.combine(start, dt.time(0), tz).astimezone(UTC)
    end = dt.datetime.combine(start + dt.timedelta(days=days), dt.time(0), tz).astimezone(UTC)
    n = int((end - first).total_seconds() // 3600)
    grid = [first + dt.timedelta(hours=k) for k in range(n)]
    local = [g.astimezone(tz).replace(tzinfo=None) for g in grid]

    def label(k):
        return f"{location} hour {local[k]:%Y-%m-%d %H:%M}"

    def in_prices(k):
        return names

    if not any(g in da for g in grid):
        raise InputError(f"no day-ahead prices for {location} from {start} for {days} days", where=names)
    if not any(g in temps for g in grid):
        raise InputError(f"no temperatures of {weather.station} from {start} for {days} days", where=weather_path)
    price_da = np.array([da.get(g, np.nan) for g in grid])
    price_rt = np.array([rt.get(g, np.nan) for g in grid])
    t_out = np.array([temps.get(g, np.nan) for g in grid])
    price_da, _ = fill_gaps(price_da, max_gap_h, "the day-ahead price", label, where=in_prices)
    t_out, t_filled = fill_gaps(t_out, max_gap_h, f"the temperature of {weather.station}", label,
                                where=lambda k: str(weather_path))
    if comfort_profile is None:
        cmin, cmax = expand_comfort(settings, n)
    else:
        cmin, cmax = comfort_profile.expand(settings, [h.hour for h in local])
    gain = None if heat_gain_profile is None else heat_gain_profile.expand([h.hour for h in local])
    hourly = HourlyInputs(local, price_da, t_out, cmin, cmax, price_rt, heat_gain_f=gain)
    return SeasonData(hourly, location, weather.station, int(np.isnan(price_rt).sum()), int(t_filled.sum()),
                      [str(p) for p in price_paths] + [str(weather_path)], rt_location or location, grid)


def _first_offset(paths, location):
    """The UTC offset of the first row for ``location`` (fixed offset; no DST inside a summer)."""
    for path in paths:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            for row in csv.DictReader(fh):
                if row.get("location") == location:
                    return dt.datetime.fromisoformat(row["timestamp"]).tzinfo
    return None


def _parse_date(text):
    try:
        return dt.date.fromisoformat(str(text))
    except ValueError:
        raise InputError(f"start date {text!r} is not YYYY-MM-DD", where="--start") from None


# --------------------------------------------------------------------------- scorecard

def kpis(price_rt, power_kw, temp_f, cmin, cmax):
    from .thermal import discomfort_f_h

    d = discomfort_f_h(temp_f, cmin, cmax)
    d = np.where(d < 1e-6, 0.0, d)
    return {
        "energy_kwh": float(np.sum(power_kw)),
        "cost_usd": float(hourly_cost(price_rt, power_kw).sum()),
        "peak_kw": float(np.max(power_kw)) if len(power_kw) else 0.0,
        "discomfort_f_h": float(d.sum()),
    }


def _savings(base, value):
    return 0.0 if base == 0 else (base - value) / abs(base) * 100.0


def scorecard_rows(result: MpcResult, labels: Optional[dict] = None):
    """Per-day rows and a final 'total' row: dicts with the columns of :func:`scorecard_header`
    (``labels`` gives the text columns location, rt_location, station; default empty)."""
    series = result.strategy_series()
    strategies = strategies_of(result)
    rows = []
    days = list(np.unique(result.day)) + ["total"]
    for d in days:
        idx = np.arange(result.n_hours) if d == "total" else np.flatnonzero(result.day == d)
        first = result.hour_start[idx[0]]
        row = {
            "day": "total" if d == "total" else (f"{first:%Y-%m-%d}" if hasattr(first, "strftime") else int(d)),
            "hours": int(len(idx)),
            "mean_price_da": float(np.mean(result.price_da[idx])),
            "mean_price_rt": float(np.mean(result.price_rt[idx])),
            "rt_hours_filled": int(result.rt_filled[idx].sum()),
        }
        for name in strategies:
            power, temp = series[name]
            for key, value in kpis(result.price_rt[idx], power[idx], temp[idx], result.comfort_min_f[idx],
                                   result.comfort_max_f[idx]).items():
                row[f"{name}_{key}"] = value
        for name in strategies[1:]:
            row[f"{name}_savings_pct"] = _savings(row["inelastic_cost_usd"], row[f"{name}_cost_usd"])
        row.update({key: str((labels or {}).get(key, "")) for key in TEXT_COLUMNS})
        rows.append(row)
    return rows


def scorecard_header(strategies=STRATEGIES):
    cols = ["day", "hours", "mean_price_da", "mean_price_rt", "rt_hours_filled"]
    cols += [f"{s}_{k}" for s in strategies for k, _ in KPIS]
    cols += [f"{s}_savings_pct" for s in strategies[1:]]
    return cols + list(TEXT_COLUMNS)


def csv_text(value: str) -> str:
    """CSV text a spreadsheet app shows as text: a leading ' when it starts like a formula (OWASP)."""
    return "'" + value if value.startswith(FORMULA_PREFIXES) else value


def _strategies_of_rows(rows):
    keys = rows[0] if rows else {}
    return STRATEGIES + tuple(s for s in EXTRA_STRATEGIES if f"{s}_cost_usd" in keys)


def scorecard_csv_text(rows) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    header = scorecard_header(_strategies_of_rows(rows))
    writer.writerow(header)
    for row in rows:
        writer.writerow([f"{v:.6f}".rstrip("0").rstrip(".") if isinstance(v, float) else
                         csv_text(v) if isinstance(v, str) else v for v in (row[c] for c in header)])
    return buf.getvalue()


def write_scorecard_csv(rows, target):
    write_text_atomic(target, scorecard_csv_text(rows))


def _append(ws, values):
    """``ws.append`` with every str cell stored as text: data such as '=1+1' never becomes a formula."""
    ws.append(values)
    for cell in ws[ws.max_row]:
        if isinstance(cell.value, str):
            cell.data_type = "s"


def write_scorecard_workbook(result: MpcResult, rows, target, info: dict):
    """Scorecard workbook: sheets Scorecard (per day + total, chart), Summary (KPIs, settings,
    data) and Hours (the hourly trace of every strategy). The workbook holds no formulas."""
    import openpyxl
    from openpyxl.chart import BarChart, Reference
    from openpyxl.styles import Font

    from .workbook import REPRODUCIBLE_TIME, save_workbook

    bold = Font(bold=True)
    wb = openpyxl.Workbook()
    wb.properties.creator = "alm-sheet"
    wb.properties.created = wb.properties.modified = dt.datetime(*REPRODUCIBLE_TIME)

    ws = wb.active
    ws.title = "Scorecard"
    strategies = strategies_of(result)
    header = scorecard_header(strategies)
    _append(ws, ["alm-sheet backtest scorecard: " + info.get("title", "")])
    ws["A1"].font = Font(bold=True, size=14)
    ws.append(["Costs at real-time prices; savings against the inelastic thermostat baseline."])
    ws.append(header)
    for cell in ws[3]:
        cell.font = bold
    for row in rows:
        _append(ws, [row[c] for c in header])
    last = ws.max_row
    for row in ws.iter_rows(min_row=4, max_row=last, min_col=3, max_col=len(header) - len(TEXT_COLUMNS)):
        for cell in row:
            cell.number_format = "0.00"
    ws[f"A{last}"].font = bold
    ws.freeze_panes = "B4"
    if last - 1 >= 4:
        chart = BarChart()
        chart.title = "Daily cost at RT prices by strategy"
        chart.y_axis.title = "$"
        chart.height, chart.width = 8, 22
        for name in strategies:
            col = header.index(f"{name}_cost_usd") + 1
            chart.add_data(Reference(ws, min_col=col, min_row=3, max_row=last - 1), titles_from_data=True)
        chart.set_categories(Reference(ws, min_col=1, min_row=4, max_row=last - 1))
        chart.x_axis.delete = False
        chart.y_axis.delete = False
        ws.add_chart(chart, f"A{last + 3}")

    ss = wb.create_sheet("Summary")
    total = rows[-1]
    summary = [
        ("Cost projected at DA (day-ahead plan)", result.cost_projected_da, "$"),
        ("Cost of the day-ahead plan at RT", result.cost_da_plan_rt, "$"),
        ("Cost realized by the MPC at RT", result.cost_realized_rt, "$"),
        ("Hindsight optimum at RT", result.cost_perfect_rt, "$"),
        ("Inelastic baseline at RT", result.cost_inelastic_rt, "$"),
        ("MPC savings vs baseline", total["mpc_savings_pct"], "%"),
        ("Discomfort, MPC", result.discomfort_mpc_f_h, "°F·h"),
        *[(f"Cost at RT, {STRATEGY_LABELS[n]}", total[f"{n}_cost_usd"], "$") for n in strategies[4:]],
        *[(f"Discomfort, {STRATEGY_LABELS[n]}", total[f"{n}_discomfort_f_h"], "°F·h") for n in strategies[4:]],
        ("Outdoor forecast of the controller", result.forecast_name,
         "MPC and day-ahead plan; hindsight and the thermostat see the observed weather"),
        ("Hours", result.n_hours, "h"),
        ("RT hours filled", int(result.rt_filled.sum()), "h"),
    ]
    ss.append(["Summary"])
    ss["A1"].font = Font(bold=True, size=14)
    for label, value, unit in summary:
        ss.append([label, value, unit])
    ss.append([])
    ss.append(["Settings and options"])
    ss[f"A{ss.max_row}"].font = bold
    s, o = result.settings, result.options
    for key in ("epsilon", "gamma_f_per_kw", "outdoor_coupling", "heat_gain_f", "p_min_kw", "p_max_kw", "ramp_kw_per_h", "min_part_load",
                "t_initial_f", "t_set_f", "comfort_min_f", "comfort_max_f", "discomfort_penalty_per_f_h",
                "comfort_mode"):
        value = getattr(s, key)
        ss.append([key, "" if value is None else value])
    for key in ("horizon_h", "horizon_mode", "da_publish_hour", "plant_epsilon", "plant_gamma_f_per_kw",
                "plant_outdoor_coupling", "plant_heat_gain_f", "max_gap_h", "rt_gap_fill"):
        value = getattr(o, key)
        ss.append([key, "(model)" if value is None and key.startswith("plant") else
                   "all known" if value is None else value])
    # What the controller knew, so the scorecard can be reproduced from its own Summary.
    forecast = o.forecast
    source = getattr(forecast, "source", None)
    ss.append(["forecast", str(getattr(source, "path", None) or getattr(forecast, "name", forecast))])
    for key in ("measurement_noise_f", "noise_seed", "adapt", "adapt_forgetting", "adapt_min_hours"):
        ss.append([key, getattr(o, key)])
    ss.append(["solver", result.solver])
    ss.append([])
    ss.append(["Data"])
    ss[f"A{ss.max_row}"].font = bold
    for key, value in info.items():
        if not key.startswith("_"):  # "_t_out" is data for the Hours sheet
            _append(ss, [key, str(value)])
    ss.column_dimensions["A"].width = 40
    ss.column_dimensions["B"].width = 18

    hs = wb.create_sheet("Hours")
    cols = ["hour_start", "price_da", "price_rt", "rt_filled", "t_out_f", "comfort_min_f", "comfort_max_f"]
    series = result.strategy_series()
    for name in strategies:
        cols += [f"{name}_power_kw", f"{name}_temp_f"]
    hs.append(cols)
    for cell in hs[1]:
        cell.font = bold
    t_out = info.get("_t_out")
    for k in range(result.n_hours):
        line = [result.hour_start[k], float(result.price_da[k]), float(result.price_rt[k]),
                "filled" if result.rt_filled[k] else "", None if t_out is None else float(t_out[k]),
                float(result.comfort_min_f[k]), float(result.comfort_max_f[k])]
        for name in strategies:
            power, temp = series[name]
            line += [round(float(power[k]), 6), round(float(temp[k]), 6)]
        hs.append(line)
    for (cell,) in hs.iter_rows(min_row=2, max_row=hs.max_row, max_col=1):
        cell.number_format = "yyyy-mm-dd hh:mm"
    hs.column_dimensions["A"].width = 18
    hs.freeze_panes = "B2"
    if result.options.adapt:
        write_adaptation_sheet(wb, result.adapt_log, kpis=[
            (STRATEGY_LABELS[n], total[f"{n}_cost_usd"], total[f"{n}_discomfort_f_h"]) for n in strategies[2:]])
    save_workbook(wb, target)


def write_adaptation_sheet(wb, updates, title="Adaptation", kpis=()):
    """Every check of the online adapter: hour, hours of data, accepted or not and why, the
    candidate and the model in use after it, and both one-step RMSEs (°F) on the recent hours."""
    from openpyxl.styles import Font

    from .identification.online import ADAPT_COLUMNS

    if title in wb.sheetnames:
        del wb[title]
    ws = wb.create_sheet(title)
    ws.append(["Online adaptation (recursive least squares with forgetting; docs/model.md, Adaptation): "
               f"{sum(u.accepted for u in updates)} of {len(updates)} check(s) accepted"])
    ws["A1"].font = Font(bold=True)
    if kpis:
        ws.append(["strategy", "cost at RT ($)", "discomfort (°F·h)"])
        for label, cost, disc in kpis:
            _append(ws, [label, cost, disc])
        ws.append([])
    ws.append(list(ADAPT_COLUMNS))
    for cell in ws[ws.max_row]:
        cell.font = Font(bold=True)
    for u in updates:
        row = u.as_row()
        _append(ws, [row[c] if not (isinstance(row[c], float) and row[c] != row[c]) else None
                     for c in ADAPT_COLUMNS])
        if hasattr(row["when"], "year"):  # the hour's start: a date-time cell
            ws.cell(ws.max_row, 1).number_format = "yyyy-mm-dd hh:mm"
    ws.column_dimensions["A"].width = 28
    ws.column_dimensions["D"].width = 40
    return ws


def run_backtest(price_paths, weather_path, location, start, days, settings: Settings, options: MpcOptions,
                 station=None, timezone=None, progress=True, rt_location=None,
                 comfort_profile: Optional[ComfortProfile] = None,
                 heat_gain_profile: Optional[HeatGainProfile] = None):
    """Load the season, run the loop with a progress bar; returns (SeasonData, MpcResult, rows)."""
    from tqdm import tqdm

    settings = settings.with_values(price_unit="$/MWh")  # tidy CSVs are in $/MWh
    season = load_season(price_paths, weather_path, location, start, days, settings, station, timezone,
                         options.max_gap_h, rt_location, comfort_profile, heat_gain_profile)
    n = season.hourly.n_hours
    from .forecast import FORECAST_KINDS, make_forecast

    if isinstance(options.forecast, (str, Path)) and options.forecast not in FORECAST_KINDS:
        import dataclasses

        options = dataclasses.replace(options, forecast=make_forecast(options.forecast, season.hours_utc,
                                                                      season.station))
    with tqdm(total=n, unit="h", desc=f"MPC {location}", disable=None if progress else True) as bar:
        result = run_mpc(settings, season.hourly, options, progress=lambda k: bar.update(),
                         hour_label=lambda k: f"{location} hour {season.hourly.hour_start[k]:%Y-%m-%d %H:%M}",
                         where=lambda k: ", ".join(str(p) for p in price_paths))
    labels = {"location": location, "rt_location": season.rt_location, "station": season.station}
    return season, result, scorecard_rows(result, labels)
