"""How good a fitted model is: held-out prediction errors next to the persistence rule, and the
plain-language warnings when the data cannot identify the model (pure numpy).

* One-step error: T̂(k+1) = a·T(k) + b·Tout(k) + c·P(k) + d from the *measured* T(k), against the
  measured T(k+1); the persistence rule predicts T(k+1) = T(k).
* 24-h free-run error: from a measured T(s) the model runs on its own predictions for up to 24
  hours, driven by the measured P and Tout; it restarts from the measured temperature every 24 h
  and after every gap. The persistence rule keeps T(s) for those hours. RMSE over all hours run.
"""

from __future__ import annotations

import math

import numpy as np

from .lsq import ModelFit

HORIZON_H = 24
MIN_HOURS = 24  # fewer usable hours: the log is too short to fit at all
SHORT_HOURS = 7 * 24  # fewer: fitted, with a warning
MIN_ON_OFF_HOURS = 24  # hours with the AC off, and on, needed to tell γ from β and g
OFF_SHARE = 0.05  # an hour is "off" below 5 % of the largest hourly power seen
FLAT_ROOM_F = 0.5  # standard deviation of T below which the room was "held constant"
GAMMA_REL_HALF_WIDTH = 0.5  # 95 % half-width over |γ| above which γ is "not identified"


def one_step_f(fit: ModelFit, temp_f, t_out_f, power_kw):
    """T̂(k+1) for every hour k (NaN where an input is missing), °F."""
    a, b, c, d = fit.theta
    return a * np.asarray(temp_f, float) + b * np.asarray(t_out_f, float) + c * np.asarray(power_kw, float) + d


def free_run_f(fit: ModelFit, temp_f, t_out_f, power_kw, usable, horizon_h=HORIZON_H):
    """(model, persistence): predictions of T(k+1) per hour k running free from a measured
    temperature, restarted every ``horizon_h`` hours and after every hour not ``usable``."""
    a, b, c, d = (float(v) for v in fit.theta)
    n = len(temp_f)
    model = np.full(n, np.nan)
    persist = np.full(n, np.nan)
    current = base = None
    steps = 0
    for k in range(n - 1):
        if not usable[k]:
            current = None
            continue
        if current is None or steps == horizon_h:
            current = base = float(temp_f[k])
            steps = 0
        current = a * current + b * t_out_f[k] + c * power_kw[k] + d
        steps += 1
        model[k + 1] = current
        persist[k + 1] = base
    return model, persist


def rmse(predicted, measured):
    err = np.asarray(predicted, float) - np.asarray(measured, float)
    err = err[np.isfinite(err)]
    return math.sqrt(float(np.mean(err ** 2))) if err.size else math.nan


def identification_warnings(fit: ModelFit, temp_f, power_kw, usable):
    """Plain sentences for each reason the data cannot pin the model down (empty: none)."""
    out = []
    n = int(np.count_nonzero(usable))
    if n < SHORT_HOURS:
        out.append(f"only {n} usable hours to fit: a week or more of log is needed for a reliable model")
    temp = np.asarray(temp_f, float)[usable]
    power = np.asarray(power_kw, float)[usable]
    top = float(np.max(power)) if power.size else 0.0
    off = int(np.count_nonzero(power < OFF_SHARE * top)) if top > 0 else n
    on = n - off
    if off < MIN_ON_OFF_HOURS or on < MIN_ON_OFF_HOURS:
        out.append(f"too few hours with the AC off ({off}) and on ({on}): at least {MIN_ON_OFF_HOURS} of each are "
                   f"needed to tell the AC's effect from the outdoor air and the heat gain")
    spread = float(np.std(temp)) if temp.size else 0.0
    if spread < FLAT_ROOM_F:
        out.append(f"the thermostat held the room nearly constant (standard deviation {spread:.2f} °F): the power "
                   f"only mirrors the heat load, so its effect on the temperature cannot be measured")
    lo, hi = fit.intervals["gamma_f_per_kw"]
    gamma = fit.gamma_f_per_kw
    if "gamma_f_per_kw" in fit.at_bound or gamma == 0.0:
        out.append("γ is not identified: the best fit puts the AC's effect at zero (the bound γ < 0)")
    elif (hi - lo) / 2.0 > GAMMA_REL_HALF_WIDTH * abs(gamma):
        out.append(f"γ is not identified: its 95 % interval {lo:.2f} .. {hi:.2f} °F/kW is wider than ±"
                   f"{GAMMA_REL_HALF_WIDTH:.0%} of the estimate {gamma:.2f} °F/kW")
    for name, text in (("epsilon", "ε"), ("outdoor_coupling", "β")):
        if name in fit.at_bound:
            out.append(f"{text} sits on its bound ({fit.params[name]:.3g}): the data push it outside the model's "
                       f"range")
    return out
