"""The one formulation of the elastic scheduling problem, as a sparse linear program.

    minimise   Σ_k price(k)/1000 · P(k) · 1 h  +  penalty · Σ_k (over(k) + under(k)) · 1 h
    subject to T(k+1) = ε·T(k) + (1−ε)·(Td(k) + γ·P(k)),   T(0) given        (dynamics, Eq. 1)
               with the driving temperature Td(k) = β·Tout(k) + g(k)           (β = 1, g = 0: the paper)
               comfort_min(k) − under(k) ≤ T(k+1) ≤ comfort_max(k) + over(k)  (soft comfort)
               (hard mode: comfort_min(k) ≤ T(k+1) ≤ comfort_max(k), no over/under)
               −R ≤ P(k) − P(k−1) ≤ R,   P(−1) = p_initial                   (optional ramp)
               Pmin ≤ P(k) ≤ Pmax, or with unloading steps
               P(k) ∈ {0} ∪ [max(Pmin, m·Pmax), Pmax] via a binary on(k)        (MILP)

Prices are in $/MWh and P in kW, so price/1000·P·1 h is dollars.

The program is stored in the "row bounds" form used by HiGHS: ``row_lower ≤ A·x ≤ row_upper``,
``col_lower ≤ x ≤ col_upper``. Every solver back-end (:mod:`alm_sheet.solvers`) consumes this
object, and the receding-horizon fast path updates only costs and bounds of the same object,
so there is exactly one model. The data that change from hour to hour (prices, T(0), Tout and
the heat gain g, comfort, P(−1)) enter only through ``cost``, ``row_lower``/``row_upper`` — never
the matrix. β and g enter only through Td in the dynamics' right-hand side, so the generalized
model has the paper's matrix, and with β = 1, g = 0 the very same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .settings import Settings
from .thermal import driving_temperature_f

INF = np.inf


@dataclass
class VariableIndex:
    """Column positions of each variable group (slices into x)."""

    n_hours: int
    power: slice
    temp: slice  # T(1..N)
    over: Optional[slice]
    under: Optional[slice]
    on: Optional[slice]
    n_cols: int


@dataclass
class RowIndex:
    """Row positions of each constraint group."""

    dynamics: slice
    comfort_max: Optional[slice]
    comfort_min: Optional[slice]
    ramp: Optional[slice]  # row 0 bounds P(0) around p_initial (±inf when none)
    part_load_max: Optional[slice]
    part_load_min: Optional[slice]
    n_rows: int


@dataclass
class LinearProgram:
    """min cost·x  s.t. row_lower ≤ A x ≤ row_upper, col_lower ≤ x ≤ col_upper, x[integrality] ∈ ℤ."""

    cost: np.ndarray
    col_lower: np.ndarray
    col_upper: np.ndarray
    integrality: np.ndarray  # bool per column
    a_row: np.ndarray  # COO triplets of A
    a_col: np.ndarray
    a_val: np.ndarray
    row_lower: np.ndarray
    row_upper: np.ndarray
    cols: VariableIndex
    rows: RowIndex

    @property
    def is_mip(self) -> bool:
        return bool(self.integrality.any())

    def rows_as_lists(self):
        """Per row, the (column indices, coefficients): convenient for modelling back-ends."""
        order = np.lexsort((self.a_col, self.a_row))
        r, c, v = self.a_row[order], self.a_col[order], self.a_val[order]
        bounds = np.searchsorted(r, np.arange(self.rows.n_rows + 1))
        return [(c[bounds[i]:bounds[i + 1]], v[bounds[i]:bounds[i + 1]]) for i in range(self.rows.n_rows)]


def build_lp(
    settings: Settings,
    price_per_mwh,
    t_out_f,
    comfort_min_f,
    comfort_max_f,
    t_initial_f: Optional[float] = None,
    p_initial_kw: Optional[float] = None,
    heat_gain_f=None,
) -> LinearProgram:
    """Build the LP for N = len(price_per_mwh) hours.

    ``t_initial_f``/``p_initial_kw`` default to the settings' values (the MPC passes the current
    state here). ``comfort_*_f`` are per-hour arrays (°F); prices are $/MWh (convert first).
    ``heat_gain_f``: g per hour (°F); None uses ``settings.heat_gain_f`` for every hour.
    """
    price = np.asarray(price_per_mwh, dtype=float)
    n = len(price)
    eps, gamma = settings.epsilon, settings.gamma_f_per_kw
    soft = not settings.hard_comfort
    part_load = settings.min_part_load > 0
    ramp = settings.ramp_kw_per_h is not None

    # Columns.
    pos = 0

    def take(count):
        nonlocal pos
        s = slice(pos, pos + count)
        pos += count
        return s

    power, temp = take(n), take(n)
    over = take(n) if soft else None
    under = take(n) if soft else None
    on = take(n) if part_load else None
    cols = VariableIndex(n, power, temp, over, under, on, pos)

    # Rows.
    rpos = 0

    def rtake(count):
        nonlocal rpos
        s = slice(rpos, rpos + count)
        rpos += count
        return s

    dynamics = rtake(n)
    cmax = rtake(n) if soft else None
    cmin = rtake(n) if soft else None
    ramp_rows = rtake(n) if ramp else None
    pl_max = rtake(n) if part_load else None
    pl_min = rtake(n) if part_load else None
    rows = RowIndex(dynamics, cmax, cmin, ramp_rows, pl_max, pl_min, rpos)

    k = np.arange(n)
    triplets = []  # (row array, col array, value array)

    # Dynamics: T(k+1) − ε·T(k) − (1−ε)γ·P(k) = (1−ε)·Td(k)  [+ ε·T(0) for k = 0]
    triplets.append((dynamics.start + k, temp.start + k, np.ones(n)))
    triplets.append((dynamics.start + k[1:], temp.start + k[:-1], np.full(n - 1, -eps)))
    triplets.append((dynamics.start + k, power.start + k, np.full(n, -(1 - eps) * gamma)))
    if soft:
        triplets.append((cmax.start + k, temp.start + k, np.ones(n)))
        triplets.append((cmax.start + k, over.start + k, -np.ones(n)))
        triplets.append((cmin.start + k, temp.start + k, np.ones(n)))
        triplets.append((cmin.start + k, under.start + k, np.ones(n)))
    if ramp:
        triplets.append((ramp_rows.start + k, power.start + k, np.ones(n)))
        triplets.append((ramp_rows.start + k[1:], power.start + k[:-1], -np.ones(n - 1)))
    if part_load:
        triplets.append((pl_max.start + k, power.start + k, np.ones(n)))
        triplets.append((pl_max.start + k, on.start + k, np.full(n, -settings.p_max_kw)))
        triplets.append((pl_min.start + k, power.start + k, np.ones(n)))
        triplets.append((pl_min.start + k, on.start + k, np.full(n, -settings.part_load_floor_kw)))

    a_row = np.concatenate([t[0] for t in triplets]).astype(np.int64)
    a_col = np.concatenate([t[1] for t in triplets]).astype(np.int64)
    a_val = np.concatenate([t[2] for t in triplets]).astype(float)

    col_lower = np.full(pos, -INF)
    col_upper = np.full(pos, INF)
    col_lower[power] = 0.0 if part_load else settings.p_min_kw
    col_upper[power] = settings.p_max_kw
    if soft:
        col_lower[over] = 0.0
        col_lower[under] = 0.0
    if part_load:
        col_lower[on] = 0.0
        col_upper[on] = 1.0
    integrality = np.zeros(pos, dtype=bool)
    if part_load:
        integrality[on] = True

    lp = LinearProgram(
        cost=np.zeros(pos),
        col_lower=col_lower,
        col_upper=col_upper,
        integrality=integrality,
        a_row=a_row,
        a_col=a_col,
        a_val=a_val,
        row_lower=np.full(rpos, -INF),
        row_upper=np.full(rpos, INF),
        cols=cols,
        rows=rows,
    )
    if part_load:
        lp.row_upper[pl_max] = 0.0
        lp.row_lower[pl_min] = 0.0
    update_lp(
        lp,
        settings,
        price,
        t_out_f,
        comfort_min_f,
        comfort_max_f,
        settings.t_initial_f if t_initial_f is None else t_initial_f,
        settings.p_initial_kw if p_initial_kw is None else p_initial_kw,
        heat_gain_f,
    )
    return lp


def update_lp(lp: LinearProgram, settings: Settings, price_per_mwh, t_out_f, comfort_min_f, comfort_max_f,
              t_initial_f: float, p_initial_kw: Optional[float], heat_gain_f=None) -> LinearProgram:
    """Write the hour-dependent data into an LP built by :func:`build_lp` (same N), in place.

    Only costs, row bounds and (hard mode) temperature column bounds change, which is what lets a
    solver keep its model between receding-horizon steps. ``heat_gain_f`` as in :func:`build_lp`.
    """
    cols, rows = lp.cols, lp.rows
    n = cols.n_hours
    eps = settings.epsilon
    price = np.asarray(price_per_mwh, dtype=float)
    # Td = β·Tout + g: with β = 1 and g = 0 this is Tout itself, bit for bit (the paper's numbers).
    drive = np.broadcast_to(driving_temperature_f(np.asarray(t_out_f, dtype=float), **settings.drive(heat_gain_f)),
                            (n,))
    cmin = np.broadcast_to(np.asarray(comfort_min_f, dtype=float), (n,))
    cmax = np.broadcast_to(np.asarray(comfort_max_f, dtype=float), (n,))

    lp.cost[cols.power] = price / 1000.0  # $/MWh · kW · 1 h / 1000 = $
    if cols.over is not None:
        lp.cost[cols.over] = settings.discomfort_penalty_per_f_h
        lp.cost[cols.under] = settings.discomfort_penalty_per_f_h

    rhs = (1 - eps) * drive
    rhs = rhs.copy()
    rhs[0] += eps * t_initial_f
    lp.row_lower[rows.dynamics] = rhs
    lp.row_upper[rows.dynamics] = rhs

    if rows.comfort_max is not None:
        lp.row_upper[rows.comfort_max] = cmax
        lp.row_lower[rows.comfort_min] = cmin
    else:
        lp.col_lower[cols.temp] = cmin
        lp.col_upper[cols.temp] = cmax

    if rows.ramp is not None:
        r = settings.ramp_kw_per_h
        lp.row_lower[rows.ramp] = -r
        lp.row_upper[rows.ramp] = r
        first = rows.ramp.start
        if p_initial_kw is None:
            lp.row_lower[first], lp.row_upper[first] = -INF, INF
        else:
            lp.row_lower[first], lp.row_upper[first] = p_initial_kw - r, p_initial_kw + r
    return lp
