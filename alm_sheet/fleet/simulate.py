"""One home over the fleet's hours, and a chunk of homes: pure functions, numpy in and out.

Strategies (the program a home runs), each compared with the thermostat baseline on the same
prices:

- ``day-ahead``: every day planned at its local midnight on that day's DA prices, from the state
  the previous day left (:func:`alm_sheet.mpc.day_ahead_plan`, the one LP of
  :func:`alm_sheet.formulation.build_lp`); costs at DA prices;
- ``mpc``: the hourly receding-horizon loop (:func:`alm_sheet.mpc.run_mpc`, warm-started HiGHS);
  costs at RT prices (RT gaps filled as ``alm-sheet backtest`` does).

β and g enter through the driving temperature ``Td(k) = β·Tout(k) + g``
(:func:`alm_sheet.thermal.driving_temperature_f`): it is passed *as* ``t_out`` together with
settings that have β = 1, g = 0. The model ``T(k+1) = ε·T + (1−ε)·(β·Tout + γ·P + g)`` is then
``ε·T + (1−ε)·(Td + γ·P)``, which is what every core function computes whether or not it reads
``Settings.outdoor_coupling``/``heat_gain_f`` itself — correct before and after those fields are
honoured by build_lp (with β = 1, g = 0 they are a no-op), and never applied twice.

Per-home KPIs: cost $ (price · P · 1 h / 1000), energy kWh, peak kW, discomfort °F·h (T(k+1)
outside the comfort zone), savings = baseline − program ($ and % of |baseline|).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import AlmSheetError
from ..mpc import MpcOptions, day_ahead_plan, run_mpc
from ..plan import hourly_cost
from ..settings import HourlyInputs, expand_comfort
from ..thermal import discomfort_f_h, driving_temperature_f, simulate_temperature_f, thermostat_schedule

STRATEGIES = ("day-ahead", "mpc")
TOL = 1e-6

SCORE_COLUMNS = ("home_id", "line", "location", "station", "status", "hours", "cost_baseline_usd", "cost_program_usd",
                 "savings_usd", "savings_pct", "energy_baseline_kwh", "energy_program_kwh", "peak_baseline_kw",
                 "peak_program_kw", "discomfort_baseline_f_h", "discomfort_program_f_h")


def driving_temperature(home, series):
    """Td(k) = β·Tout(k) + g of the home, °F (the t_out the LP and the thermostat are given)."""
    return np.asarray(driving_temperature_f(series.t_out_f, home.outdoor_coupling, home.heat_gain_f), dtype=float)


def comfort(home, n_hours):
    return expand_comfort(home.settings, n_hours)


def baseline(home, td, t_initial_f=None):
    """The thermostat holding t_set_f: (power_kw, temp_f) per hour, on the driving temperature."""
    s = home.settings
    return thermostat_schedule(s.t_initial_f if t_initial_f is None else t_initial_f, td, s.t_set_f, s.epsilon,
                               s.gamma_f_per_kw, s.p_min_kw, s.p_max_kw, s.ramp_kw_per_h, s.p_initial_kw,
                               s.min_part_load)


def discomfort(temp_f, cmin, cmax):
    d = discomfort_f_h(temp_f, cmin, cmax)
    return np.where(d < TOL, 0.0, d)  # solver tolerances leave ~1e-8 °F, not discomfort


def score(home, series, price, p_base, t_base, p_prog, t_prog, cmin, cmax):
    """The scorecard row of one home (see SCORE_COLUMNS)."""
    cost_b = float(hourly_cost(price, p_base).sum())
    cost_p = float(hourly_cost(price, p_prog).sum())
    return {
        "home_id": home.home_id, "line": home.line, "location": home.location, "station": series.station,
        "status": "ok", "hours": int(len(price)),
        "cost_baseline_usd": cost_b, "cost_program_usd": cost_p, "savings_usd": cost_b - cost_p,
        "savings_pct": 0.0 if cost_b == 0 else (cost_b - cost_p) / abs(cost_b) * 100.0,
        "energy_baseline_kwh": float(np.sum(p_base)), "energy_program_kwh": float(np.sum(p_prog)),
        "peak_baseline_kw": float(np.max(p_base)), "peak_program_kw": float(np.max(p_prog)),
        "discomfort_baseline_f_h": float(discomfort(t_base, cmin, cmax).sum()),
        "discomfort_program_f_h": float(discomfort(t_prog, cmin, cmax).sum()),
    }


def failed_row(home_id, line, location, message):
    row = {c: None for c in SCORE_COLUMNS}
    row.update(home_id=home_id, line=line, location=location, status=f"error: {message}")
    return row


def run_home(home, series, strategy="day-ahead", solver="highs", notes=None):
    """(scorecard row, baseline power kW, program power kW, settlement price $/MWh) of one home.
    ``notes`` (a list) gets (home_id, first hour index of the day, text) for each day whose hard
    comfort zone could not be kept and was planned with the soft zone."""
    s = home.settings
    n = series.n_hours
    td = driving_temperature(home, series)
    cmin, cmax = comfort(home, n)
    p_base, t_base = baseline(home, td)
    if strategy == "day-ahead":
        price = series.price_da
        soft_days = []
        p_prog, t_prog = day_ahead_plan(s, s, price, td, cmin, cmax, series.day, solver, soft_days=soft_days)
        if notes is not None:
            notes.extend((home.home_id, a, f"home {home.home_id}, {series.hour_start[a]:%Y-%m-%d}: the room cannot "
                                           f"keep the hard comfort zone; that day was planned with the soft zone")
                         for a in soft_days)
    elif strategy == "mpc":
        hourly = HourlyInputs(series.naive_hour_start, series.price_da, td, cmin, cmax, series.price_rt)
        result = run_mpc(s, hourly, MpcOptions(rt_gap_fill="da"),
                         hour_label=lambda k: f"{home.location} hour {series.hour_start[k]:%Y-%m-%d %H:%M}")
        price, p_prog, t_prog = result.price_rt, result.power_kw, result.temp_f
        # The baseline settles at the same (RT) prices as the program.
    else:
        raise ValueError(f"unknown strategy {strategy!r}")
    row = score(home, series, price, p_base, t_base, p_prog, t_prog, cmin, cmax)
    return row, p_base, p_prog, np.asarray(price, dtype=float)


@dataclass
class ChunkResult:
    """What a task sends back: one row per home (in chunk order) and the chunk's hourly sums."""

    index: int
    rows: list
    load_baseline_kw: np.ndarray
    load_program_kw: np.ndarray
    price_sum: np.ndarray  # Σ over the chunk's good homes of their settlement price, $/MWh
    n_ok: int  # good homes (the fleet's price is Σ price_sum / Σ n_ok: the mean price its homes see)
    notes: list = field(default_factory=list)  # (home_id, day's first hour, text): hard zones planned soft


