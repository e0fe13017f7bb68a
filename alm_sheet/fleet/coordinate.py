"""The fleet peak cap: Σ_i P_i(k) ≤ CAP in every hour k, by price-directed decomposition, and the joint LP.

Each day (planned at its local midnight, as the uncoordinated day-ahead program) solves

    minimise   Σ_i f_i(P_i)        f_i: home i's day LP (build_lp: energy cost + discomfort penalty)
    subject to Σ_i P_i(k) ≤ CAP    for every hour k of the day

without ever forming the joint problem: each home keeps its own LP, and the cap is met through an
hourly price signal λ(k) ($/MWh) added to every home's price. This is Dantzig–Wolfe decomposition
(column generation; Dantzig & Wolfe 1960, Bertsimas & Tsitsiklis *Introduction to Linear
Optimization* §6.4), the exact decomposition of an LP whose blocks are linked by a few rows:

1. every home solves its own LP at the prices ``price + λ`` (:func:`priced_step`, a plain LP:
   a task like the uncoordinated plan) and returns its schedule P_ij and that schedule's cost
   c_ij = f_i(P_ij) at its own prices;
2. the client's *master* LP chooses, for each home, a convex combination of the schedules it
   has proposed so far: ``min Σ_ij c_ij·w_ij  s.t.  Σ_ij w_ij·P_ij(k) ≤ CAP, Σ_j w_ij = 1,
   w ≥ 0`` (a convex combination of a home's feasible schedules is feasible for it and costs at
   most the combination, f_i being an LP);
3. the master's duals of the cap rows are the new hourly prices λ(k) ≥ 0, the cap's shadow price.

Every round gives a certified bracket of the optimum: the master's objective U is the cost of a
schedule that holds the cap, and the Lagrangian L(λ) = Σ_i min_P [f_i(P) + λ·P] − λ·CAP (what
the homes just returned) is a lower bound on any schedule that holds it. It stops when the
*duality gap* U − L ≤ ``tol`` × (coordination cost) + ``ABS_TOL_USD`` per home: the coordination
cost (U − the uncoordinated plans' cost) is then the joint LP's within that, and λ is an optimal
dual of the joint LP (unique wherever the joint LP's is). In practice the gap closes exactly
(no schedule with a negative reduced cost is left), typically in 5–40 rounds on a binding cap,
hardly depending on the number of homes: the master has 24 cap rows; it grows by at most one column per home and round.

Why not ADMM (what this module did first): on these LPs each home's response to a price is
bang-bang (a tie between hours of nearly the same price moves a whole unit), so sharing ADMM's
primal iterates converge slowly; its kW residuals (stopping at 1e-3·CAP) stopped with the load
just under the cap and the scaled dual u reset to 0 — a zero shadow price where the cap binds
and a coordination cost 20× the optimum (QA round 3).

The cap's first master uses the uncoordinated schedules, which do not fit: each cap row has an
overflow column priced at ``price_ceiling_per_mwh`` (far above what any home's comfort is worth
per kWh: its discomfort penalty × |γ| per hour of the day), so the first prices push the homes
down, and overflow left at the end means no schedule holds the cap at any sensible price. Hours
whose homes' lowest possible load (p_min_kw, or what the ramp limit allows after p_initial_kw;
:func:`lowest_load_kw`) already exceeds the cap are refused before any round
(:class:`CapInfeasibleError`).

:func:`joint_day_lp` is the same day as ONE LP (every home's build_lp stacked block-diagonally
plus the N-home cap rows) solved directly — the reference of the tests.

Pure: numpy and HiGHS; the home LPs are a callable, so the engine can run them on Dask workers
(:mod:`alm_sheet.fleet.engine`) or in-process.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import InfeasibleError, SolverError
from ..formulation import LinearProgram, build_lp
from ..solvers import OPTIMAL, highs_model, highs_solution, new_highs

DEFAULT_TOL = 1e-6  # the duality gap, relative to the coordination cost (+ ABS_TOL_USD per home)
DEFAULT_MAX_ITER = 500


# --------------------------------------------------------------------------- a home's day

@dataclass(frozen=True)
class HomeDay:
    """One home's LP data for one day (prices $/MWh, Td and comfort °F, state at the day start)."""

    settings: object
    price_per_mwh: np.ndarray
    td_f: np.ndarray  # driving temperature β·Tout + g, passed as t_out (settings have β = 1, g = 0)
    comfort_min_f: np.ndarray
    comfort_max_f: np.ndarray
    t_initial_f: float
    p_initial_kw: object  # float or None

    def lp(self) -> LinearProgram:
        return build_lp(self.settings, self.price_per_mwh, self.td_f, self.comfort_min_f, self.comfort_max_f,
                        self.t_initial_f, self.p_initial_kw)


