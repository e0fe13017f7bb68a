"""Window solvers for the receding-horizon loop: the fast warm-started HiGHS path and the naive
rebuild path (PuLP/CBC or HiGHS), both on the one formulation of :mod:`alm_sheet.formulation`.

Every solver answers the same question: for a window of ``H`` hours of which the first
``n_active`` are real (the rest are padding in the shrinking-horizon mode), what is the optimal
power schedule from state (T(0), P(−1))? They return ``(power_kw[n_active], objective_usd)``. β and g
arrive in ``t_out_f`` itself: the loop passes the driving temperature β·Tout + g with settings of
β = 1, g = 0 (:func:`alm_sheet.mpc.model_settings`), so the warm path updates it in place like Tout.

The fast path builds the HiGHS model ONCE from :func:`build_lp` and, per hour, lets
:func:`update_lp` rewrite the costs and bounds of the same LinearProgram, then pushes only what
changed into HiGHS (``changeColsCost`` / ``changeRowsBounds`` / ``changeColsBounds``). HiGHS keeps
its basis between runs, so each solve starts from the previous hour's optimum (warm start).

Padding hours (shrinking horizon): their price is 0 and their comfort bounds are ±∞, so they
cannot change the cost or the feasible set of the real hours (P may idle anywhere in its range,
which also satisfies a ramp limit). That keeps the matrix — and the warm start — unchanged.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from .errors import InfeasibleError, SolverError
from .formulation import INF, LinearProgram, build_lp, update_lp
from .settings import Settings
from .solvers import INFEASIBLE, OPTIMAL, highs_model, highs_solution, new_highs, solve

# Names accepted by make_window_solver (and the CLI's --solver).
WINDOW_SOLVERS = ("highs-warm", "cbc", "highs")


def _power_of(settings: Settings, lp: LinearProgram, x, n_active: int):
    lo = 0.0 if settings.min_part_load > 0 else settings.p_min_kw
    power = np.clip(x[lp.cols.power][:n_active], lo, settings.p_max_kw)
    power[np.abs(power) < 1e-9] = 0.0
    return power


def mask_padding(lp: LinearProgram, settings: Settings, n_active: int) -> None:
    """Make hours n_active..H-1 free and cost-less (see module doc), in place."""
    n = lp.cols.n_hours
    if n_active >= n:
        return
    pad = np.arange(n_active, n)
    lp.cost[lp.cols.power.start + pad] = 0.0
    if lp.rows.comfort_max is not None:
        lp.row_upper[lp.rows.comfort_max.start + pad] = INF
        lp.row_lower[lp.rows.comfort_min.start + pad] = -INF
        lp.cost[lp.cols.over.start + pad] = 0.0
        lp.cost[lp.cols.under.start + pad] = 0.0
    else:
        lp.col_lower[lp.cols.temp.start + pad] = -INF
        lp.col_upper[lp.cols.temp.start + pad] = INF


def _objective(lp: LinearProgram, x) -> float:
    return float(lp.cost @ x)


class HighsWarmSolver:
    """The fast path: one HiGHS model per horizon length, updated in place and warm-started.

    The window rotates through the columns: hour k of the window lives in column (k + r) mod H,
    and r moves by one per solve. Consecutive windows overlap in H−1 hours, so every overlapping
    hour keeps the column (and the basis status) it had, and HiGHS restarts from a basis that
    fits the next window almost exactly: ~2 simplex iterations per hour instead of ~8 when the
    hours are shifted through fixed columns. The model is :func:`build_lp`'s LP, permuted;
    moving the start of the dynamics (and ramp) chain costs two ``changeCoeff`` calls per chain
    per hour. Any rotation gives the same optimum.
    """

    name = "highs-warm"
    # Presolve would redo work the warm basis makes unnecessary; primal simplex measured ~10 %
    # faster than dual on real summers (only costs and right-hand sides move between hours).
    OPTIONS = {"presolve": "off", "simplex_strategy": 4}

    def __init__(self, settings: Settings, horizon_h: int):
        self.settings = settings
        self.horizon_h = int(horizon_h)
        zeros = np.zeros(self.horizon_h)
        self.lp = build_lp(settings, zeros, zeros, settings.comfort_min_f, settings.comfort_max_f)
        self.highs = new_highs()
        if hasattr(self.highs, "disableCallbacks"):
            # highspy registers a Python callback by default; HiGHS would call into Python at
            # every event of every run, which costs more than the tiny LP itself.
            self.highs.disableCallbacks()
        for key, value in self.OPTIONS.items():
            self.highs.setOptionValue(key, value)
        self.highs.passModel(highs_model(self.lp))
        # What HiGHS holds now, to push only the entries that changed.
        self._cost = self.lp.cost.copy()
        self._row_lo, self._row_hi = self.lp.row_lower.copy(), self.lp.row_upper.copy()
        self._col_lo, self._col_hi = self.lp.col_lower.copy(), self.lp.col_upper.copy()
        self.rotation = 0
        self._solved_once = False  # the first solve uses rotation 0 as passed to HiGHS
        lp = self.lp
        n = self.horizon_h
        # Chain couplings (row group, column group, coefficient): T(k+1) − ε·T(k), P(k) − P(k−1).
        self.chains = [(lp.rows.dynamics, lp.cols.temp, -settings.epsilon)]
        if lp.rows.ramp is not None:
            self.chains.append((lp.rows.ramp, lp.cols.power, -1.0))
        self._col_groups = [g for g in (lp.cols.power, lp.cols.temp, lp.cols.over, lp.cols.under, lp.cols.on) if g]
        self._row_groups = [g for g in (lp.rows.dynamics, lp.rows.comfort_max, lp.rows.comfort_min, lp.rows.ramp,
                                        lp.rows.part_load_max, lp.rows.part_load_min) if g]
        # Window index -> ring index, for every rotation (small: H × (columns + rows)).
        self._col_perms = [self._permutation(self._col_groups, len(lp.cost), r) for r in range(n)]
        self._row_perms = [self._permutation(self._row_groups, lp.rows.n_rows, r) for r in range(n)]
        self._set_rotation(0)

    def _permutation(self, groups, size, r):
        perm = np.arange(size)
        hours = np.arange(self.horizon_h)
        for g in groups:
            perm[g.start:g.stop] = g.start + (hours + r) % self.horizon_h
        return perm

    def _set_rotation(self, r):
        self._col_perm = self._col_perms[r]
        self._row_perm = self._row_perms[r]

    def _rotate(self):
        """Move the chain start from position r to r+1 (mod H)."""
        n = self.horizon_h
        if n < 2:
            return
        r = self.rotation
        nxt = (r + 1) % n
        for rows, cols, coef in self.chains:
            # Position r becomes an ordinary link (to r−1); position r+1 becomes the chain start.
            self.highs.changeCoeff(int(rows.start + r), int(cols.start + (r - 1) % n), coef)
            self.highs.changeCoeff(int(rows.start + nxt), int(cols.start + r), 0.0)
        self.rotation = nxt
        self._set_rotation(nxt)

    def _push(self):
        lp, h = self.lp, self.highs
        cp, rp = self._col_perm, self._row_perm
        cost = np.empty_like(lp.cost)
        cost[cp] = lp.cost
        col_lo, col_hi = np.empty_like(lp.col_lower), np.empty_like(lp.col_upper)
        col_lo[cp], col_hi[cp] = lp.col_lower, lp.col_upper
        row_lo, row_hi = np.empty_like(lp.row_lower), np.empty_like(lp.row_upper)
        row_lo[rp], row_hi[rp] = lp.row_lower, lp.row_upper
        idx = np.flatnonzero(cost != self._cost)
        if idx.size:
            h.changeColsCost(idx.size, idx.astype(np.int32), cost[idx])
            self._cost[idx] = cost[idx]
        idx = np.flatnonzero((row_lo != self._row_lo) | (row_hi != self._row_hi))
        if idx.size:
            h.changeRowsBounds(idx.size, idx.astype(np.int32), row_lo[idx], row_hi[idx])
            self._row_lo[idx], self._row_hi[idx] = row_lo[idx], row_hi[idx]
        idx = np.flatnonzero((col_lo != self._col_lo) | (col_hi != self._col_hi))
        if idx.size:
            h.changeColsBounds(idx.size, idx.astype(np.int32), col_lo[idx], col_hi[idx])
            self._col_lo[idx], self._col_hi[idx] = col_lo[idx], col_hi[idx]

    def solve(self, price_per_mwh, t_out_f, comfort_min_f, comfort_max_f, t_initial_f: float,
              p_initial_kw: Optional[float], n_active: Optional[int] = None):
        if self._solved_once:
            self._rotate()
        n_active = self.horizon_h if n_active is None else int(n_active)
        update_lp(self.lp, self.settings, price_per_mwh, t_out_f, comfort_min_f, comfort_max_f, t_initial_f,
                  p_initial_kw)
        mask_padding(self.lp, self.settings, n_active)
        self._push()
        self.highs.run()
        self._solved_once = True
        solution = highs_solution(self.highs, self.lp)
        if solution.status not in (OPTIMAL, INFEASIBLE):
            # Rarely the warm basis leads HiGHS to "Unknown"; the same model from scratch solves.
            self.highs.clearSolver()
            self.highs.run()
            solution = highs_solution(self.highs, self.lp)
        if solution.status != OPTIMAL:
            # A failed run can leave a basis that misleads the next one; start that one cold.
            self.highs.clearSolver()
            return _raise(solution.status, self.name)
        x = solution.x[self._col_perm]  # back to window order
        return _power_of(self.settings, self.lp, x, n_active), _objective(self.lp, x)


class RebuildSolver:
    """The naive path: build the LP of the real hours and solve it from scratch every hour."""

    def __init__(self, settings: Settings, horizon_h: int, backend: str = "cbc"):
        self.settings = settings
        self.horizon_h = int(horizon_h)
        self.backend = backend
        self.name = backend

    def solve(self, price_per_mwh, t_out_f, comfort_min_f, comfort_max_f, t_initial_f: float,
              p_initial_kw: Optional[float], n_active: Optional[int] = None):
        n = self.horizon_h if n_active is None else int(n_active)
        lp = build_lp(self.settings, np.asarray(price_per_mwh)[:n], np.asarray(t_out_f)[:n],
                      np.asarray(comfort_min_f)[:n], np.asarray(comfort_max_f)[:n], t_initial_f, p_initial_kw)
        solution = solve(lp, self.backend)
        if solution.status != OPTIMAL:
            return _raise(solution.status, self.name)
        return _power_of(self.settings, lp, solution.x, n), _objective(lp, solution.x)


def _raise(status, name):
    if status == INFEASIBLE:
        raise InfeasibleError("infeasible")
    raise SolverError(f"solver {name} ended with status {status}")


def make_window_solver(name: str, settings: Settings, horizon_h: int):
    """``highs-warm`` (fast, default for LPs), ``cbc`` (PuLP/CBC rebuilt each hour) or ``highs``
    (HiGHS rebuilt each hour)."""
    if name == "highs-warm":
        return HighsWarmSolver(settings, horizon_h)
    if name in ("cbc", "highs"):
        return RebuildSolver(settings, horizon_h, name)
    raise SolverError(f"unknown solver {name!r}; choose one of {', '.join(WINDOW_SOLVERS)}")
