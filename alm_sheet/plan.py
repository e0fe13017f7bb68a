"""Plan one table of hours: the elastic (optimised) schedule, the inelastic baseline, levels,
costs and an explanation of every uncomfortable hour. Pure: no file or solver-specific code."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List

import numpy as np

from .errors import InfeasibleError, SolverError
from .formulation import build_lp
from .levels import power_to_level
from .settings import HourlyInputs, Settings
from .solvers import INFEASIBLE, solve
from .thermal import discomfort_f_h, simulate_temperature_f, thermostat_schedule

TOL = 1e-6


@dataclass
class Plan:
    """Everything the Results sheet shows. Costs in $, energy in kWh, discomfort in °F·h."""

    price_per_mwh: np.ndarray  # the prices planned against, converted to $/MWh
    power_elastic_kw: np.ndarray
    temp_elastic_f: np.ndarray  # T at the end of each hour
    level_elastic: np.ndarray
    power_inelastic_kw: np.ndarray
    temp_inelastic_f: np.ndarray
    cost_elastic_hour: np.ndarray
    cost_inelastic_hour: np.ndarray
    discomfort_elastic_hour: np.ndarray
    discomfort_inelastic_hour: np.ndarray
    comfort_min_f: np.ndarray
    comfort_max_f: np.ndarray
    solver_status: str
    solver: str
    objective: float
    notes: List[str] = field(default_factory=list)  # per hour: '' or why it is uncomfortable

    @property
    def n_hours(self):
        return len(self.power_elastic_kw)

    @property
    def cost_elastic(self):
        return float(self.cost_elastic_hour.sum())

    @property
    def cost_inelastic(self):
        return float(self.cost_inelastic_hour.sum())

    @property
    def energy_elastic_kwh(self):
        return float(self.power_elastic_kw.sum())

    @property
    def energy_inelastic_kwh(self):
        return float(self.power_inelastic_kw.sum())

    @property
    def savings_pct(self):
        """(inelastic − elastic) / |inelastic| · 100; 0 when the baseline costs nothing."""
        base = self.cost_inelastic
        return 0.0 if base == 0 else (base - self.cost_elastic) / abs(base) * 100.0

    @property
    def discomfort_f_h(self):
        return float(self.discomfort_elastic_hour.sum())

    @property
    def discomfort_inelastic_f_h(self):
        return float(self.discomfort_inelastic_hour.sum())

    def comfort_messages(self):
        return [note for note in self.notes if note]


def hourly_cost(price_per_mwh, power_kw):
    """$ per hour: price ($/MWh) · P (kW) · 1 h / 1000."""
    return np.asarray(price_per_mwh, dtype=float) * np.asarray(power_kw, dtype=float) / 1000.0


def solve_power(settings: Settings, price_per_mwh, t_out_f, comfort_min_f, comfort_max_f, solver="cbc",
                t_initial_f=None, p_initial_kw=None, start_power_kw=None, time_limit_s=None, heat_gain_f=None):
    """Optimal power schedule (kW) for the window; returns (power_kw, Solution).

    ``start_power_kw``: a schedule the unit can run (e.g. the thermostat's), used as the MILP's
    starting incumbent. ``heat_gain_f``: g per hour (°F; None: ``settings.heat_gain_f``). Raises
    InfeasibleError in hard mode when the zone cannot be kept, SolverError otherwise.
    """
    lp = build_lp(settings, price_per_mwh, t_out_f, comfort_min_f, comfort_max_f, t_initial_f, p_initial_kw,
                  heat_gain_f)
    start = None
    if lp.is_mip and start_power_kw is not None:
        start = {lp.cols.power.start + k: p for k, p in enumerate(start_power_kw)}
        start.update({lp.cols.on.start + k: 1.0 if p > 0 else 0.0 for k, p in enumerate(start_power_kw)})
    solution = solve(lp, solver, time_limit_s=time_limit_s, start=start)
    if solution.status == INFEASIBLE:
        raise InfeasibleError("infeasible")
    if not solution.is_optimal:
        raise SolverError(f"solver {solver} ended with status {solution.status}")
    lo = 0.0 if settings.min_part_load > 0 else settings.p_min_kw
    power = np.clip(solution.x[lp.cols.power], lo, settings.p_max_kw)
    power[np.abs(power) < 1e-9] = 0.0
    return power, solution


def drive_text(settings: Settings, t_out_f: float, heat_gain_f: float) -> str:
    """How the explanations name what the room relaxes toward in one hour: 'Tout 104 °F' in the
    paper's model, else 'the balance temperature 74.2 °F (0.06·Tout 104 °F + 68 °F)' (β·Tout + g)."""
    if settings.outdoor_coupling == 1.0 and heat_gain_f == 0.0:
        return f"Tout {t_out_f:g} °F"
    td = settings.outdoor_coupling * t_out_f + heat_gain_f
    sign = "+" if heat_gain_f >= 0 else "−"
    return (f"the balance temperature {td:.1f} °F ({settings.outdoor_coupling:g}·Tout {t_out_f:g} °F {sign} "
            f"{abs(heat_gain_f):g} °F)")


def explain_discomfort(settings: Settings, hourly: HourlyInputs, power_kw, temp_f, price_per_mwh):
    """One sentence per hour saying why T(k+1) is outside the zone ('' when it is inside).

    The room relaxes toward the driving temperature β·Tout + g, so the sentences name Tout in the
    paper's model (β = 1, g = 0) and that balance temperature otherwise (:func:`drive_text`)."""
    notes = []
    gain = np.broadcast_to(np.asarray(settings.heat_gain_f if hourly.heat_gain_f is None else hourly.heat_gain_f,
                                      dtype=float), (len(power_kw),))
    p_prev = settings.p_initial_kw
    floor = settings.part_load_floor_kw if settings.min_part_load > 0 else None
    lower = 0.0 if floor is not None else settings.p_min_kw
    ramp = settings.ramp_kw_per_h
    for k in range(len(power_kw)):
        p, t = power_kw[k], temp_f[k]
        lo, hi = hourly.comfort_min_f[k], hourly.comfort_max_f[k]
        t_out = hourly.t_out_f[k]
        drive = drive_text(settings, float(t_out), float(gain[k]))
        label = hourly.hour_label(k)
        note = ""
        if t > hi + TOL:
            if p >= settings.p_max_kw - TOL:
                note = (f"{label}: {drive} needs more than Pmax {settings.p_max_kw:g} kW "
                        f"to stay below {hi:g} °F")
            elif ramp is not None and p_prev is not None and p >= p_prev + ramp - TOL:
                note = (f"{label}: the ramp limit ({ramp:g} kW/h) keeps the unit from cooling fast enough "
                        f"to stay below {hi:g} °F")
            else:
                note = (f"{label}: {t - hi:.2f} °F above {hi:g} °F because cooling at {price_per_mwh[k]:g} $/MWh "
                        f"costs more than the discomfort penalty ({settings.discomfort_penalty_per_f_h:g} $/°F·h)")
        elif t < lo - TOL:
            if p <= lower + TOL:
                if lower == 0.0 and drive.startswith("Tout"):
                    note = f"{label}: too cold outside ({drive}), an AC cannot heat to stay above {lo:g} °F"
                elif lower == 0.0:
                    note = f"{label}: too cold with the AC off ({drive}), an AC cannot heat to stay above {lo:g} °F"
                else:
                    note = (f"{label}: even the minimum power Pmin {lower:g} kW cools below {lo:g} °F "
                            f"({drive})")
            elif floor is not None and abs(p - floor) <= TOL:
                note = (f"{label}: the minimum part load ({floor:g} kW) cools below {lo:g} °F, and switching off "
                        f"would cost more comfort later")
            elif ramp is not None and p_prev is not None and p <= p_prev - ramp + TOL:
                note = (f"{label}: the ramp limit ({ramp:g} kW/h) keeps the unit from slowing down fast enough "
                        f"to stay above {lo:g} °F")
            else:
                note = (f"{label}: {lo - t:.2f} °F below {lo:g} °F because running at {price_per_mwh[k]:g} $/MWh "
                        f"pays more than the discomfort penalty ({settings.discomfort_penalty_per_f_h:g} $/°F·h)")
        notes.append(note)
        p_prev = p
    return notes


def _clean(discomfort):
    """Solver tolerances leave ~1e-8 °F above a bound; that is not discomfort anyone reports."""
    return np.where(discomfort < TOL, 0.0, discomfort)


def make_plan(settings: Settings, hourly: HourlyInputs, solver: str = "cbc") -> Plan:
    """Solve the elastic schedule and evaluate the thermostat baseline on the day-ahead prices."""
    s = settings
    gain = hourly.heat_gain_f  # None: the constant s.heat_gain_f
    price = np.asarray(hourly.price_da, dtype=float) * s.price_factor
    base_power, base_temp = thermostat_schedule(
        s.t_initial_f, hourly.t_out_f, s.t_set_f, s.epsilon, s.gamma_f_per_kw, s.p_min_kw, s.p_max_kw,
        s.ramp_kw_per_h, s.p_initial_kw, s.min_part_load, **s.drive(gain),
    )
    try:
        power, solution = solve_power(s, price, hourly.t_out_f, hourly.comfort_min_f, hourly.comfort_max_f, solver,
                                      start_power_kw=base_power, heat_gain_f=gain)
    except InfeasibleError:
        # Hard zone cannot be kept: find out where and why with the soft model, then report that.
        soft = s.with_values(comfort_mode="soft")
        power, _ = solve_power(soft, price, hourly.t_out_f, hourly.comfort_min_f, hourly.comfort_max_f, solver,
                               heat_gain_f=gain)
        temps = simulate_temperature_f(s.t_initial_f, hourly.t_out_f, power, s.epsilon, s.gamma_f_per_kw,
                                       **s.drive(gain))
        reasons = [n for n in explain_discomfort(soft, hourly, power, temps, price) if n]
        shown = "; ".join(reasons[:4]) + (f"; and {len(reasons) - 4} more hours" if len(reasons) > 4 else "")
        raise InfeasibleError(f"the comfort zone cannot be kept (comfort_mode is 'hard'): {shown}") from None

    temp = simulate_temperature_f(s.t_initial_f, hourly.t_out_f, power, s.epsilon, s.gamma_f_per_kw, **s.drive(gain))
    notes = explain_discomfort(s, hourly, power, temp, price)
    return Plan(
        price_per_mwh=price,
        power_elastic_kw=power,
        temp_elastic_f=temp,
        level_elastic=power_to_level(power, s.p_max_kw),
        power_inelastic_kw=base_power,
        temp_inelastic_f=base_temp,
        cost_elastic_hour=hourly_cost(price, power),
        cost_inelastic_hour=hourly_cost(price, base_power),
        discomfort_elastic_hour=_clean(discomfort_f_h(temp, hourly.comfort_min_f, hourly.comfort_max_f)),
        discomfort_inelastic_hour=_clean(discomfort_f_h(base_temp, hourly.comfort_min_f, hourly.comfort_max_f)),
        comfort_min_f=np.asarray(hourly.comfort_min_f, dtype=float),
        comfort_max_f=np.asarray(hourly.comfort_max_f, dtype=float),
        solver_status=solution.status,
        solver=solution.solver,
        objective=float(solution.objective),
        notes=notes,
    )