# --------------------------------------------------------------------------- the priced home LP

ABS_TOL_USD = 1e-6  # $ per home: the duality gap's floor (the home LPs' own precision)


def priced_step(day: HomeDay, lam_per_mwh=None, soft_fallback=True):
    """Home ``day``'s own LP at its prices + ``lam_per_mwh`` (the cap's price per hour, $/MWh;
    None: none). Returns (P kW per hour, f(P) $: the schedule's energy cost at the home's own
    prices + its discomfort penalty — the LP's objective without λ, soft: bool).

    A hard comfort zone the home cannot keep that day is planned with the soft zone, as the
    uncoordinated day-ahead plan does (:func:`alm_sheet.mpc.day_ahead_plan`); ``soft`` says so
    (``soft_fallback=False``: raise InfeasibleError instead). Whether the zone can be kept does
    not depend on the prices, so a home-day falls back in every round or in none. P is clipped
    to [p_min, p_max] and zeroed below 1e-9 kW as :func:`alm_sheet.plan.solve_power` does, so a
    day the cap does not bind is the uncapped program exactly."""
    lp = day.lp()
    cols = lp.cols.power
    own_cost = lp.cost.copy()
    if lam_per_mwh is not None:
        lp.cost[cols] = lp.cost[cols] + np.asarray(lam_per_mwh, dtype=float) / 1000.0
    h = new_highs()
    h.passModel(highs_model(lp))
    h.run()
    solution = highs_solution(h, lp)
    if solution.status == "Infeasible" and soft_fallback and day.settings.hard_comfort:
        soft = replace(day, settings=day.settings.with_values(comfort_mode="soft"))
        power, cost, _ = priced_step(soft, lam_per_mwh, soft_fallback=False)
        return power, cost, True
    if solution.status != OPTIMAL:
        if solution.status == "Infeasible":
            raise InfeasibleError("the comfort zone cannot be kept (comfort_mode is 'hard')")
        raise SolverError(f"HiGHS ended with status {solution.status} in a coordination step")
    s = day.settings
    lo = 0.0 if s.min_part_load > 0 else s.p_min_kw
    power = np.clip(solution.x[cols], lo, s.p_max_kw)
    power[np.abs(power) < 1e-9] = 0.0
    return power, float(own_cost @ solution.x), False


def priced_chunk(days, lam_per_mwh=None, soft_fallback=True):
    """:func:`priced_step` of every home of a chunk: ((n_homes, hours) P kW, (n_homes,) f $,
    (n_homes,) bool: planned with the soft zone). A task: pure, the same bits wherever it runs."""
    out = [priced_step(d, lam_per_mwh, soft_fallback) for d in days]
    power = np.array([p for p, _, _ in out], dtype=float).reshape(len(days), -1)
    return power, np.array([c for _, c, _ in out], dtype=float), np.array([f for _, _, f in out], dtype=bool)


def lowest_load_kw(day: HomeDay):
    """The least power the home can draw in each hour of the day, kW: p_min_kw, or more where
    the ramp limit from p_initial_kw does not let it get down that far yet. (Its LP cannot
    go below; a hard comfort zone may need more, which only the LPs can tell.)"""
    s = day.settings
    n = len(day.price_per_mwh)
    low = np.full(n, 0.0 if s.min_part_load > 0 else float(s.p_min_kw))
    if s.ramp_kw_per_h is not None and day.p_initial_kw is not None:
        low = np.maximum(low, float(day.p_initial_kw) - s.ramp_kw_per_h * np.arange(1, n + 1))
    return low


