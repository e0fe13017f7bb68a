"""Receding-horizon (model predictive) control of the AC, as in the paper's Figs. 8–9.

Every hour t:

1. build the window of ``H`` hours t..t+H−1 (see :func:`window_inputs`): the price of hour t is
   the real-time price (the only certain one), later hours use the day-ahead prices that are
   published at hour t, and hours whose day-ahead price is not yet published use the
   **forecast "same hour of the last known day"** (the DA price 24·m hours earlier, the
   smallest m that lands on a published hour). Outdoor temperature comes from
   ``options.forecast`` (:mod:`alm_sheet.forecast`: perfect — the default here —, persistence
   or issued forecasts); comfort bounds inside the table are taken as known; beyond the end of
   the table they repeat the last day the same way. The controller sees the room with
   ``options.measurement_noise_f`` noise; with ``options.adapt`` a second loop re-estimates its
   model online (strategy ``mpc_adapt``), and a plant that differs from the model adds the loop
   that knows it (``mpc_true``). In ``fixed`` mode the window is always H hours long; in
   ``shrink`` mode it ends with the table (t..N−1), only when the user asks for it;
2. solve the window LP (one formulation: :func:`alm_sheet.formulation.build_lp`);
3. apply the first hour's power to the room. The room may follow a different ("true") ε, γ,
   β or g than the model (``plant_epsilon`` / ``plant_gamma_f_per_kw`` /
   ``plant_outdoor_coupling`` / ``plant_heat_gain_f``), so a user can see what a mis-estimated
   model costs. Both follow T(k+1) = ε·T(k) + (1−ε)·(β·Tout(k) + γ·P(k) + g(k)); the model's g
   may be per hour (the workbook's ``heat_gain_hourly_f``), a plant g given here is a constant;
4. move on with the measured temperature and the applied power as the new state.

Day-ahead publication: with ``da_publish_hour = 14`` (default), the prices of day D+1 are known
from 14:00 of day D on (ERCOT and ISO-NE post DAM results around 13:30). ``None`` means every
day-ahead price of the table is known from the start.

Costs (all $, at the prices named): ``cost_realized_rt`` = Σ RT(t)·P_applied(t)·1 h/1000;
``cost_projected_da`` = the day-ahead plan (each day solved at midnight on its 24 DA prices,
then applied open-loop) at DA prices, and ``cost_da_plan_rt`` the same plan at RT prices;
``cost_perfect_rt`` = hindsight optimum (one LP over the whole table, RT known, true plant);
``cost_inelastic_rt`` = the thermostat baseline at RT. Discomfort in °F·h on the true plant.

Missing real-time hours (NaN) are filled by :func:`fill_gaps`: gaps of at most
``max_gap_h`` hours between two known hours are interpolated linearly; longer gaps are an
error naming the first hour, unless ``rt_gap_fill = "da"`` fills them with the DA price.
Negative prices and $5000+/MWh spikes need nothing special: the LP is linear in the price.

Pure: numbers in, numbers out; no file or workbook code.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from .errors import InfeasibleError, InputError
from .fast_lp import WINDOW_SOLVERS, make_window_solver
from .forecast import make_forecast
from .identification.online import OnlineAdapter, ThermalModel
from .levels import power_to_level
from .plan import explain_discomfort, hourly_cost, solve_power
from .settings import MAX_HOURS, HourlyInputs, Settings
from .thermal import discomfort_f_h, next_temperature_f, simulate_temperature_f, thermostat_schedule

HORIZON_MODES = ("fixed", "shrink")
RT_GAP_FILLS = ("interpolate", "da")
TOL = 1e-6


@dataclass(frozen=True)
class MpcOptions:
    """How the loop runs. Units in the names."""

    horizon_h: int = 24
    horizon_mode: str = "fixed"  # "fixed" | "shrink"
    da_publish_hour: Optional[int] = 14  # hour of day from which tomorrow's DA is known; None: all known
    plant_epsilon: Optional[float] = None  # None: the plant is the model
    plant_gamma_f_per_kw: Optional[float] = None
    plant_outdoor_coupling: Optional[float] = None  # true β (None: the model's)
    plant_heat_gain_f: Optional[float] = None  # true g, °F, constant (None: the model's, per hour if it has one)
    solver: str = "auto"  # "auto" (highs-warm for LP, cbc for MILP) or one of fast_lp.WINDOW_SOLVERS
    max_gap_h: int = 3  # longest RT/weather gap filled by interpolation
    rt_gap_fill: str = "interpolate"  # "interpolate" (then error) | "da" (longer gaps take the DA price)
    # The hindsight optimum with unloading steps is one MILP over the whole table; CBC may need
    # hours for a season, so it stops here with its best schedule (never worse than the MPC's,
    # which it starts from) and the result says so. None: no limit.
    hindsight_time_limit_s: Optional[float] = 30.0
    # What the controller knows (see alm_sheet.forecast and docs/model.md "Adaptation"): the
    # outdoor forecast ("perfect", "persistence" or a forecast object), noise on its view of the
    # room (°F, one σ, seeded), and online adaptation of its model (the strategy "mpc_adapt").
    forecast: object = "perfect"
    measurement_noise_f: float = 0.0
    noise_seed: int = 0
    adapt: bool = False
    adapt_forgetting: float = 0.99
    adapt_min_hours: int = 48
    adapt_window_h: int = 48

    def validate(self, settings: Settings) -> "MpcOptions":
        if not 1 <= int(self.horizon_h) <= MAX_HOURS or int(self.horizon_h) != self.horizon_h:
            raise InputError(f"horizon must be a whole number of hours 1..{MAX_HOURS}, got {self.horizon_h}",
                             where="--horizon")
        if self.horizon_mode not in HORIZON_MODES:
            raise InputError(f"horizon mode must be 'fixed' or 'shrink', got {self.horizon_mode!r}",
                             where="--horizon-mode")
        if self.da_publish_hour is not None and not 0 <= self.da_publish_hour <= 23:
            raise InputError(f"DA publish hour must be 0..23, got {self.da_publish_hour}", where="--da-publish-hour")
        if self.solver not in ("auto",) + WINDOW_SOLVERS:
            raise InputError(f"solver must be one of auto, {', '.join(WINDOW_SOLVERS)}, got {self.solver!r}",
                             where="--solver")
        if self.max_gap_h < 0:
            raise InputError(f"max gap must be >= 0 hours, got {self.max_gap_h}", where="--max-gap")
        if self.hindsight_time_limit_s is not None and not self.hindsight_time_limit_s > 0:
            raise InputError(f"hindsight time limit must be > 0 s, got {self.hindsight_time_limit_s}",
                             where="--hindsight-time-limit")
        if self.rt_gap_fill not in RT_GAP_FILLS:
            raise InputError(f"RT gap fill must be one of {', '.join(RT_GAP_FILLS)}, got {self.rt_gap_fill!r}",
                             where="--rt-gap-fill")
        if not self.measurement_noise_f >= 0:
            raise InputError(f"measurement noise must be >= 0 °F, got {self.measurement_noise_f}",
                             where="--measurement-noise-f")
        if not 0.0 < self.adapt_forgetting <= 1.0:
            raise InputError(f"forgetting factor must be in (0, 1], got {self.adapt_forgetting}",
                             where="--adapt-forgetting")
        if self.adapt_min_hours < 1 or self.adapt_window_h < 1:
            raise InputError("adaptation needs at least 1 hour of data and a window of at least 1 hour",
                             where="--adapt-min-hours")
        plant_settings(settings, self)  # validates the true ε/γ/β/g
        return self

    def window_solver_name(self, settings: Settings) -> str:
        if self.solver != "auto":
            return self.solver
        return "cbc" if settings.min_part_load > 0 else "highs-warm"

    def rebuild_backend(self, settings: Settings) -> str:
        """Back-end of the one-off LPs (DA plans, hindsight): HiGHS beside the fast path, else CBC."""
        return "highs" if self.window_solver_name(settings) in ("highs-warm", "highs") else "cbc"


PLANT_OPTIONS = {"epsilon": ("plant_epsilon", "--plant-epsilon"),
                 "gamma_f_per_kw": ("plant_gamma_f_per_kw", "--plant-gamma"),
                 "outdoor_coupling": ("plant_outdoor_coupling", "--plant-outdoor-coupling"),
                 "heat_gain_f": ("plant_heat_gain_f", "--plant-heat-gain-f")}


def plant_settings(settings: Settings, options: MpcOptions) -> Settings:
    """The settings of the room as it really behaves (the model's, with the true ε/γ/β/g if given)."""
    changes = {field: float(getattr(options, attr)) for field, (attr, _) in PLANT_OPTIONS.items()
               if getattr(options, attr) is not None}
    names = {name: flag for name, (_, flag) in PLANT_OPTIONS.items()}
    try:
        return settings.with_values(**changes).validate(lambda n: names.get(n, n))
    except InputError as exc:
        message = exc.message
        for name in ("epsilon", "outdoor_coupling", "heat_gain_f"):
            message = message.replace(f"{name} must", f"true {name} must")
        raise InputError(message.replace("gamma_f_per_kw", "true gamma"), exc.where) from None


def plant_heat_gain(options: MpcOptions, model_heat_gain_f):
    """g per hour of the plant for the thermal functions: the model's per-hour g (None: its
    constant) unless ``--plant-heat-gain-f`` gives the true constant (then None: the plant
    settings' constant)."""
    return None if options.plant_heat_gain_f is not None else model_heat_gain_f


# --------------------------------------------------------------------------- data preparation

def fill_gaps(values, max_gap_h: int, what: str, hour_label: Callable[[int], str], fallback=None,
              where: Optional[Callable[[int], str]] = None, hint: str = "a larger --max-gap"):
    """Fill NaN hours of ``values``.

    Runs of at most ``max_gap_h`` NaNs with a known hour on both sides are interpolated
    linearly; such runs at the start or end of the table take the nearest known hour. Other runs take ``fallback`` (an array of the same length) when given, else they
    are an :class:`InputError` naming the run's first hour (``where(k)`` says where that hour
    lives, e.g. the file or cell; default: ``hour_label(k)``).

    Returns (filled array, bool mask of the hours that were filled).
    """
    arr = np.asarray(values, dtype=float).copy()
    missing = np.isnan(arr)
    if not missing.any():
        return arr, missing
    n = len(arr)
    k = 0
    while k < n:
        if not missing[k]:
            k += 1
            continue
        end = k
        while end < n and missing[end]:
            end += 1
        length = end - k
        if 0 < k and end < n and length <= max_gap_h:
            left, right = arr[k - 1], arr[end]
            arr[k:end] = left + (right - left) * np.arange(1, length + 1) / (length + 1)
        elif length <= max_gap_h and length < n:
            arr[k:end] = arr[end] if k == 0 else arr[k - 1]  # at an end of the table: the nearest hour
        elif fallback is not None:
            arr[k:end] = np.asarray(fallback, dtype=float)[k:end]
        else:
            span = f"{length} hour{'s' if length > 1 else ''}"
            why = f"longer than the {max_gap_h} h that are filled"
            raise InputError(f"{what} is missing for {span} from {hour_label(k)} ({why}); fill it in, or use "
                             f"{hint}", where=(where or hour_label)(k))
        k = end
    return arr, missing


def calendar(hour_start):
    """(day index, hour of day) per hour: calendar days for datetimes; for hour numbers h the hour
    of day h mod 24, a new day at each multiple of 24."""
    n = len(hour_start)
    if n and isinstance(hour_start[0], dt.datetime):
        dates = [h.date() for h in hour_start]
        day = np.zeros(n, dtype=int)
        for k in range(1, n):
            day[k] = day[k - 1] + (dates[k] != dates[k - 1])
        hod = np.array([h.hour for h in hour_start], dtype=int)
        return day, hod
    # An hour number h is the hour starting at h mod 24 o'clock (docs/hours.md); day 0 is the first's.
    h = np.floor(np.asarray(hour_start, dtype=float)).astype(int) if n else np.arange(0)
    return h // 24 - (h[0] // 24 if n else 0), h % 24


def known_da_until(day, hod, da_publish_hour: Optional[int]):
    """Per hour t, the last hour index whose DA price is published at t."""
    n = len(day)
    if da_publish_hour is None:
        return np.full(n, n - 1, dtype=int)
    day_end = np.zeros(day.max() + 2 if n else 1, dtype=int)
    for k in range(n):
        day_end[day[k]] = k
    day_end[-1] = n - 1
    nxt = np.minimum(day + (hod >= da_publish_hour), len(day_end) - 1)
    out = day_end[nxt]
    out[nxt > day.max()] = n - 1
    return out


def _same_hour_earlier(k, last_known, hod=None):
    """Index of the same hour on the last day up to ``last_known``: k − 24·m, m ≥ 0 smallest.

    ``hod`` (hour of day per row) is given for tables with 23- or 25-hour days (DST), where the
    same clock hour is not 24 rows back: then the last row ≤ last_known with that hour of day.
    """
    k = np.asarray(k)
    if k.size and k.max() <= last_known:
        return k.copy()  # every hour known (what both rules below give then); the common case
    if hod is None:
        m = np.maximum(np.ceil((k - last_known) / 24.0), 0).astype(int)
        j = k - 24 * m
        return np.where(j < 0, last_known, j)
    n = len(hod)
    hours = np.where(k < n, hod[np.minimum(k, n - 1)], (hod[n - 1] + (k - (n - 1))) % 24)
    known_hod = hod[: last_known + 1]
    out = k.copy()
    for i in np.flatnonzero(k > last_known):
        rows = np.flatnonzero(known_hod == hours[i])
        out[i] = rows[-1] if rows.size else last_known
    return out


def window_inputs(t: int, horizon_h: int, horizon_mode: str, price_da, price_rt, t_out_f, comfort_min_f,
                  comfort_max_f, known_until: int, hod=None):
    """The LP inputs of the window that starts at hour t (prices in $/MWh).

    Returns (price, t_out, cmin, cmax, n_active, is_forecast): arrays of ``horizon_h`` (the
    entries past ``n_active`` are padding in shrink mode), ``is_forecast`` marks hours priced by
    the "same hour of the last known day" rule. ``hod``: hour of day per row, needed only when
    the table has DST days (see :func:`_same_hour_earlier`).
    """
    n = len(price_da)
    k = t + np.arange(horizon_h)
    n_active = horizon_h if horizon_mode == "fixed" else min(horizon_h, n - t)
    known_until = min(int(known_until), n - 1)
    j_price = _same_hour_earlier(k, known_until, hod)
    j_data = _same_hour_earlier(k, n - 1, hod)
    price = price_da[j_price]
    price[0] = price_rt[t]
    is_forecast = k > known_until
    return price, t_out_f[j_data], comfort_min_f[j_data], comfort_max_f[j_data], n_active, is_forecast


# --------------------------------------------------------------------------- result

@dataclass
class MpcResult:
    """Per-hour trace of the loop plus the comparison strategies. Prices $/MWh, power kW,
    temperatures °F (end of hour), costs $, discomfort °F·h."""

    hour_start: list
    price_da: np.ndarray
    price_rt: np.ndarray  # after gap filling
    rt_filled: np.ndarray  # bool: RT hour filled (interpolated or DA)
    price_known: np.ndarray  # the price of hour t in the window solved at t (= RT(t))
    power_kw: np.ndarray  # applied
    temp_f: np.ndarray  # true plant, end of hour
    comfort_min_f: np.ndarray
    comfort_max_f: np.ndarray
    objective: np.ndarray  # each window's LP optimum ($, incl. discomfort penalty)
    n_forecast: np.ndarray  # window hours priced by the forecast rule
    snapshot_power_kw: np.ndarray  # N×H: the plan solved at hour t for hours t..t+H−1 (NaN: padding)
    snapshot_price: np.ndarray  # N×H: the prices that plan was solved with
    snapshot_forecast: np.ndarray  # N×H bool
    power_da_plan_kw: np.ndarray
    temp_da_plan_f: np.ndarray
    power_perfect_kw: np.ndarray
    temp_perfect_f: np.ndarray
    power_inelastic_kw: np.ndarray
    temp_inelastic_f: np.ndarray
    day: np.ndarray
    settings: Settings
    options: MpcOptions
    solver: str
    notes: list = field(default_factory=list)
    heat_gain_f: Optional[np.ndarray] = None  # the model's g per hour (°F); None: settings.heat_gain_f
    # More closed loops on the same data (name: (power_kw, temp_f)): "mpc_adapt" (the model
    # adapted online), "mpc_true" (the MPC knowing the true plant); and the adapter's checks.
    compare: dict = field(default_factory=dict)
    adapt_log: list = field(default_factory=list)
    forecast_name: str = "perfect"
    # What the board delivers for the levels of the applied power, replayed on the plant (min
    # on/off included, alm_sheet.actuation): kWh per hour, °F at the end of each hour.
    energy_board_hour: Optional[np.ndarray] = None
    temp_board_f: Optional[np.ndarray] = None
    board_actuation: str = ""
    # The levels the board ran, where they are not those of power_kw: a run log's (power_kw is
    # then what the board delivered for them, min on/off included). None: power_kw's levels.
    levels_run: Optional[np.ndarray] = None

    @property
    def cost_board_rt_hour(self):
        return hourly_cost(self.price_rt, self.energy_board_hour)  # kWh in one hour = average kW

    @property
    def cost_board_rt(self):
        return float(self.cost_board_rt_hour.sum())

    @property
    def discomfort_board_hour(self):
        return self._discomfort(self.temp_board_f)

    @property
    def discomfort_board_f_h(self):
        return float(self.discomfort_board_hour.sum())

    @property
    def n_hours(self):
        return len(self.power_kw)

    @property
    def level(self):
        if self.levels_run is not None:
            return np.asarray(self.levels_run, dtype=int)
        return power_to_level(self.power_kw, self.settings.p_max_kw)

    def _discomfort(self, temp):
        d = discomfort_f_h(temp, self.comfort_min_f, self.comfort_max_f)
        return np.where(d < TOL, 0.0, d)

    # per-hour series of every strategy
    def strategy_series(self):
        """{strategy: (power_kw, temp_f)} for 'inelastic', 'da_plan', 'mpc', 'hindsight'."""
        return {
            "inelastic": (self.power_inelastic_kw, self.temp_inelastic_f),
            "da_plan": (self.power_da_plan_kw, self.temp_da_plan_f),
            "mpc": (self.power_kw, self.temp_f),
            "hindsight": (self.power_perfect_kw, self.temp_perfect_f),
            **self.compare,
        }

    @property
    def cost_rt_hour(self):
        return hourly_cost(self.price_rt, self.power_kw)

    @property
    def discomfort_hour(self):
        return self._discomfort(self.temp_f)

    @property
    def cost_realized_rt(self):
        return float(self.cost_rt_hour.sum())

    @property
    def cost_projected_da(self):
        return float(hourly_cost(self.price_da, self.power_da_plan_kw).sum())

    @property
    def cost_da_plan_rt(self):
        return float(hourly_cost(self.price_rt, self.power_da_plan_kw).sum())

    @property
    def cost_perfect_rt(self):
        return float(hourly_cost(self.price_rt, self.power_perfect_kw).sum())

    @property
    def cost_inelastic_rt(self):
        return float(hourly_cost(self.price_rt, self.power_inelastic_kw).sum())

    @property
    def discomfort_mpc_f_h(self):
        return float(self.discomfort_hour.sum())

    def discomfort_of(self, strategy):
        return float(self._discomfort(self.strategy_series()[strategy][1]).sum())

    def total_objective(self, strategy):
        """Cost at RT plus the discomfort penalty: what every plan was optimised for."""
        power, temp = self.strategy_series()[strategy]
        cost = float(hourly_cost(self.price_rt, power).sum())
        return cost + self.settings.discomfort_penalty_per_f_h * float(self._discomfort(temp).sum())

    def surprise_hour(self) -> int:
        """The hour whose RT price differs most from its DA price (for the Figs. 8–9 chart)."""
        return int(np.argmax(np.abs(self.price_rt - self.price_da)))


# --------------------------------------------------------------------------- the loop

def prepare_prices(settings: Settings, hourly: HourlyInputs, options: MpcOptions,
                   hour_label: Optional[Callable[[int], str]] = None, where=None):
    """(DA $/MWh, RT $/MWh filled, filled mask); an InputError when there is no RT column."""
    label = hour_label or hourly.hour_label
    if hourly.price_rt is None:
        raise InputError("the MPC needs real-time prices: fill the real-time column (price_rt_per_mwh)",
                         where=(where or label)(0))
    factor = settings.price_factor
    da = np.asarray(hourly.price_da, dtype=float) * factor
    rt_raw = np.asarray(hourly.price_rt, dtype=float) * factor
    fallback = da if options.rt_gap_fill == "da" else None
    rt, filled = fill_gaps(rt_raw, options.max_gap_h, "the real-time price", label, fallback, where,
                           hint="--rt-gap-fill da (DA price for the gap) or a larger --max-gap")
    return da, rt, filled


def day_ahead_plan(settings: Settings, plant: Settings, price_da, t_out_f, cmin, cmax, day, backend: str,
                   notes=None, heat_gain_f=None, plant_heat_gain_f=None, forecast=None, soft_days=None):
    """Each day planned at its start on that day's DA prices from the state reached, then
    applied open-loop to the true plant. Returns (power_kw, temp_f). ``heat_gain_f`` /
    ``plant_heat_gain_f``: g per hour of the model / the plant (None: their settings' constant).

    ``forecast`` (an :mod:`alm_sheet.forecast` object, None: perfect): the outdoor temperatures
    the plan is made on, its window issued at the day's first hour, as the MPC's windows are;
    the plant always runs on the observed ``t_out_f``.

    Open loop, the room can drift (plant ≠ model) to where a hard zone cannot be kept the next
    day; that day is then planned with the soft zone, ``notes`` says so and ``soft_days`` (a list)
    gets the day's first hour index."""
    n = len(price_da)
    power = np.zeros(n)
    temp = np.zeros(n)
    t_now, p_prev = settings.t_initial_f, settings.p_initial_kw
    def part(gain, a, b):
        return None if gain is None else np.asarray(gain, dtype=float)[a:b]

    for d in np.unique(day):
        idx = np.flatnonzero(day == d)
        a, b = idx[0], idx[-1] + 1
        planned_t_out = t_out_f[a:b] if forecast is None else \
            np.asarray(forecast.window(a, np.asarray(t_out_f[a:b], dtype=float), t_out_f), dtype=float)
        args = (price_da[a:b], planned_t_out, cmin[a:b], cmax[a:b], backend, t_now, p_prev)
        try:
            p, _ = solve_power(settings, *args, heat_gain_f=part(heat_gain_f, a, b))
        except InfeasibleError:
            p, _ = solve_power(settings.with_values(comfort_mode="soft"), *args, heat_gain_f=part(heat_gain_f, a, b))
            if soft_days is not None:
                soft_days.append(int(a))
            if notes is not None:
                notes.append(f"day-ahead plan, day {int(d) + 1}: the open-loop room ({t_now:.2f} °F at its start) "
                             f"cannot keep the hard zone; that day was planned with the soft zone")
        power[a:b] = p
        temp[a:b] = simulate_temperature_f(t_now, t_out_f[a:b], p, plant.epsilon, plant.gamma_f_per_kw,
                                           **plant.drive(part(plant_heat_gain_f, a, b)))
        t_now, p_prev = temp[b - 1], p[-1]
    return power, temp


def _why_infeasible(settings, hourly, t, n_active, price, t_out, cmin, cmax, t_now, p_prev, gain=None):
    """The message for a window the hard zone cannot be kept in: the hours and reasons of the
    soft plan of the same window (as ``optimize`` explains a day)."""
    soft = settings.with_values(comfort_mode="soft")
    n = n_active
    gain = None if gain is None else np.asarray(gain, dtype=float)[:n]
    power, _ = solve_power(soft, price[:n], t_out[:n], cmin[:n], cmax[:n], "highs", t_now, p_prev, heat_gain_f=gain)
    temps = simulate_temperature_f(t_now, t_out[:n], power, soft.epsilon, soft.gamma_f_per_kw, **soft.drive(gain))
    window = HourlyInputs([hourly.hour_start[min(t + k, len(hourly.hour_start) - 1)] for k in range(n)],
                          price[:n], t_out[:n], cmin[:n], cmax[:n], heat_gain_f=gain)
    reasons = [note for note in explain_discomfort(soft, window, power, temps, price[:n]) if note]
    # explain_discomfort numbers hours from the window start; say which table hour that is.
    shown = "; ".join(reasons[:3]) or "no single hour explains it"
    return (f"{hourly.hour_label(t)}: the comfort zone cannot be kept from {t_now:.2f} °F (comfort_mode is "
            f"'hard'); in the window from this hour: {shown}")


def model_settings(settings: Settings, model: ThermalModel) -> Settings:
    """The LP's settings for ``model``: its ε and γ; β and g enter through the driving temperature
    (:meth:`ThermalModel.driving_f`) passed as the window's outdoor temperature, so β = 1, g = 0 here."""
    return settings.with_values(epsilon=model.epsilon, gamma_f_per_kw=model.gamma_f_per_kw, outdoor_coupling=1.0,
                                heat_gain_f=0.0)


def model_drive_f(model: ThermalModel, t_out_f, heat_gain_f, workbook_heat_gain_f: float):
    """The driving temperature the LP of :func:`model_settings` sees for ``model``, °F: β·Tout + g.

    ``heat_gain_f``: the workbook's g per hour (None: none). ``model`` has one constant g; the
    hourly profile's deviation from the workbook's constant ``workbook_heat_gain_f`` is added to
    it, so the workbook's own model gets exactly its hourly g and an adapted one keeps the shape."""
    drive = model.driving_f(t_out_f)
    if heat_gain_f is not None:
        drive = drive + (np.asarray(heat_gain_f, dtype=float) - workbook_heat_gain_f)
    return drive


def _closed_loop(settings: Settings, options: MpcOptions, data, model: ThermalModel, plant: ThermalModel,
                 adapter: Optional[OnlineAdapter], window_solver, progress, infeasible, hour_label=None):
    """One receding-horizon run: the controller plans with ``model`` (re-estimated by ``adapter``
    when given) on the forecast and its (noisy) view of the room; the room follows ``plant``."""
    da, rt, t_out, cmin, cmax, known, dst_hod, noise, forecast, gain, plant_gain = data
    n, horizon = len(da), int(options.horizon_h)
    # A per-hour g (the workbook's heat_gain_hourly_f) is data of the hour like Tout: the window
    # takes the same hours (past the table: the same hour of the last day) as window_inputs does
    # (model_drive_f for the controller); the plant runs its own g per hour.
    name = options.window_solver_name(settings)
    solver = window_solver or make_window_solver(name, model_settings(settings, model), horizon)
    power = np.zeros(n)
    temp = np.zeros(n)
    objective = np.zeros(n)
    n_forecast = np.zeros(n, dtype=int)
    price_known = np.zeros(n)
    snap_p = np.full((n, horizon), np.nan)
    snap_price = np.full((n, horizon), np.nan)
    snap_fc = np.zeros((n, horizon), dtype=bool)
    updates = []
    t_true, p_prev = float(settings.t_initial_f), settings.p_initial_kw
    for t in range(n):
        w_price, w_tout, w_cmin, w_cmax, n_active, is_fc = window_inputs(
            t, horizon, options.horizon_mode, da, rt, t_out, cmin, cmax, known[t], dst_hod)
        w_tout = forecast.window(t, w_tout, t_out)
        w_gain = None if gain is None else np.asarray(gain, dtype=float)[
            _same_hour_earlier(t + np.arange(horizon), n - 1, dst_hod)]
        w_drive = model_drive_f(model, w_tout, w_gain, settings.heat_gain_f)
        t_seen = t_true + noise[t]  # the controller's view of the room
        try:
            plan, obj = solver.solve(w_price, w_drive, w_cmin, w_cmax, t_seen, p_prev, n_active)
        except InfeasibleError:
            if infeasible is None:
                plan, obj = _soft_plan(settings, model, w_price, w_drive, w_cmin, w_cmax, t_seen, p_prev, n_active)
            else:
                raise infeasible(t, n_active, (w_price, w_tout, w_cmin, w_cmax), t_seen, p_prev, w_gain) from None
        snap_p[t, :n_active] = plan
        snap_price[t, :n_active] = w_price[:n_active]
        snap_fc[t, :n_active] = is_fc[:n_active]
        n_forecast[t] = int(is_fc[:n_active].sum())
        objective[t] = obj
        price_known[t] = w_price[0]
        p_apply = float(plan[0])
        t_next = float(next_temperature_f(t_true, t_out[t], p_apply, plant.epsilon, plant.gamma_f_per_kw,
                                          plant.outdoor_coupling,
                                          plant.heat_gain_f if plant_gain is None else float(plant_gain[t])))
        if adapter is not None:
            update = adapter.observe(t_seen, t_out[t], p_apply, t_next + noise[t + 1],
                                     when=hour_label(t) if hour_label else t)
            if update is not None:
                updates.append(update)
                if update.accepted:
                    model = update.model
                    solver = make_window_solver(name, model_settings(settings, model), horizon)
        t_true = t_next
        power[t], temp[t] = p_apply, t_true
        p_prev = p_apply
        if progress is not None:
            progress(t)
    return {"power": power, "temp": temp, "objective": objective, "n_forecast": n_forecast,
            "price_known": price_known, "snap_p": snap_p, "snap_price": snap_price, "snap_fc": snap_fc,
            "updates": updates, "solver": solver}


def _soft_plan(settings, model, price, drive_f, cmin, cmax, t_now, p_prev, n_active):
    """A comparison loop (adapting, or on the true plant) that meets a hard zone it cannot keep
    plans that hour with the soft zone rather than stopping the whole run. ``drive_f``: the
    window's driving temperature β·Tout + g of ``model``."""
    soft = model_settings(settings, model).with_values(comfort_mode="soft")
    n = n_active
    power, sol = solve_power(soft, price[:n], drive_f[:n], cmin[:n], cmax[:n], "highs", t_now, p_prev)
    return power, float(sol.objective)


def run_mpc(settings: Settings, hourly: HourlyInputs, options: MpcOptions = MpcOptions(),
            progress: Optional[Callable[[int], None]] = None,
            hour_label: Optional[Callable[[int], str]] = None, window_solver=None,
            where: Optional[Callable[[int], str]] = None) -> MpcResult:
    """Run the receding-horizon loop over the hourly table (see module doc).

    ``progress(k)`` is called after each hour; ``window_solver`` overrides the solver made from
    ``options.solver`` (the bench passes its own); ``hour_label(k)`` names hour k in messages and
    ``where(k)`` the place (file or cell) of its real-time price.
    """
    options.validate(settings)
    label = hour_label or hourly.hour_label
    plant = plant_settings(settings, options)
    da, rt, filled = prepare_prices(settings, hourly, options, label, where)
    t_out = np.asarray(hourly.t_out_f, dtype=float)
    gain = hourly.heat_gain_f  # the model's g per hour (None: its constant)
    plant_gain = plant_heat_gain(options, gain)
    cmin = np.asarray(hourly.comfort_min_f, dtype=float)
    cmax = np.asarray(hourly.comfort_max_f, dtype=float)
    n = len(da)
    day, hod = calendar(hourly.hour_start)
    known = known_da_until(day, hod, options.da_publish_hour)
    # With 23/25-hour (DST) days "the same hour yesterday" is not 24 rows back.
    dst_hod = None if np.array_equal(hod, (hod[0] + np.arange(n)) % 24) else hod

    forecast = make_forecast(options.forecast)
    noise = np.zeros(n + 1)
    if options.measurement_noise_f > 0:
        noise = np.random.default_rng(options.noise_seed).normal(0.0, options.measurement_noise_f, n + 1)
    workbook_model = ThermalModel.from_settings(settings)
    plant_model = ThermalModel.from_settings(plant)
    data = (da, rt, t_out, cmin, cmax, known, dst_hod, noise, forecast, gain, plant_gain)

    def infeasible(t, n_active, w, t_now, p_prev, w_gain):
        return InfeasibleError(_why_infeasible(settings, hourly, t, n_active, *w, t_now, p_prev, w_gain))

    main = _closed_loop(settings, options, data, workbook_model, plant_model, None, window_solver, progress,
                        infeasible)
    # The note counts the MPC's own windows (the comparison loops and the day-ahead plan ask the
    # same forecast again: counting theirs made it 3× larger with --adapt).
    fallback_hours = forecast.fallback_hours
    compare, adapt_log = {}, []
    if options.adapt:
        adapter = OnlineAdapter(workbook_model, options.adapt_forgetting, options.adapt_min_hours,
                                options.adapt_window_h)
        # Each check's "when" is the hour's start as a date-time where the table has one (a
        # date-time column in the Adaptation sheets), else the hour's label.
        def when(t):
            start = hourly.hour_start[t]
            return start if isinstance(start, dt.datetime) else label(t)

        run = _closed_loop(settings, options, data, workbook_model, plant_model, adapter, None, None, None,
                           hour_label=when)
        compare["mpc_adapt"] = (run["power"], run["temp"])
        adapt_log = run["updates"]
    if plant_model != workbook_model:
        run = _closed_loop(settings, options, data, plant_model, plant_model, None, None, None, None)
        compare["mpc_true"] = (run["power"], run["temp"])
    power, temp, objective = main["power"], main["temp"], main["objective"]
    n_forecast, price_known = main["n_forecast"], main["price_known"]
    snap_p, snap_price, snap_fc = main["snap_p"], main["snap_price"], main["snap_fc"]
    solver = main["solver"]

    backend = options.rebuild_backend(settings)
    notes = []
    # The day-ahead plan knows what the MPC knows: the same outdoor forecast, issued at midnight.
    p_da, temp_da = day_ahead_plan(settings, plant, da, t_out, cmin, cmax, day, backend, notes, gain, plant_gain,
                                   forecast=forecast)
    try:
        # The applied MPC schedule is one the unit can run: a good start for a part-load MILP.
        p_hind, hind = solve_power(plant, rt, t_out, cmin, cmax, backend, start_power_kw=power,
                                   time_limit_s=options.hindsight_time_limit_s if plant.min_part_load > 0 else None,
                                   heat_gain_f=plant_gain)
    except InfeasibleError:
        raise InfeasibleError("the hindsight optimum cannot keep the comfort zone (comfort_mode is 'hard'), "
                              "although the MPC kept it on the model: the true plant (--plant-epsilon/"
                              "--plant-gamma/--plant-outdoor-coupling/--plant-heat-gain-f) differs from the "
                              "model") from None
    temp_hind = simulate_temperature_f(settings.t_initial_f, t_out, p_hind, plant.epsilon, plant.gamma_f_per_kw,
                                       **plant.drive(plant_gain))
    s = plant
    # The thermostat holds the set point of the room as it really is (the plant).
    p_in, temp_in = thermostat_schedule(s.t_initial_f, t_out, s.t_set_f, s.epsilon, s.gamma_f_per_kw, s.p_min_kw,
                                        s.p_max_kw, s.ramp_kw_per_h, s.p_initial_kw, s.min_part_load,
                                        **s.drive(plant_gain))
    if not hind.proven:
        notes.append(f"hindsight optimum: {hind.solver} stopped after {options.hindsight_time_limit_s:g} s with its best "
                     f"schedule, not proven optimal (--hindsight-time-limit, or --solver highs for part-load seasons)")
    source = getattr(forecast, "source", None)
    if getattr(source, "not_ahead", 0):
        notes.append(f"outdoor forecast file: {source.not_ahead} row(s) (the first at {source.path}:"
                     f"{source.first_not_ahead}) forecast an hour that does not start after the row's issue "
                     f"time, and are never used (a window's own hour is observed)")
    if fallback_hours:
        notes.append(f"outdoor forecast file: {fallback_hours} window hour(s) of the MPC had no issued forecast and "
                     "took persistence (the same hour the day before)")
    if adapt_log:
        accepted = [u for u in adapt_log if u.accepted]
        notes.append(f"adaptation: {len(accepted)} of {len(adapt_log)} check(s) accepted a new model"
                     + (f"; last: {accepted[-1].model.text()}" if accepted else ""))
    if filled.any():
        notes.append(f"{int(filled.sum())} real-time hour(s) were missing and filled "
                     f"({'interpolated' if options.rt_gap_fill == 'interpolate' else 'interpolated or DA'})")
    from . import actuation

    board = settings.board
    board_kwh, board_temp = actuation.board_delivery(
        power_to_level(power, settings.p_max_kw), settings.p_max_kw, settings.t_initial_f, t_out, plant.epsilon,
        plant.gamma_f_per_kw, **plant.drive(plant_gain), **board)
    return MpcResult(
        energy_board_hour=board_kwh, temp_board_f=board_temp, board_actuation=actuation.describe(**board),
        hour_start=list(hourly.hour_start), price_da=da, price_rt=rt, rt_filled=filled, price_known=price_known,
        power_kw=power, temp_f=temp, comfort_min_f=cmin, comfort_max_f=cmax, objective=objective,
        n_forecast=n_forecast, snapshot_power_kw=snap_p, snapshot_price=snap_price, snapshot_forecast=snap_fc,
        power_da_plan_kw=p_da, temp_da_plan_f=temp_da, power_perfect_kw=p_hind, temp_perfect_f=temp_hind,
        power_inelastic_kw=p_in, temp_inelastic_f=temp_in, day=day, settings=settings, options=options,
        solver=getattr(solver, "name", str(solver)), notes=notes, heat_gain_f=gain, compare=compare,
        adapt_log=adapt_log, forecast_name=forecast.name,
    )
