"""Settings of the AC unit, the room model and the comfort zone, and the hourly inputs.

Pure data + validation, no I/O. The workbook edge maps each field to a defined name of the
same name, so a validation error can name the sheet and cell the user has to fix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Callable, Optional, Sequence

import numpy as np

from .errors import InputError

MAX_HOURS = 8784  # a leap year of hourly rows
MAX_ABS_PRICE = 1e6  # in the workbook's price unit; ERCOT's cap is 5,000 $/MWh
TEMP_RANGE_F = (-100.0, 200.0)
HEAT_GAIN_RANGE_F = (-200.0, 200.0)  # a balance offset of tens of °F is normal; hundreds is a typo

# Accepted spellings of the two price units; the value is the factor to $/MWh.
PRICE_UNITS = {
    "$/mwh": 1.0,
    "usd/mwh": 1.0,
    "¢/kwh": 10.0,
    "c/kwh": 10.0,
    "cents/kwh": 10.0,
}
COMFORT_MODES = ("soft", "hard")
BOARD_OUTPUTS = ("relay", "pwm")  # the board's output modes (alm_sheet.actuation)
MIN_ON_OFF_RANGE_MIN = (1, 15)  # the board's minimum on/off times (firmware: SET_ACTUATION)
# Fields left out of the inputs digest and a run log's settings while at their defaults, so a
# workbook or a log made before they existed keeps its digest and resumes without a "settings
# changed" event: the generalized model's β and g, and the board's actuation.
DEFAULTED_FIELDS = ("outdoor_coupling", "heat_gain_f", "board_output", "min_on_min", "min_off_min")


def price_factor_to_per_mwh(price_unit: str) -> float:
    """Factor that turns a price in ``price_unit`` into $/MWh (1 ¢/kWh = 10 $/MWh)."""
    # Only ASCII spaces are ignored: the workbook's formula (contract.summary_formulas) does the same.
    key = str(price_unit).lower().replace(" ", "")
    try:
        return PRICE_UNITS[key]
    except KeyError:
        raise InputError(
            f"price unit {price_unit!r} is not one of '$/MWh', '¢/kWh'", where="price_unit"
        ) from None


@dataclass(frozen=True)
class Settings:
    """Scalar settings (units in the names). Defaults follow the paper's Table I."""

    epsilon: float = 0.8  # factor of inertia, dimensionless, 0 < ε < 1
    gamma_f_per_kw: float = -1.5  # °F per kW, negative for cooling
    outdoor_coupling: float = 1.0  # β, dimensionless, 0..1: weight of outdoor air (1: the paper)
    heat_gain_f: float = 0.0  # g, °F: heat gain; the room relaxes toward β·Tout + g (0: the paper)
    p_min_kw: float = 0.0
    p_max_kw: float = 20.0  # the paper's 80,000 Btu/h unit
    ramp_kw_per_h: Optional[float] = None  # None: no ramp limit
    min_part_load: float = 0.0  # 0: continuous; 0.5: P ∈ {0} ∪ [0.5·Pmax, Pmax]
    p_initial_kw: Optional[float] = None  # power running before hour 0 (for the ramp limit)
    t_initial_f: float = 72.0
    t_set_f: float = 72.0  # thermostat set point of the inelastic baseline
    comfort_min_f: float = 70.0
    comfort_max_f: float = 75.0
    discomfort_penalty_per_f_h: float = 1000.0  # $ per °F·h outside the zone (soft mode)
    comfort_mode: str = "soft"  # "soft" (penalised) or "hard" (infeasible day is an error)
    price_unit: str = "$/MWh"
    # The board's actuation (alm_sheet.actuation): "relay" (single-stage AC: level n = n·3 min of
    # compressor, each run and pause at least min_on_min / min_off_min) or "pwm" (0-10 V input of
    # a variable-speed unit: level n = n/20 of Pmax all hour, no minimum times).
    board_output: str = "relay"
    min_on_min: float = 3.0  # minutes, whole, 1..15
    min_off_min: float = 5.0  # minutes, whole, 1..15

    @property
    def board(self) -> dict:
        """The actuation keywords of :func:`alm_sheet.actuation.board_delivery` for this board."""
        from .actuation import board_settings

        return board_settings(self.board_output, self.min_on_min, self.min_off_min)

    @property
    def hard_comfort(self) -> bool:
        return self.comfort_mode == "hard"

    @property
    def price_factor(self) -> float:
        return price_factor_to_per_mwh(self.price_unit)

    @property
    def part_load_floor_kw(self) -> float:
        """Lowest running power when the unit has unloading steps (min_part_load > 0)."""
        return max(self.p_min_kw, self.min_part_load * self.p_max_kw)

    @property
    def is_paper_model(self) -> bool:
        """β = 1 and g = 0: the paper's T(k+1) = ε·T(k) + (1−ε)·(Tout(k) + γ·P(k))."""
        return self.outdoor_coupling == 1.0 and self.heat_gain_f == 0.0

    def model_text(self, per_hour_gain: bool = False) -> str:
        """The room model in one line, e.g. 'ε 0.8, γ −1.5 °F/kW, β 1, g 0 °F'."""
        gain = "g per hour (heat_gain_hourly_f)" if per_hour_gain else f"g {self.heat_gain_f:g} °F"
        return (f"ε {self.epsilon:g}, γ {self.gamma_f_per_kw:g} °F/kW, β {self.outdoor_coupling:g}, "
                f"{gain}").replace("-", "−")

    def drive(self, heat_gain_f=None) -> dict:
        """The β/g keywords of the :mod:`alm_sheet.thermal` functions for this model.

        ``heat_gain_f``: g per hour (°F, an array) where the hourly table has one; None uses
        the constant ``self.heat_gain_f``.
        """
        return {"outdoor_coupling": self.outdoor_coupling,
                "heat_gain_f": self.heat_gain_f if heat_gain_f is None else heat_gain_f}

    def with_values(self, **changes) -> "Settings":
        return replace(self, **changes)

    def validate(self, where: Callable[[str], str] = lambda name: name) -> "Settings":
        """Check every field; raise :class:`InputError` naming ``where(field)``."""
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("comfort_mode", "price_unit", "board_output"):
                continue
            if value is None and f.name in ("ramp_kw_per_h", "p_initial_kw"):
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InputError(f"{f.name} must be a number, got {value!r}", where(f.name))
            if not math.isfinite(value):
                raise InputError(f"{f.name} must be a finite number, got {value!r}", where(f.name))
        if not 0.0 < self.epsilon < 1.0:
            raise InputError(f"epsilon must be between 0 and 1 (exclusive), got {self.epsilon}", where("epsilon"))
        if self.gamma_f_per_kw >= 0:
            raise InputError(
                f"gamma_f_per_kw must be negative for an air conditioner (cooling), got {self.gamma_f_per_kw}",
                where("gamma_f_per_kw"),
            )
        if not 0.0 <= self.outdoor_coupling <= 1.0:
            raise InputError(f"outdoor_coupling must be between 0 and 1, got {self.outdoor_coupling}",
                             where("outdoor_coupling"))
        if not HEAT_GAIN_RANGE_F[0] <= self.heat_gain_f <= HEAT_GAIN_RANGE_F[1]:
            raise InputError(f"heat_gain_f must be between -200 and 200 °F, got {self.heat_gain_f}",
                             where("heat_gain_f"))
        if self.p_min_kw < 0:
            raise InputError(f"p_min_kw must be >= 0, got {self.p_min_kw}", where("p_min_kw"))
        if self.p_max_kw <= 0:
            raise InputError(f"p_max_kw must be > 0, got {self.p_max_kw}", where("p_max_kw"))
        if self.p_min_kw > self.p_max_kw:
            raise InputError(
                f"p_min_kw ({self.p_min_kw}) is greater than p_max_kw ({self.p_max_kw})", where("p_min_kw")
            )
        if self.ramp_kw_per_h is not None and self.ramp_kw_per_h <= 0:
            raise InputError(
                f"ramp_kw_per_h must be > 0 (leave it empty for no limit), got {self.ramp_kw_per_h}",
                where("ramp_kw_per_h"),
            )
        if not 0.0 <= self.min_part_load <= 1.0:
            raise InputError(
                f"min_part_load must be between 0 and 1, got {self.min_part_load}", where("min_part_load")
            )
        if self.p_initial_kw is not None and not 0 <= self.p_initial_kw <= self.p_max_kw:
            raise InputError(
                f"p_initial_kw must be between 0 and p_max_kw ({self.p_max_kw}), got {self.p_initial_kw}",
                where("p_initial_kw"),
            )
        if self.ramp_kw_per_h is not None and self.p_initial_kw is not None:
            lo, hi = self.p_initial_kw - self.ramp_kw_per_h, self.p_initial_kw + self.ramp_kw_per_h
            if self.min_part_load > 0:
                reachable = lo <= 0.0 or hi >= self.part_load_floor_kw
                allowed = f"0 or {self.part_load_floor_kw:g}..{self.p_max_kw:g} kW"
            else:
                reachable = hi >= self.p_min_kw
                allowed = f"{self.p_min_kw:g}..{self.p_max_kw:g} kW"
            if not reachable:
                raise InputError(
                    f"from p_initial_kw {self.p_initial_kw:g} kW the ramp limit ({self.ramp_kw_per_h:g} kW/h) "
                    f"cannot reach an allowed power ({allowed}) in the first hour", where("p_initial_kw"))
        if self.comfort_min_f > self.comfort_max_f:
            raise InputError(
                f"comfort_min_f ({self.comfort_min_f}) is greater than comfort_max_f ({self.comfort_max_f})",
                where("comfort_min_f"),
            )
        if self.discomfort_penalty_per_f_h < 0:
            raise InputError(
                f"discomfort_penalty_per_f_h must be >= 0, got {self.discomfort_penalty_per_f_h}",
                where("discomfort_penalty_per_f_h"),
            )
        if self.comfort_mode not in COMFORT_MODES:
            raise InputError(
                f"comfort_mode must be 'soft' or 'hard', got {self.comfort_mode!r}", where("comfort_mode")
            )
        if self.board_output not in BOARD_OUTPUTS:
            raise InputError(f"board_output must be 'relay' or 'pwm', got {self.board_output!r}", where("board_output"))
        lo, hi = MIN_ON_OFF_RANGE_MIN
        for name in ("min_on_min", "min_off_min"):
            value = getattr(self, name)
            if not (lo <= value <= hi and float(value).is_integer()):
                raise InputError(f"{name} must be a whole number of minutes {lo}..{hi} (the board's range), "
                                 f"got {value:g}", where(name))
        try:
            price_factor_to_per_mwh(self.price_unit)
        except InputError as exc:
            raise InputError(exc.message, where("price_unit")) from None
        return self