def price_ceiling_per_mwh(days):
    """A price above what any home's kWh in any hour is worth to it, $/MWh: 2 × the largest
    (price + penalty·|γ|), × the day's hours if a home has a ramp limit. Taking 1 kW out of hour
    k warms the room by (1−ε)|γ|·ε^(j−1) °F j hours later: at most |γ| °F·h in all, so at most
    penalty·|γ| $ of discomfort (a soft zone); a ramp limit can tie the hours after it to it."""
    hours = len(days[0].price_per_mwh)
    worth = max((float(np.max(d.price_per_mwh)) / 1000.0
                 + d.settings.discomfort_penalty_per_f_h * abs(d.settings.gamma_f_per_kw))
                * (hours if d.settings.ramp_kw_per_h is not None else 1) for d in days)
    return 1000.0 * 2.0 * max(worth, 1.0)


# --------------------------------------------------------------------------- the coordination

class CapInfeasibleError(SolverError):
    """No schedule of the homes holds the cap (exit 4): the message names the hour and the kW."""


@dataclass
class DayCoordination:
    """Result of one day: powers (N × H), the cap's shadow price $/MWh per hour, how it converged.

    ``cost_usd``/``cost_uncoordinated_usd``: Σ_i f_i (energy at the homes' prices + discomfort
    penalty) of the coordinated and of the uncoordinated plans; ``gap_usd``: the certified
    distance of ``cost_usd`` from the optimum (≥ 0)."""

    power_kw: np.ndarray
    power_uncoordinated_kw: np.ndarray
    cap_price_per_mwh: np.ndarray
    iterations: int
    converged: bool
    cost_usd: float
    cost_uncoordinated_usd: float
    gap_usd: float
    infeasible: str = ""  # why no schedule holds the cap (``keep_infeasible``); "" when it is held

    @property
    def coordination_cost_usd(self):
        return self.cost_usd - self.cost_uncoordinated_usd


