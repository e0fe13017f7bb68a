"""The window of one step: prices (RT just cleared, DA, the same-hour forecast or the last
forecast), outdoor temperatures, and its LP solve."""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..errors import InfeasibleError
from ..plan import solve_power
from .clock import HOUR, UTC
from .config import RunConfig
from .inputs import Outdoor


@dataclass
class Window:
    hours: list
    price: np.ndarray
    forecast: np.ndarray  # bool per hour
    t_out: np.ndarray
    price_source: str  # of hour 0
    price_da_now: Optional[float]


def build_window(hour, horizon_h, da: dict, rt: dict, outdoor: Outdoor, previous: Optional[dict]):
    """The window's prices ($/MWh), forecast flags and outdoor temperatures, or None for the
    prices when some hour has no price at all (nothing fetched, no earlier window)."""
    hours = [hour + k * HOUR for k in range(horizon_h)]
    prev = {}
    if previous and previous.get("window_prices"):
        start = dt.datetime.fromisoformat(previous["plan_made_utc"]).astimezone(UTC)
        prev = {start + j * HOUR: p for j, p in enumerate(previous["window_prices"]) if p is not None}
    known_da = sorted(da)
    last_da = known_da[-1] if known_da else None
    price = np.full(horizon_h, np.nan)
    forecast = np.zeros(horizon_h, dtype=bool)
    source = ""
    by_local = None  # {(local date, local hour): UTC hour} of the DA hours, built when needed
    for k, h in enumerate(hours):
        if k == 0 and (h - HOUR) in rt:
            price[k], source = rt[h - HOUR], "RT just cleared"
            continue
        if h in da:
            price[k] = da[h]
            source = source or "DA"
            continue
        # Same local clock hour of the last day whose DA is known (as in alm_sheet.mpc); by the
        # local calendar, not 24 h steps, which miss by an hour across a DST change.
        if last_da is not None and h > last_da:
            if by_local is None:
                by_local = {}
                for j in known_da:
                    local = j.astimezone(outdoor.tz)
                    by_local.setdefault((local.date(), local.hour), j)
            local = h.astimezone(outdoor.tz)
            m = (local.date() - last_da.astimezone(outdoor.tz).date()).days
            # The last day may lack this hour (not published that far, or 02:00 of a spring-forward
            # day): then the day before.
            j = next((by_local[key] for key in ((local.date() - dt.timedelta(days=d), local.hour) for d in (m, m + 1))
                      if key in by_local), None)
            if j is not None:
                price[k], forecast[k] = da[j], True
                source = source or "forecast (DA of the same hour, last day known)"
                continue
        if h in prev:
            price[k], forecast[k] = prev[h], True
            source = source or "last forecast"
    t_out = np.array([outdoor.at(h) for h in hours])
    ok = bool(np.isfinite(price).all())
    return Window(hours, price if ok else None, forecast, t_out, source, da.get(hour))


def solve_window(cfg: RunConfig, window: Window, temp0, p_prev, events, model=None):
    """(power_kw, objective) of the window, or None when solving failed (reported in events).
    ``model`` (an adapted ThermalModel) replaces the settings' ε and γ; its β and g enter as the
    driving temperature β·Tout + g in place of Tout."""
    s = cfg.settings
    t_out = window.t_out
    gain = cfg.heat_gain_f(window.hours)  # the settings workbook's g by hour of day (None: constant)
    if model is not None:
        from ..mpc import model_drive_f, model_settings

        s, t_out, gain = model_settings(s, model), model_drive_f(model, window.t_out, gain, s.heat_gain_f), None
    cmin = np.full(len(window.hours), s.comfort_min_f)
    cmax = np.full(len(window.hours), s.comfort_max_f)
    try:
        power, sol = solve_power(s, window.price, t_out, cmin, cmax, cfg.backend, temp0, p_prev, heat_gain_f=gain)
        return power, float(sol.objective)
    except InfeasibleError:
        events.append(("solver", f"the comfort zone cannot be kept from {temp0:.2f} °F (comfort_mode 'hard'); "
                                 "planned with the soft zone instead"))
        try:
            power, sol = solve_power(s.with_values(comfort_mode="soft"), window.price, t_out, cmin, cmax,
                                     cfg.backend, temp0, p_prev, heat_gain_f=gain)
            return power, float(sol.objective)
        except Exception as exc:  # noqa: BLE001 - any solver failure keeps the previous plan
            events.append(("solver", f"solver failed: {exc}; keeping the previous plan"))
    except Exception as exc:  # noqa: BLE001 - the service must keep running whatever the solver does
        events.append(("solver", f"solver failed ({type(exc).__name__}: {exc}); keeping the previous plan"))
    return None