@dataclass(frozen=True)
class HourlyInputs:
    """The hourly table: one entry per hour k = 0..N-1.

    ``price_da`` and ``price_rt`` are in the workbook's price unit (see Settings.price_unit);
    ``comfort_*_f`` are already expanded to one value per hour.
    """

    hour_start: Sequence  # datetimes (naive local) or hour numbers
    price_da: np.ndarray
    t_out_f: np.ndarray
    comfort_min_f: np.ndarray
    comfort_max_f: np.ndarray
    price_rt: Optional[np.ndarray] = None
    labels: Sequence[str] = field(default=())  # where each hour lives, e.g. "Hourly!A4"
    # g per hour (°F), already expanded (empty cells hold the constant); None: the constant
    # Settings.heat_gain_f applies to every hour.
    heat_gain_f: Optional[np.ndarray] = None

    @property
    def n_hours(self) -> int:
        return len(self.price_da)

    def hour_label(self, k: int) -> str:
        """Human name of hour k, e.g. 'hour 15 (2023-08-15 15:00)'."""
        start = self.hour_start[k] if k < len(self.hour_start) else None
        if hasattr(start, "strftime"):
            return f"hour {k} ({start:%Y-%m-%d %H:%M})"
        return f"hour {k}"


def expand_comfort(settings: Settings, n_hours: int, comfort_min=None, comfort_max=None):
    """Per-hour comfort bounds: the per-hour values where given (None/NaN = use the constant)."""
    lo = np.full(n_hours, float(settings.comfort_min_f))
    hi = np.full(n_hours, float(settings.comfort_max_f))
    for target, values in ((lo, comfort_min), (hi, comfort_max)):
        if values is None:
            continue
        arr = np.asarray(values, dtype=float)
        mask = ~np.isnan(arr)
        target[mask] = arr[mask]
    return lo, hi