def run_chunk(index, homes, series_by_key, strategy="day-ahead", solver="highs", n_hours=None):
    """Run the homes of one chunk in order; a home that fails at run time gets an error row.

    Sums are taken in chunk order, so a chunk gives the same bits wherever it runs.
    """
    n = n_hours if n_hours is not None else next(iter(series_by_key.values())).n_hours
    load_b, load_p = np.zeros(n), np.zeros(n)
    price_sum = np.zeros(n)
    n_ok = 0
    rows, notes = [], []
    for home in homes:
        series = series_by_key[(home.location, home.station)]
        try:
            row, p_base, p_prog, settle = run_home(home, series, strategy, solver, notes)
        except AlmSheetError as exc:
            rows.append(failed_row(home.home_id, home.line, home.location, str(exc)))
            continue
        load_b += p_base
        load_p += p_prog
        price_sum += settle
        n_ok += 1
        rows.append(row)
    return ChunkResult(index, rows, load_b, load_p, price_sum, n_ok, notes)


def simulate_day(home, td_day, power_kw, t_now_f):
    """Room temperature at the end of each hour of a day run with ``power_kw`` from ``t_now_f``."""
    s = home.settings
    return simulate_temperature_f(t_now_f, td_day, power_kw, s.epsilon, s.gamma_f_per_kw)