def coordinate_day(solve_priced, n_homes: int, n_hours: int, cap_kw: float, tol: float = DEFAULT_TOL,
                   max_iter: int = DEFAULT_MAX_ITER, progress=None, lowest_kw=None, ceiling_per_mwh=None,
                   hour_label=None, keep_infeasible=False, fixed_kw=None) -> DayCoordination:
    """Hold Σ_i P_i(k) ≤ cap_kw on one day by column generation (see the module doc).

    ``solve_priced(lam)`` returns every home's :func:`priced_step` at the hourly prices + ``lam``
    ($/MWh; None for the uncoordinated plans): ((N × H) kW, (N,) $, ...) (what follows the first
    two, e.g. :func:`priced_chunk`'s soft flags, is not used here). ``lowest_kw``: the homes'
    summed :func:`lowest_load_kw` (H), checked before any round; ``ceiling_per_mwh``: the
    overflow price (:func:`price_ceiling_per_mwh`); ``hour_label(k)`` names hour k in messages.
    ``fixed_kw``: load per hour (H) of homes not coordinated (part-load units, whose MILP plan
    stays as it is) that the cap must also carry: the homes share ``cap_kw − fixed_kw``.
    ``progress(round, gap_usd)`` is called after each round. Raises :class:`CapInfeasibleError`:
    at once for the lowest load, and after the rounds when overflow is left at the price ceiling —
    unless ``keep_infeasible``: the day is then returned with the master's last schedules (the
    least cost with the overflow priced at the ceiling: as near the cap as the homes can get),
    ``converged`` False and the reason in ``infeasible``.
    """
    import highspy

    n, hours, cap = int(n_homes), int(n_hours), float(cap_kw)
    fixed = np.zeros(hours) if fixed_kw is None else np.asarray(fixed_kw, dtype=float)
    share = cap - fixed  # what the coordinated homes may draw, kW per hour
    label = hour_label or (lambda k: f"hour {k}")
    if lowest_kw is not None:
        low = np.asarray(lowest_kw, dtype=float) + fixed
        if np.any(low > cap * (1 + 1e-9)):
            k = int(np.argmax(low - cap))
            fixed_text = f", {fixed[k]:,.4g} kW of it part-load units' fixed plans" if fixed[k] > 0 else ""
            raise CapInfeasibleError(f"{label(k)}: the homes' lowest possible load is {low[k]:,.4g} kW > cap "
                                     f"{cap:,.4g} kW (their p_min_kw, or what their ramp limit allows{fixed_text}); "
                                     f"no schedule can hold it")
    power, cost = (np.asarray(a, dtype=float) for a in solve_priced(None)[:2])
    plain, plain_cost = power.copy(), float(cost.sum())
    if np.all(power.sum(axis=0) <= share + 1e-9 * cap):
        return DayCoordination(power, plain, np.zeros(hours), 0, True, plain_cost, plain_cost, 0.0, 0.0)
    ceiling = float(ceiling_per_mwh) if ceiling_per_mwh is not None else 1e9
    inf = highspy.kHighsInf
    master = new_highs()
    # HiGHS's default tolerances (1e-7), not new_highs' 1e-9: the overflow columns cost up to
    # ~1e5 $/kW against schedules of ~1e2 $, and 1e-9 on that range made a re-solve end in an error.
    master.setOptionValue("primal_feasibility_tolerance", 1e-7)
    master.setOptionValue("dual_feasibility_tolerance", 1e-7)
    master.setOptionValue("simplex_strategy", 4)  # primal: new columns leave the last basis primal feasible
    none_i, none_f = np.zeros(0, dtype=np.int32), np.zeros(0)
    master.addRows(hours, np.full(hours, -inf), share, 0, none_i, none_i, none_f)  # the cap
    master.addRows(n, np.ones(n), np.ones(n), 0, none_i, none_i, none_f)  # Σ_j w_ij = 1
    k_rows = np.arange(hours, dtype=np.int32)
    master.addCols(hours, np.full(hours, ceiling / 1000.0), np.zeros(hours), np.full(hours, inf), hours,
                   k_rows, k_rows, -np.ones(hours))  # overflow kW over the cap, at the ceiling price
    owner, schedules, costs = [], [], []

    def add(homes, p, c):
        m = len(homes)
        index = np.concatenate([np.tile(k_rows, (m, 1)), (hours + np.asarray(homes))[:, None]], axis=1)
        value = np.concatenate([p, np.ones((m, 1))], axis=1)
        master.addCols(m, c, np.zeros(m), np.full(m, inf), index.size,
                       (np.arange(m) * (hours + 1)).astype(np.int32), index.ravel().astype(np.int32), value.ravel())
        owner.extend(int(i) for i in homes)
        schedules.extend(p)
        costs.extend(c)

    add(np.arange(n), power, cost)
    converged, exhausted, gap, iterations = False, False, np.inf, 0
    while True:
        master.run()
        if master.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            master.clearSolver()  # a warm start gone bad: solve this master again from scratch
            master.run()
        if master.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            raise SolverError(f"the coordination's master LP ended with status "
                              f"{master.modelStatusToString(master.getModelStatus())}")
        solution = master.getSolution()
        upper = float(master.getInfo().objective_function_value)
        row_dual = np.asarray(solution.row_dual, dtype=float)
        lam = np.maximum(-1000.0 * row_dual[:hours], 0.0)  # $/MWh; HiGHS: ≤ rows of a min have duals ≤ 0
        mu = row_dual[hours:]
        x = np.asarray(solution.col_value, dtype=float)
        over = np.maximum(x[:hours], 0.0)
        if iterations >= max_iter:
            break
        iterations += 1
        power, cost = (np.asarray(a, dtype=float) for a in solve_priced(lam)[:2])
        priced = cost + power @ lam / 1000.0  # each home's min_P f(P) + λ·P
        lower = float(priced.sum() - lam @ share / 1000.0)
        gap = max(upper - lower, 0.0)
        if progress is not None:
            progress(iterations, gap)
        held = float(over.max()) <= 1e-9 * cap
        if held and gap <= tol * max(upper - plain_cost, 0.0) + ABS_TOL_USD * n:
            converged = True
            break
        reduced = priced - mu
        new = np.flatnonzero(reduced < -1e-9 * np.maximum(1.0, np.abs(priced)))
        if not len(new):
            converged, exhausted = held, True  # nothing cheaper left: optimal for the master with its overflow
            break
        add(new, power[new], cost[new])
    # The coordinated schedules: each home's combination of its proposals (weights renormalized
    # against the master's 1e-7 feasibility tolerance).
    w = np.maximum(x[hours:], 0.0)
    owner_a = np.asarray(owner)
    total = np.bincount(owner_a, weights=w, minlength=n)
    w = w / np.where(total > 0, total, 1.0)[owner_a]
    coordinated = np.zeros((n, hours))
    np.add.at(coordinated, owner_a, w[:, None] * np.asarray(schedules))
    final_cost = float(np.dot(w, costs))
    infeasible = ""
    if exhausted and over.max() > 1e-9 * cap:
        k = int(np.argmax(over))
        infeasible = (f"{label(k)}: no schedule of the homes holds the cap {cap:,.4g} kW: the load stays "
                      f"{over[k]:,.4g} kW over it at a price of {ceiling:,.4g} $/MWh (a home with a hard comfort zone?)")
        if not keep_infeasible:
            raise CapInfeasibleError(infeasible)
    return DayCoordination(coordinated, plain, lam, iterations, converged, final_cost, plain_cost,
                           float(gap) if np.isfinite(gap) else 0.0, infeasible)


