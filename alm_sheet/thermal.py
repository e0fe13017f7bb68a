"""First-order room temperature model and the thermostat (inelastic) baseline.

The model, the paper's Eq. 1 generalized with an outdoor coupling β and a heat gain g::

    T(k+1) = ε·T(k) + (1−ε)·(β·Tout(k) + γ·P(k) + g(k))

with T in °F, P in kW, γ in °F/kW (negative: the AC cools), ε the dimensionless factor of
inertia, β (0..1, dimensionless) the weight of outdoor air and g (°F, per hour or constant) the
heat gain: with P = 0 the room relaxes toward the balance temperature β·Tout + g. β = 1, g = 0 is
the paper's form exactly. Since β and g enter only through the *driving temperature*
``Td(k) = β·Tout(k) + g(k)``, every function below takes Tout and (β, g) and the LP is unchanged
in shape: ``Td`` replaces ``Tout``. All functions are pure and work on numpy arrays, one entry per
hour.
"""

from __future__ import annotations

from typing import Optional

import numpy as np


def driving_temperature_f(t_out_f, outdoor_coupling=1.0, heat_gain_f=0.0):
    """Td(k) = β·Tout(k) + g(k) in °F: the temperature the room relaxes toward with the AC off.

    ``heat_gain_f`` may be a scalar or one value per hour. With the defaults (β = 1, g = 0) this
    returns Tout itself (bit for bit), so the paper's results are reproduced exactly.
    """
    no_gain = heat_gain_f == 0.0 if isinstance(heat_gain_f, (int, float)) else np.all(np.asarray(heat_gain_f) == 0.0)
    if outdoor_coupling == 1.0 and no_gain:
        return np.asarray(t_out_f, dtype=float) if not np.isscalar(t_out_f) else float(t_out_f)
    return outdoor_coupling * np.asarray(t_out_f, dtype=float) + np.asarray(heat_gain_f, dtype=float)


def next_temperature_f(temp_f, t_out_f, power_kw, epsilon, gamma_f_per_kw, outdoor_coupling=1.0, heat_gain_f=0.0):
    """T(k+1) from T(k), Tout(k) and P(k): ε·T + (1−ε)·(β·Tout + γ·P + g). Broadcasts over arrays."""
    drive = driving_temperature_f(t_out_f, outdoor_coupling, heat_gain_f)
    return epsilon * temp_f + (1.0 - epsilon) * (drive + gamma_f_per_kw * power_kw)


def simulate_temperature_f(t_initial_f, t_out_f, power_kw, epsilon, gamma_f_per_kw, outdoor_coupling=1.0,
                           heat_gain_f=0.0):
    """Room temperature at the end of each hour, T(1..N), for a power schedule P(0..N-1).

    Parameters
    ----------
    t_initial_f : float, T(0) in °F
    t_out_f, power_kw : array of N, °F and kW
    epsilon : float, factor of inertia (0, 1)
    gamma_f_per_kw : float, °F/kW
    outdoor_coupling : float, β (0..1)
    heat_gain_f : float or array of N, g in °F

    Returns
    -------
    numpy array of N, °F
    """
    power_kw = np.asarray(power_kw, dtype=float)
    drive = np.broadcast_to(driving_temperature_f(np.asarray(t_out_f, dtype=float), outdoor_coupling, heat_gain_f),
                            power_kw.shape)
    temps = np.empty(len(power_kw))
    temp = float(t_initial_f)
    for k in range(len(power_kw)):
        temp = next_temperature_f(temp, drive[k], power_kw[k], epsilon, gamma_f_per_kw)
        temps[k] = temp
    return temps


def power_to_reach_kw(temp_f, target_f, t_out_f, epsilon, gamma_f_per_kw, outdoor_coupling=1.0, heat_gain_f=0.0):
    """Power P(k) that brings T(k+1) exactly to ``target_f`` (the model solved for P)."""
    drive = driving_temperature_f(t_out_f, outdoor_coupling, heat_gain_f)
    return ((target_f - epsilon * temp_f) / (1.0 - epsilon) - drive) / gamma_f_per_kw


def thermostat_schedule(
    t_initial_f,
    t_out_f,
    t_set_f,
    epsilon,
    gamma_f_per_kw,
    p_min_kw,
    p_max_kw,
    ramp_kw_per_h: Optional[float] = None,
    p_initial_kw: Optional[float] = None,
    min_part_load: float = 0.0,
    outdoor_coupling: float = 1.0,
    heat_gain_f=0.0,
):
    """The inelastic baseline: a thermostat holding ``t_set_f`` (the paper's inelastic load).

    Each hour it runs the power that brings T(k+1) to the set point, limited to what the unit can
    do: clipped to [p_min, p_max], to the ramp window around the previous hour's power when a ramp
    limit is set, and — with unloading steps — either off or at least the part-load floor (it runs
    at the floor when the demand is at least half of it, like a staged thermostat).

    Returns (power_kw, temp_f), arrays of N.
    """
    t_out_f = np.asarray(t_out_f, dtype=float)
    n = len(t_out_f)
    t_out_f = np.broadcast_to(driving_temperature_f(t_out_f, outdoor_coupling, heat_gain_f), (n,))  # Td from here on
    power = np.empty(n)
    temps = np.empty(n)
    floor_kw = max(p_min_kw, min_part_load * p_max_kw) if min_part_load > 0 else None
    temp = float(t_initial_f)
    previous = p_initial_kw
    for k in range(n):
        want = power_to_reach_kw(temp, t_set_f, t_out_f[k], epsilon, gamma_f_per_kw)
        lo, hi = (0.0 if floor_kw is not None else p_min_kw), p_max_kw
        if ramp_kw_per_h is not None and previous is not None:
            lo, hi = max(lo, previous - ramp_kw_per_h), min(hi, previous + ramp_kw_per_h)
        p = min(max(want, lo), hi)
        if floor_kw is not None and 0.0 < p < floor_kw:
            up_ok = floor_kw <= hi
            down_ok = lo <= 0.0
            if up_ok and (p >= floor_kw / 2 or not down_ok):
                p = floor_kw
            elif down_ok:
                p = 0.0
        power[k] = p
        temp = next_temperature_f(temp, t_out_f[k], p, epsilon, gamma_f_per_kw)
        temps[k] = temp
        previous = p
    return power, temps


def discomfort_f_h(temp_f, comfort_min_f, comfort_max_f):
    """Per-hour discomfort in °F·h: how far T(k+1) lies outside the zone, times 1 h."""
    temp_f = np.asarray(temp_f, dtype=float)
    above = np.maximum(temp_f - comfort_max_f, 0.0)
    below = np.maximum(comfort_min_f - temp_f, 0.0)
    return above + below