def expand_heat_gain(settings: Settings, n_hours: int, heat_gain_hourly_f=None):
    """Per-hour heat gain g (°F): the per-hour values where given (None/NaN = the constant), or
    None when no hour has its own value (then ``settings.heat_gain_f`` applies throughout)."""
    if heat_gain_hourly_f is None:
        return None
    arr = np.asarray(heat_gain_hourly_f, dtype=float)
    if np.isnan(arr).all():
        return None
    return np.where(np.isnan(arr), float(settings.heat_gain_f), arr)



def validate_hourly(hourly: HourlyInputs, where: Callable[[str, int], str] = lambda name, k: f"{name}[{k}]"):
    """Check the hourly arrays; ``where(name, k)`` names the cell of hour k."""
    n = hourly.n_hours
    if n == 0:
        raise InputError("the hourly table is empty (no hours with a price)", where("price_da_per_mwh", 0))
    if n > MAX_HOURS:
        raise InputError(f"{n} hourly rows is over the limit of {MAX_HOURS}", where("price_da_per_mwh", MAX_HOURS))
    named = [("price_da_per_mwh", hourly.price_da), ("t_out_f", hourly.t_out_f)]
    if hourly.price_rt is not None:
        named.append(("price_rt_per_mwh", hourly.price_rt))
    for name, arr in named:
        if len(arr) != n:
            raise InputError(f"{name} has {len(arr)} values for {n} hours", where(name, min(len(arr), n)))
        values = np.asarray(arr, dtype=float)
        # price_rt is optional per hour: NaN marks a missing real-time hour (HourlyInputs doc).
        bad = np.flatnonzero(np.isinf(values) if name == "price_rt_per_mwh" else ~np.isfinite(values))
        if bad.size:
            raise InputError(f"{name} is not a finite number in hour {bad[0]}", where(name, int(bad[0])))
    # Plausible ranges: a typo such as 1e300 would otherwise reach the solver and come back as an
    # "infeasible" that names no cell.
    checks = [("price_da_per_mwh", hourly.price_da, MAX_ABS_PRICE, "|price| ≤ 1,000,000"),
              ("t_out_f", hourly.t_out_f, None, f"{TEMP_RANGE_F[0]:g} to {TEMP_RANGE_F[1]:g} °F"),
              ("comfort_min_f", hourly.comfort_min_f, None, f"{TEMP_RANGE_F[0]:g} to {TEMP_RANGE_F[1]:g} °F"),
              ("comfort_max_f", hourly.comfort_max_f, None, f"{TEMP_RANGE_F[0]:g} to {TEMP_RANGE_F[1]:g} °F")]
    if hourly.price_rt is not None:
        checks.append(("price_rt_per_mwh", hourly.price_rt, MAX_ABS_PRICE, "|price| ≤ 1,000,000"))
    for name, arr, max_abs, text in checks:
        arr = np.asarray(arr, dtype=float)
        if max_abs is not None:
            out = np.flatnonzero(np.abs(np.nan_to_num(arr)) > max_abs)
        else:
            out = np.flatnonzero((arr < TEMP_RANGE_F[0]) | (arr > TEMP_RANGE_F[1]))
        if out.size:
            k = int(out[0])
            raise InputError(f"{name} {arr[k]:g} in hour {k} is outside the plausible range ({text})", where(name, k))
    if hourly.heat_gain_f is not None:
        gain = np.asarray(hourly.heat_gain_f, dtype=float)
        if len(gain) != n:
            raise InputError(f"heat_gain_hourly_f has {len(gain)} values for {n} hours",
                             where("heat_gain_hourly_f", min(len(gain), n)))
        out = np.flatnonzero(~np.isfinite(gain) | (gain < HEAT_GAIN_RANGE_F[0]) | (gain > HEAT_GAIN_RANGE_F[1]))
        if out.size:
            k = int(out[0])
            raise InputError(f"heat_gain_hourly_f {gain[k]:g} in hour {k} is outside -200..200 °F (a balance offset "
                             f"of tens of °F is normal)", where("heat_gain_hourly_f", k))
    bad = np.flatnonzero(hourly.comfort_min_f > hourly.comfort_max_f)
    if bad.size:
        k = int(bad[0])
        raise InputError(
            f"comfort_min_f ({hourly.comfort_min_f[k]}) is greater than comfort_max_f "
            f"({hourly.comfort_max_f[k]}) in hour {k}",
            where("comfort_min_f", k),
        )
    return hourly