# --------------------------------------------------------------------------- the joint LP

def joint_day_lp(days, cap_kw: float):
    """The day of every home as ONE LP with the cap rows Σ_i P_i(k) ≤ CAP, solved by HiGHS.

    ``cap_kw``: a number or one per hour. Returns (power N × H, objective $, cap shadow price
    $/MWh per hour). The reference the coordination must equal (tests).
    """
    lps = [d.lp() for d in days]
    n_hours = lps[0].cols.n_hours
    col_off = np.cumsum([0] + [len(lp.cost) for lp in lps])
    row_off = np.cumsum([0] + [lp.rows.n_rows for lp in lps])
    n_rows = int(row_off[-1]) + n_hours
    a_row = [lp.a_row + row_off[i] for i, lp in enumerate(lps)]
    a_col = [lp.a_col + col_off[i] for i, lp in enumerate(lps)]
    a_val = [lp.a_val for lp in lps]
    k = np.arange(n_hours)
    for i, lp in enumerate(lps):
        a_row.append(row_off[-1] + k)
        a_col.append(col_off[i] + lp.cols.power.start + k)
        a_val.append(np.ones(n_hours))
    from ..formulation import RowIndex, VariableIndex

    n_cols = int(col_off[-1])
    joint = LinearProgram(
        cost=np.concatenate([lp.cost for lp in lps]),
        col_lower=np.concatenate([lp.col_lower for lp in lps]),
        col_upper=np.concatenate([lp.col_upper for lp in lps]),
        integrality=np.concatenate([lp.integrality for lp in lps]),
        a_row=np.concatenate(a_row).astype(np.int64), a_col=np.concatenate(a_col).astype(np.int64),
        a_val=np.concatenate(a_val).astype(float),
        row_lower=np.concatenate([lp.row_lower for lp in lps] + [np.full(n_hours, -np.inf)]),
        row_upper=np.concatenate([lp.row_upper for lp in lps]
                                 + [np.broadcast_to(np.asarray(cap_kw, dtype=float), (n_hours,))]),
        cols=VariableIndex(n_hours, slice(0, 0), slice(0, 0), None, None, None, n_cols),
        rows=RowIndex(slice(0, 0), None, None, None, None, None, n_rows),
    )
    h = new_highs()
    h.passModel(highs_model(joint))
    h.run()
    solution = highs_solution(h, joint)
    if solution.status != OPTIMAL:
        raise SolverError(f"the joint LP ended with status {solution.status}")
    power = np.array([solution.x[col_off[i] + lp.cols.power.start + k] for i, lp in enumerate(lps)])
    duals = np.asarray(h.getSolution().row_dual, dtype=float)[row_off[-1]:]
    return power, float(solution.objective), -1000.0 * duals
