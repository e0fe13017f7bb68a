"""Plan one table of hours: the elastic (optimised) schedule, the inelastic baseline, levels,
costs and an explanation of every uncomfortable hour. Pure: no file or solver-specific code."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Optional

import numpy as np

from . import actuation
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
    # What the board runs for level_elastic (min on/off included): kWh per hour, °F at the end
    # of each hour, °F·h; None for a plan read back from a workbook without them.
    energy_board_hour: Optional[np.ndarray] = None
    temp_board_f: Optional[np.ndarray] = None
    discomfort_board_hour: Optional[np.ndarray] = None
    board_actuation: str = ""  # e.g. "relay, min on 3 min, min off 5 min"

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

    @property
    def cost_board_hour(self):
        return hourly_cost(self.price_per_mwh, self.energy_board_hour)  # kWh in 1 h = kW

    @property
    def energy_board_kwh(self):
        return float(self.energy_board_hour.sum())

    @property
    def cost_board(self):
        return float(self.cost_board_hour.sum())

    @property
    def discomfort_board_f_h(self):
        return float(self.discomfort_board_hour.sum())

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
    return [text for _kind, text in _explanations(settings, hourly, power_kw, temp_f, price_per_mwh)]


def _explanations(settings: Settings, hourly: HourlyInputs, power_kw, temp_f, price_per_mwh):
    """(cause, sentence) per hour; cause is '' inside the zone.

    The unit can hold the zone's edge in hour k when its steady temperature Td(k) + γ·P does
    (Td = β·Tout + g, the driving temperature): above the zone with Pmax running, the cause is then
    the temperature the hour starts from (a warm start, or a room still cooling down), not Tout.
    """
    from .thermal import driving_temperature_f

    s = settings
    notes = []
    p_prev = s.p_initial_kw
    floor = s.part_load_floor_kw if s.min_part_load > 0 else None
    lower = 0.0 if floor is not None else s.p_min_kw
    ramp = s.ramp_kw_per_h
    n = len(power_kw)
    gain = np.broadcast_to(np.asarray(s.heat_gain_f if hourly.heat_gain_f is None else hourly.heat_gain_f,
                                      dtype=float), (n,))
    # Td = β·Tout + g per hour (°F); the sentences name it as drive_text does (Tout in the paper's model).
    td = np.broadcast_to(driving_temperature_f(np.asarray(hourly.t_out_f, dtype=float), s.outdoor_coupling, gain),
                         (n,))
    his = np.asarray(hourly.comfort_max_f, dtype=float)
    above = np.asarray(temp_f) > his + TOL
    for k in range(n):
        p, t = power_kw[k], temp_f[k]
        t_start = s.t_initial_f if k == 0 else temp_f[k - 1]
        lo, hi = hourly.comfort_min_f[k], hourly.comfort_max_f[k]
        t_out = hourly.t_out_f[k]
        drive = drive_text(settings, float(t_out), float(gain[k]))
        label = hourly.hour_label(k)
        kind, note = "", ""
        if t > hi + TOL:
            if p >= s.p_max_kw - TOL:
                if td[k] + s.gamma_f_per_kw * s.p_max_kw <= hi + TOL and t_start > hi + TOL:
                    if all(temp_f[j] > hourly.comfort_max_f[j] + TOL for j in range(k)):
                        kind = "warm start"
                        note = (f"{label}: the room starts at {s.t_initial_f:g} °F (t_initial_f), above {hi:g} °F, "
                                f"and Pmax {s.p_max_kw:g} kW cannot bring it down sooner")
                    else:
                        kind = "still warm"
                        note = (f"{label}: still cooling down at Pmax {s.p_max_kw:g} kW from the hours before "
                                f"({t_start:.2f} °F at the start of the hour)")
                else:
                    kind = "pmax"
                    note = (f"{label}: {drive} needs more than Pmax {s.p_max_kw:g} kW "
                            f"to stay below {hi:g} °F")
            elif ramp is not None and p_prev is not None and p >= p_prev + ramp - TOL:
                kind = "ramp up"
                note = (f"{label}: the ramp limit ({ramp:g} kW/h) keeps the unit from cooling fast enough "
                        f"to stay below {hi:g} °F")
            else:
                kind = "price high"
                note = (f"{label}: {t - hi:.2f} °F above {hi:g} °F because cooling at {price_per_mwh[k]:g} $/MWh "
                        f"costs more than the discomfort penalty ({s.discomfort_penalty_per_f_h:g} $/°F·h)")
        elif t < lo - TOL:
            later = np.flatnonzero(above[k + 1:]) + k + 1
            if p <= lower + TOL:
                if td[k] + s.gamma_f_per_kw * lower >= lo - TOL and t_start < lo - TOL:
                    if all(temp_f[j] < hourly.comfort_min_f[j] - TOL for j in range(k)):
                        kind = "cold start"
                        note = (f"{label}: the room starts at {s.t_initial_f:g} °F (t_initial_f), below {lo:g} °F, "
                                f"and warms up only at the pace of the room's inertia")
                    else:
                        kind = "still cold"
                        note = (f"{label}: still warming up from the hours before ({t_start:.2f} °F at the start "
                                f"of the hour; an AC cannot heat)")
                elif lower == 0.0:
                    kind = "cold outside"
                    outside = "too cold outside" if drive.startswith("Tout") else "too cold with the AC off"
                    note = f"{label}: {outside} ({drive}), an AC cannot heat to stay above {lo:g} °F"
                else:
                    kind = "pmin"
                    note = (f"{label}: even the minimum power Pmin {lower:g} kW cools below {lo:g} °F "
                            f"({drive})")
            elif floor is not None and abs(p - floor) <= TOL:
                kind = "part load"
                note = (f"{label}: the minimum part load ({floor:g} kW) cools below {lo:g} °F, and switching off "
                        f"would cost more comfort later")
            elif ramp is not None and p_prev is not None and p <= p_prev - ramp + TOL:
                kind = "ramp down"
                note = (f"{label}: the ramp limit ({ramp:g} kW/h) keeps the unit from slowing down fast enough "
                        f"to stay above {lo:g} °F")
            elif later.size:
                kind = "pre-cool"
                span = f"hour {later[0]}" if later.size == 1 else f"hours {later[0]} to {later[-1]}"
                note = (f"{label}: {lo - t:.2f} °F below {lo:g} °F: pre-cooling for {span}, which the unit "
                        f"cannot keep below {his[later[0]]:g} °F (a cooler room there costs less discomfort)")
            elif price_per_mwh[k] < 0:
                kind = "price negative"
                note = (f"{label}: {lo - t:.2f} °F below {lo:g} °F because running at {price_per_mwh[k]:g} $/MWh "
                        f"pays more than the discomfort penalty ({s.discomfort_penalty_per_f_h:g} $/°F·h)")
            else:
                kind = "pre-cool price"
                note = (f"{label}: {lo - t:.2f} °F below {lo:g} °F: cooling now at {price_per_mwh[k]:g} $/MWh "
                        f"saves more on later, dearer hours than the discomfort penalty "
                        f"({s.discomfort_penalty_per_f_h:g} $/°F·h) costs")
        notes.append((kind, note))
        p_prev = p
    return notes


def group_reasons(hourly: HourlyInputs, explanations, limit=4) -> str:
    """The causes of a day, consecutive hours of one cause in one clause ('hours 15 to 19 (...): ...')."""
    runs = []
    for k, (kind, text) in enumerate(explanations):
        if not kind or kind == "pre-cool":  # a consequence of the hours it prepares for, not a cause
            continue
        if runs and runs[-1][0] == kind and runs[-1][2] == k - 1:
            runs[-1][2] = k
        else:
            runs.append([kind, k, k, text])
    clauses = []
    for kind, first, last, text in runs:
        if first == last:
            clauses.append(text)
            continue
        a, b = hourly.hour_start[first], hourly.hour_start[last]
        when = ""
        if hasattr(a, "strftime") and hasattr(b, "strftime"):
            when = f" ({a:%Y-%m-%d %H:%M} to {b:%H:%M})" if a.date() == b.date() else \
                f" ({a:%Y-%m-%d %H:%M} to {b:%Y-%m-%d %H:%M})"
        reason = text.split(": ", 1)[1] if ": " in text else text
        t_out = hourly.t_out_f[first:last + 1]
        if kind in ("pmax", "cold outside", "pmin") and min(t_out) != max(t_out):
            # One clause for hours at different outdoor temperatures: name the extreme one.
            shown_t = f"up to {max(t_out):g}" if kind == "pmax" else f"down to {min(t_out):g}"
            reason = reason.replace(f"Tout {t_out[0]:g} °F", f"Tout {shown_t} °F", 1)
        clauses.append(f"hours {first} to {last}{when}: {reason}")
    shown = "; ".join(clauses[:limit])
    return shown + (f"; and {len(clauses) - limit} more" if len(clauses) > limit else "")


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
        shown = group_reasons(hourly, _explanations(soft, hourly, power, temps, price))
        raise InfeasibleError(f"the comfort zone cannot be kept (comfort_mode is 'hard'): {shown}") from None

    temp = simulate_temperature_f(s.t_initial_f, hourly.t_out_f, power, s.epsilon, s.gamma_f_per_kw, **s.drive(gain))
    notes = explain_discomfort(s, hourly, power, temp, price)
    levels = power_to_level(power, s.p_max_kw)
    board = s.board
    board_kwh, board_temp = actuation.board_delivery(levels, s.p_max_kw, s.t_initial_f, hourly.t_out_f, s.epsilon,
                                                     s.gamma_f_per_kw, **s.drive(gain), **board)
    return Plan(
        price_per_mwh=price,
        power_elastic_kw=power,
        temp_elastic_f=temp,
        level_elastic=levels,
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
        energy_board_hour=board_kwh,
        temp_board_f=board_temp,
        discomfort_board_hour=_clean(discomfort_f_h(board_temp, hourly.comfort_min_f, hourly.comfort_max_f)),
        board_actuation=actuation.describe(**board),
    )
