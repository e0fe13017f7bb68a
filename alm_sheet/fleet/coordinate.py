"""The fleet peak cap: Σ_i P_i(k) ≤ CAP in every hour k, by sharing ADMM, and the joint LP.

Each day (planned at its local midnight, as the uncoordinated day-ahead program) solves

    minimise   Σ_i f_i(P_i)        f_i: home i's day LP (build_lp: energy cost + discomfort penalty)
    subject to Σ_i P_i(k) ≤ CAP    for every hour k of the day

without ever forming the joint problem: each home keeps its own LP, and the cap is met through
an hourly price signal. Sharing ADMM (Boyd et al., *Distributed Optimization and Statistical
Learning via ADMM*, 2011, §7.3), scaled form, N homes, x̄ = mean_i P_i:

    P_i ← argmin f_i(P_i) + (ρ/2)·‖P_i − P_i^old + x̄ − z̄ + u‖²     (home i's LP + a proximal term)
    z̄  ← min(u + x̄, CAP/N)                                           (projection on the shared cap)
    u  ← u + x̄ − z̄

The home step is the home's own LP with ρ/2·P² added on its power columns (a convex QP, solved
by HiGHS): one formulation, plus the coordination term. The dual ``λ(k) = ρ·u(k)`` ($ per kWh,
reported ×1000 in $/MWh as ``cap_price_per_mwh``) is the shadow price of the cap in hour k:
the amount by which the hour's price was raised for every home until the sum fit.

Stopping (``tol``, relative to CAP, default 1e-3): the primal residual ``N·max_k|x̄ − z̄|`` (kW of
aggregate load over the cap, or slack not yet given back) and the dual residual
``N·max_k|Δz̄|`` (kW the cap's allocation moved in the last iteration) are both ≤ tol·CAP. ρ
starts at mean price / (1000·CAP/N) and is adapted by residual balancing (Boyd §3.4.1: ×2 or ÷2
when one residual is 10× the other, u rescaled). Iteration 0 is the uncoordinated plan; a day
whose plan already fits takes 0 iterations.

Hours in which the cap cannot be met (Σ of the homes' lowest possible power > CAP: a Pmin, or a
hard comfort zone) cannot converge; after ``max_iter`` the day is reported "not converged" with
its residual, never silently.

:func:`joint_day_lp` is the same day as ONE LP (every home's build_lp stacked block-diagonally
plus the N-home cap rows) solved directly — the reference the ADMM must equal within tolerance.

Pure: numpy and HiGHS; the evaluation of the home steps is a callable, so the engine can run
them on Dask workers (:mod:`alm_sheet.fleet.engine`) or in-process.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InfeasibleError, SolverError
from ..formulation import LinearProgram, build_lp
from ..solvers import OPTIMAL, highs_model, highs_solution, new_highs

DEFAULT_TOL = 1e-3
DEFAULT_MAX_ITER = 500
# HiGHS's active-set QP can cycle on a nearly degenerate home step with its default null-space
# regularization (1e-7): one sample home ran 160,000 iterations a second without end. 1e-5 solves
# it in 60 (objective 5e-5 $ above the optimum; 1e-4 and 1e-3 would cost 13 % and 140 % more on
# that home, so larger values are no fallback). A step still over the iteration limit (counted in
# iterations, not seconds, so it stays deterministic) is solved as an LP instead: ρ/2·P² as
# PWL_PIECES linear pieces per hour (simplex; P within (Pmax − Pmin)/PWL_PIECES of the optimum).
QP_REGULARIZATION = 1e-5
QP_ITERATION_LIMIT = 20_000  # a home step takes ~10-100
PWL_PIECES = 256


# --------------------------------------------------------------------------- the home step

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


def home_step(day: HomeDay, rho: float = 0.0, target_kw=None, regularization=QP_REGULARIZATION,
              iteration_limit=QP_ITERATION_LIMIT):
    """argmin f(P) + (ρ/2)·‖P − target‖² for one home (ρ = 0: its plain LP). Returns P (kW).

    ρ > 0: a HiGHS QP (``qp_regularization_value`` = ``regularization``); if it ends at
    ``iteration_limit`` QP iterations, the same problem as an LP with the quadratic in linear
    pieces (:func:`_pwl_step`); a SolverError if that fails too.
    """
    import highspy

    lp = day.lp()
    cols = lp.cols.power
    if rho > 0:
        lp.cost[cols] = lp.cost[cols] - rho * np.asarray(target_kw, dtype=float)
    h = new_highs()
    h.passModel(highs_model(lp))
    if rho > 0:
        h.setOptionValue("qp_regularization_value", float(regularization))
        h.setOptionValue("qp_iteration_limit", int(iteration_limit))
        n = lp.cols.n_hours
        start = np.zeros(len(lp.cost) + 1, dtype=np.int32)
        start[cols.start + 1:cols.stop + 1] = np.arange(1, n + 1)
        start[cols.stop + 1:] = n
        h.passHessian(len(lp.cost), n, highspy.HessianFormat.kTriangular, start,
                      np.arange(cols.start, cols.stop, dtype=np.int32), np.full(n, float(rho)))
    h.run()
    if rho > 0 and h.getModelStatus() == highspy.HighsModelStatus.kIterationLimit:
        h = _pwl_step(lp, rho)
        if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            raise SolverError(f"a coordination step (a home's QP, rho {rho:.4g}) hit HiGHS's QP iteration limit "
                              f"({int(iteration_limit):,}) and its piecewise-linear fallback ended with status "
                              f"{h.modelStatusToString(h.getModelStatus())}")
        x = np.asarray(h.getSolution().col_value, dtype=float)[:len(lp.cost)]
    else:
        solution = highs_solution(h, lp)
        if solution.status != OPTIMAL:
            if rho == 0 and solution.status == "Infeasible":
                raise InfeasibleError("the comfort zone cannot be kept (comfort_mode is 'hard')")
            raise SolverError(f"HiGHS ended with status {solution.status} in a coordination step")
        x = solution.x
    s = day.settings
    lo = 0.0 if s.min_part_load > 0 else s.p_min_kw
    power = np.clip(x[cols], lo, s.p_max_kw)
    power[np.abs(power) < 1e-9] = 0.0
    return power


def _pwl_step(lp: LinearProgram, rho: float, pieces: int = PWL_PIECES):
    """The home step as an LP: ``lp`` (its costs already − ρ·target) + Σ_k ρ/2·P(k)², each
    P(k)² on [Pmin, Pmax] as ``pieces`` equal linear pieces (P(k) = Pmin + Σ_j y_kj,
    0 ≤ y_kj ≤ w, piece j costing ρ·(Pmin + (j − ½)·w) per kW; convex, so the pieces fill in
    order). Simplex does not cycle here; returns the solved Highs (columns: lp's, then the y)."""
    cols = lp.cols.power
    n = lp.cols.n_hours
    lo, hi = lp.col_lower[cols], lp.col_upper[cols]
    width = (hi - lo) / pieces  # kW per piece, per hour
    slope = rho * (lo[:, None] + (np.arange(pieces) + 0.5)[None, :] * width[:, None])  # $/kW, n × pieces
    h = new_highs()
    h.passModel(highs_model(lp))
    m = n * pieces
    h.addCols(m, slope.ravel(), np.zeros(m), np.repeat(width, pieces), 0, np.zeros(m, dtype=np.int32),
              np.zeros(0, dtype=np.int32), np.zeros(0))
    first = len(lp.cost)
    index = np.empty((n, pieces + 1), dtype=np.int32)
    index[:, 0] = np.arange(cols.start, cols.stop)
    index[:, 1:] = first + np.arange(m).reshape(n, pieces)
    value = np.tile(np.concatenate([[1.0], -np.ones(pieces)]), n)
    h.addRows(n, lo, lo, index.size, (np.arange(n) * (pieces + 1)).astype(np.int32), index.ravel(), value)
    h.run()
    return h


def steps_chunk(days, rho, targets):
    """The home steps of a chunk: ``days`` (HomeDay list), ``targets`` (None or one array per
    home). Returns an (n_homes, hours) array. A task: pure, same bits wherever it runs."""
    out = [home_step(d, rho, None if targets is None else targets[i]) for i, d in enumerate(days)]
    return np.array(out, dtype=float).reshape(len(days), -1)


# --------------------------------------------------------------------------- ADMM

@dataclass
class DayCoordination:
    """Result of one day: powers (N × H), shadow price $/MWh per hour, how it converged."""

    power_kw: np.ndarray
    power_uncoordinated_kw: np.ndarray
    cap_price_per_mwh: np.ndarray
    iterations: int
    converged: bool
    primal_residual_kw: float
    dual_residual_kw: float
    rho_history: list = field(default_factory=list)


def coordinate_day(solve_steps, n_homes: int, n_hours: int, cap_kw: float, mean_price_per_mwh: float,
                   tol: float = DEFAULT_TOL, max_iter: int = DEFAULT_MAX_ITER, progress=None) -> DayCoordination:
    """Sharing ADMM for one day (see module doc).

    ``solve_steps(rho, targets)`` returns the (N × H) powers of every home's step: ρ = 0 and
    targets None for the plain LPs, else ``targets`` is the (N × H) array of P_i^old − x̄ + z̄ − u.
    ``progress(iteration, primal_kw, dual_kw)`` is called after each iteration.
    """
    n = int(n_homes)
    power = np.asarray(solve_steps(0.0, None), dtype=float)
    plain = power.copy()
    tol_kw = tol * cap_kw
    agg = power.sum(axis=0)
    if np.all(agg <= cap_kw + tol_kw):
        return DayCoordination(power, plain, np.zeros(n_hours), 0, True, float(max(np.max(agg - cap_kw), 0.0)), 0.0)
    share = cap_kw / n
    xbar = agg / n
    zbar = np.minimum(xbar, share)
    u = np.zeros(n_hours)
    rho = max(abs(mean_price_per_mwh), 1.0) / 1000.0 / max(share, 1e-6)
    history = [rho]
    primal = dual = np.inf
    for it in range(1, max_iter + 1):
        targets = power - xbar + zbar - u
        power = np.asarray(solve_steps(rho, targets), dtype=float)
        xbar = power.mean(axis=0)
        z_old = zbar
        zbar = np.minimum(u + xbar, share)
        u = u + xbar - zbar
        primal = float(n * np.max(np.abs(xbar - zbar)))
        dual = float(n * np.max(np.abs(zbar - z_old)))
        if progress is not None:
            progress(it, primal, dual)
        if primal <= tol_kw and dual <= tol_kw:
            return DayCoordination(power, plain, 1000.0 * rho * u, it, True, primal, dual, history)
        # Residual balancing: a too-small ρ lets the sum overshoot, a too-large one freezes it.
        if primal > 10 * dual:
            rho, u = 2 * rho, u / 2
            history.append(rho)
        elif dual > 10 * primal:
            rho, u = rho / 2, 2 * u
            history.append(rho)
    return DayCoordination(power, plain, 1000.0 * rho * u, max_iter, False, primal, dual, history)


# --------------------------------------------------------------------------- the joint LP

def joint_day_lp(days, cap_kw: float):
    """The day of every home as ONE LP with the cap rows Σ_i P_i(k) ≤ CAP, solved by HiGHS.

    Returns (power N × H, objective $, cap shadow price $/MWh per hour). The reference for the
    ADMM (tests, and ``--coordination joint`` on small fleets).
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
        row_upper=np.concatenate([lp.row_upper for lp in lps] + [np.full(n_hours, float(cap_kw))]),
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


def objective_of(days, power):
    """Σ_i f_i(P_i): energy cost + discomfort penalty of the schedules ``power`` (N × H), $."""
    from ..thermal import simulate_temperature_f
    from .simulate import discomfort

    total = 0.0
    for d, p in zip(days, power):
        s = d.settings
        temp = simulate_temperature_f(d.t_initial_f, d.td_f, p, s.epsilon, s.gamma_f_per_kw)
        total += float(np.sum(d.price_per_mwh * p) / 1000.0)
        if not s.hard_comfort:
            total += s.discomfort_penalty_per_f_h * float(discomfort(temp, d.comfort_min_f, d.comfort_max_f).sum())
    return total
