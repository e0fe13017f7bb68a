"""Constrained least squares for the hourly room model (pure numpy).

The model of :mod:`alm_sheet.thermal`::

    T(k+1) = ε·T(k) + (1−ε)·(β·Tout(k) + γ·P(k) + g)

is fitted in its regression form (shared with online adaptation)::

    T(k+1) = a·T(k) + b·Tout(k) + c·P(k) + d        ε = a, β = b/(1−a), γ = c/(1−a), g = d/(1−a)

with T and Tout in °F, P in kW, γ in °F/kW, g in °F. The physical bounds 0 < ε < 1, γ < 0 and
0 ≤ β ≤ 1 are *linear* in (a, b, c, d) once a < 1 is known:

    A_MIN ≤ a ≤ A_MAX,   c ≤ 0,   b ≥ 0,   a + b ≤ 1

so the constrained fit is a small convex quadratic programme, solved exactly here by trying
every set of active bounds (at most 2^5 equality-constrained solves of a 4×4 system) and keeping
the one that satisfies the Karush–Kuhn–Tucker conditions. g is not bounded: it is a balance
temperature that can be tens of °F.

The measured T(k) is a regressor, so its sensor noise would attenuate a (and, since a thermostat
ties P to T, γ): the normal equations are bias-compensated with the noise variance estimated from
the residuals' own lag-1 autocovariance (see :func:`fit_from_design`).

The 95 % intervals are the delta method: the covariance of (a, b, c, d) is σ²·(XᵀX)⁻¹ with
σ² = SSE/(n − 4) (n hourly transitions; with the compensation its sandwich form), propagated through the Jacobian of
(a, b, c, d) → (ε, β, γ, g) at the estimate, ±1.96 standard errors, and clipped to the bounds. A
parameter held at a bound is flagged in ``at_bound``; its interval then is the unconstrained
one clipped, which says how far the data would push it past the bound.

Everything works on the sufficient statistics (the Gram matrix of [T, Tout, P, 1, T(k+1)]), so
an online estimator can keep those up to date and call :func:`solve_normal_equations`.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

A_MIN = 1e-3  # ε strictly inside (0, 1)
A_MAX = 1.0 - 1e-3
Z95 = 1.959963984540054  # two-sided 95 % normal quantile
MAX_SENSOR_NOISE_F = 0.5  # a larger noise estimate is something else (unmodelled dynamics), not the sensor
PARAMS = ("epsilon", "outdoor_coupling", "gamma_f_per_kw", "heat_gain_f")

# Bounds as rows of G·θ ≤ h over θ = (a, b, c, d); names say which physical bound each is.
_G = np.array([
    [-1.0, 0.0, 0.0, 0.0],  # a ≥ A_MIN          (ε > 0)
    [1.0, 0.0, 0.0, 0.0],  # a ≤ A_MAX           (ε < 1)
    [0.0, 0.0, 1.0, 0.0],  # c ≤ 0               (γ < 0: the AC cools)
    [0.0, -1.0, 0.0, 0.0],  # b ≥ 0              (β ≥ 0)
    [1.0, 1.0, 0.0, 0.0],  # a + b ≤ 1           (β ≤ 1)
])
_H = np.array([-A_MIN, A_MAX, 0.0, 0.0, 1.0])
BOUND_NAMES = ("epsilon > 0", "epsilon < 1", "gamma < 0", "beta >= 0", "beta <= 1")
_BOUND_PARAM = ("epsilon", "epsilon", "gamma_f_per_kw", "outdoor_coupling", "outdoor_coupling")


@dataclass(frozen=True)
class ModelFit:
    """A fitted model: regression coefficients, physical parameters, their 95 % intervals.

    ``theta`` = (a, b, c, d); ``cov_theta`` their 4×4 covariance; ``params`` maps ε, β, γ, g
    (names as in :data:`PARAMS`) to estimates, ``cov_params`` is their delta-method covariance
    in that order, ``intervals`` maps each name to (low, high) at 95 %.
    """

    theta: np.ndarray
    cov_theta: np.ndarray
    params: dict
    cov_params: np.ndarray
    intervals: dict
    n_hours: int  # hourly transitions used
    sigma_f: float  # residual standard deviation, °F
    active: tuple = ()  # names of the bounds the estimate sits on
    at_bound: frozenset = field(default_factory=frozenset)  # parameters held at a bound
    sensor_noise_f: float = 0.0  # estimated noise of the measured T(k), °F (0: none found or not compensated)

    @property
    def epsilon(self):
        return self.params["epsilon"]

    @property
    def outdoor_coupling(self):
        return self.params["outdoor_coupling"]

    @property
    def gamma_f_per_kw(self):
        return self.params["gamma_f_per_kw"]

    @property
    def heat_gain_f(self):
        return self.params["heat_gain_f"]

    def std_errors(self) -> dict:
        return {name: math.sqrt(max(self.cov_params[i, i], 0.0)) for i, name in enumerate(PARAMS)}


def transitions(temp_f, t_out_f, power_kw, segment_starts: Optional[Sequence[int]] = None):
    """Boolean mask of the usable hours k: T(k), T(k+1), Tout(k), P(k) all finite and k+1 in the
    same segment. Arrays are one entry per hour, T(k) the room temperature at the *start* of hour
    k, Tout(k) and P(k) means over hour k. ``segment_starts``: hour indices where a new segment
    begins (the transition into such an hour is never used; NaN hours break segments too)."""
    temp_f = np.asarray(temp_f, dtype=float)
    n = len(temp_f)
    ok = np.zeros(n, dtype=bool)
    if n < 2:
        return ok
    ok[:-1] = (np.isfinite(temp_f[:-1]) & np.isfinite(temp_f[1:]) & np.isfinite(np.asarray(t_out_f, float)[:-1])
               & np.isfinite(np.asarray(power_kw, float)[:-1]))
    if segment_starts is not None:
        starts = np.asarray(segment_starts, dtype=int)
        starts = starts[(starts >= 1) & (starts < n)]
        ok[starts - 1] = False
    return ok


def design(temp_f, t_out_f, power_kw, segment_starts=None):
    """(X, y, index): the regression rows [T(k), Tout(k), P(k), 1] → T(k+1) of the usable hours."""
    temp_f = np.asarray(temp_f, dtype=float)
    ok = transitions(temp_f, t_out_f, power_kw, segment_starts)
    k = np.flatnonzero(ok)
    x = np.column_stack([temp_f[k], np.asarray(t_out_f, float)[k], np.asarray(power_kw, float)[k], np.ones(len(k))])
    return x, temp_f[k + 1], k


def solve_normal_equations(gram, moment, tol=1e-9):
    """argmin ‖y − Xθ‖² subject to the model's bounds, from ``gram`` = XᵀX (4×4) and ``moment`` =
    Xᵀy (4). Returns (θ, names of the active bounds). Exact: every active set is tried, the
    KKT point (feasible, multipliers ≥ 0) is the optimum of this convex problem. Data that leave
    a direction undetermined (a column that never varies, e.g. the AC never ran) get a
    vanishing ridge, so the answer is the smallest such θ rather than no answer."""
    gram = np.asarray(gram, dtype=float)
    moment = np.asarray(moment, dtype=float)
    diag = np.diag(gram)
    scale = np.sqrt(np.where(diag > 1e-12 * max(diag.max(), 1e-300), diag, 1.0))  # equilibrate: T ~ 75, P ~ 3
    q = gram / np.outer(scale, scale)
    r = moment / scale
    g = _G / scale  # G·θ = (G/s)·(s·θ)
    for ridge in (0.0, 1e-10, 1e-7):
        found = _active_set(q + ridge * np.trace(q) / 4 * np.eye(4), r, g, tol)
        if found is not None:
            z, active = found
            return z / scale, tuple(BOUND_NAMES[i] for i in active)
    raise ValueError("no feasible least-squares solution (degenerate data)")


def _active_set(q, r, g, tol):
    best, best_obj, best_active = None, math.inf, ()
    for size in range(0, 5):
        for active in itertools.combinations(range(len(_H)), size):
            if 0 in active and 1 in active:
                continue
            z, lam = _equality_qp(q, r, g[list(active)], _H[list(active)])
            if z is None:
                continue
            if not np.all(g @ z <= _H + tol * (1 + np.abs(_H))):
                continue
            if np.all(lam >= -tol * (1 + np.abs(lam).max(initial=0.0))):
                return z, active
            obj = 0.5 * z @ q @ z - r @ z
            if obj < best_obj:  # numerically borderline multipliers: keep the best feasible point
                best, best_obj, best_active = z, obj, active
    return None if best is None else (best, best_active)


def _equality_qp(q, r, g_a, h_a):
    """min ½zᵀQz − rᵀz s.t. G_a z = h_a via the KKT system; (z, multipliers) or (None, None)."""
    m = len(h_a)
    kkt = np.zeros((4 + m, 4 + m))
    kkt[:4, :4] = q
    kkt[:4, 4:] = g_a.T
    kkt[4:, :4] = g_a
    rhs = np.concatenate([r, h_a])
    try:
        sol = np.linalg.solve(kkt, rhs)
    except np.linalg.LinAlgError:
        return None, None
    if not np.all(np.isfinite(sol)) or np.linalg.cond(kkt) > 1e14:
        return None, None
    return sol[:4], sol[4:]


def physical(theta):
    """(ε, β, γ, g) from (a, b, c, d)."""
    a, b, c, d = (float(v) for v in theta)
    k = 1.0 - a
    return {"epsilon": a, "outdoor_coupling": b / k, "gamma_f_per_kw": c / k, "heat_gain_f": d / k}


def regression(epsilon, outdoor_coupling, gamma_f_per_kw, heat_gain_f):
    """(a, b, c, d) from (ε, β, γ, g): the inverse of :func:`physical`."""
    k = 1.0 - epsilon
    return np.array([epsilon, outdoor_coupling * k, gamma_f_per_kw * k, heat_gain_f * k])


def _jacobian(theta):
    a, b, c, d = (float(v) for v in theta)
    k = 1.0 - a
    return np.array([
        [1.0, 0.0, 0.0, 0.0],
        [b / k ** 2, 1.0 / k, 0.0, 0.0],
        [c / k ** 2, 0.0, 1.0 / k, 0.0],
        [d / k ** 2, 0.0, 0.0, 1.0 / k],
    ])


_PHYS_BOUNDS = {"epsilon": (A_MIN, A_MAX), "outdoor_coupling": (0.0, 1.0), "gamma_f_per_kw": (-math.inf, 0.0),
                "heat_gain_f": (-math.inf, math.inf)}


def _lag1_autocovariance(resid, index):
    """Mean of e(k)·e(k+1) over the pairs of rows that are consecutive hours (NaN without any)."""
    if index is None or len(resid) < 3:
        return math.nan
    index = np.asarray(index)
    pairs = np.flatnonzero(np.diff(index) == 1)
    return float(np.mean(resid[pairs] * resid[pairs + 1])) if pairs.size >= 2 else math.nan


def _positive_definite(gram):
    scale = np.sqrt(np.maximum(np.diag(gram), 1e-300))
    try:
        np.linalg.cholesky(gram / np.outer(scale, scale))
        return True
    except np.linalg.LinAlgError:
        return False


def fit_from_design(x, y, index=None, compensate=True) -> ModelFit:
    """The constrained fit of rows ``x`` = [T(k), Tout(k), P(k), 1] to ``y`` = T(k+1).

    ``index``: the hour k of each row (consecutive rows are consecutive hours when it steps by 1).
    With ``compensate`` (and ``index``), the least squares are *bias-compensated* for the noise of
    the measured T(k): a reading error u(k) sits in the regressor of row k and in the target of
    row k−1, so the residuals e(k) = w(k) + u(k+1) − a·u(k) have the lag-1 autocovariance −a·σu²
    (w the model's own, independent error). That gives σu² = −cov(e(k), e(k+1))/a, and the normal
    equations become (XᵀX − n·σu²·e₁e₁ᵀ)·θ = Xᵀy, which removes the attenuation of a (and, through
    the thermostat's correlation of T and P, of γ) that the noise causes. Iterated three times;
    σu² is clipped to 0..``MAX_SENSOR_NOISE_F``² and reduced while the corrected matrix is not
    positive definite. Covariance: σ²·G⁻¹(XᵀX)G⁻¹ with G the corrected matrix (plain σ²(XᵀX)⁻¹
    without correction).
    """
    n = len(y)
    if n < 5:
        raise ValueError(f"{n} hourly transitions: at least 5 are needed")
    gram = x.T @ x
    moment = x.T @ y
    theta, active = solve_normal_equations(gram, moment)
    noise_var = 0.0
    corrected = gram
    if compensate and index is not None:
        for _ in range(3):
            lag1 = _lag1_autocovariance(y - x @ theta, index)
            if not math.isfinite(lag1):
                break
            noise_var = min(max(-lag1 / max(theta[0], A_MIN), 0.0), MAX_SENSOR_NOISE_F ** 2)
            while True:
                corrected = gram.copy()
                corrected[0, 0] -= n * noise_var
                if noise_var == 0.0 or _positive_definite(corrected):
                    break
                noise_var = noise_var / 2 if noise_var > 1e-8 else 0.0
            theta, active = solve_normal_equations(corrected, moment)
    resid = y - x @ theta
    sse = float(resid @ resid)
    sigma2 = sse / max(n - 4, 1)
    try:
        inv = np.linalg.inv(corrected)
    except np.linalg.LinAlgError:
        inv = np.linalg.pinv(corrected)
    cov_theta = sigma2 * (inv @ gram @ inv if noise_var > 0 else inv)
    jac = _jacobian(theta)
    cov_params = jac @ cov_theta @ jac.T
    # rounding can leave a parameter held at a bound a hair outside it (β = −1e-13)
    params = {name: min(max(v, _PHYS_BOUNDS[name][0]), _PHYS_BOUNDS[name][1]) for name, v in physical(theta).items()}
    intervals = {}
    for i, name in enumerate(PARAMS):
        half = Z95 * math.sqrt(max(cov_params[i, i], 0.0))
        lo, hi = _PHYS_BOUNDS[name]
        intervals[name] = (max(params[name] - half, lo), min(params[name] + half, hi))
    return ModelFit(theta=theta, cov_theta=cov_theta, params=params, cov_params=cov_params, intervals=intervals,
                    n_hours=n, sigma_f=math.sqrt(sigma2), active=active,
                    at_bound=frozenset(_BOUND_PARAM[BOUND_NAMES.index(a)] for a in active),
                    sensor_noise_f=math.sqrt(noise_var))


def fit_hourly(temp_f, t_out_f, power_kw, segment_starts=None, compensate=True) -> ModelFit:
    """Fit ε, β, γ, g to hourly arrays (one entry per hour; NaN = missing).

    Parameters
    ----------
    temp_f : array of N, room temperature at the start of each hour, °F
    t_out_f : array of N, mean outdoor temperature over each hour, °F
    power_kw : array of N, mean AC power over each hour, kW
    segment_starts : hour indices where a new segment starts (never fitted across), optional
    compensate : correct for the noise of the measured T(k) (see :func:`fit_from_design`)

    Returns
    -------
    ModelFit (estimates, covariance, 95 % intervals). Raises ValueError with fewer than 5 usable
    hourly transitions.
    """
    x, y, k = design(temp_f, t_out_f, power_kw, segment_starts)
    return fit_from_design(x, y, index=k, compensate=compensate)
