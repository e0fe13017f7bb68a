"""Online adaptation of the room model: recursive least squares with forgetting and guard rails.

The model is the regression form shared with the batch fit (:mod:`alm_sheet.identification`)::

    T(k+1) = a·T(k) + b·Tout(k) + c·P(k) + d        ε = a, β = b/(1−a), γ = c/(1−a), g = d/(1−a)

which is ``T(k+1) = ε·T(k) + (1−ε)·(β·Tout(k) + γ·P(k) + g)`` (:mod:`alm_sheet.thermal`). T and
Tout in °F, P in kW, γ in °F/kW, g in °F.

**Why RLS with forgetting** (and not a sliding-window re-fit): an hourly controller needs a
cheap, constant-cost update whose memory does not grow — RLS is four multiply-adds of a 4×4
matrix per hour (tens of µs; ``bench/bench_adapt.py``) and forgets old hours geometrically
(λ = 0.99 by default: an effective memory of 1/(1−λ) = 100 hours, four days), so it follows a
model that changes with the season. A sliding-window constrained re-fit would solve a small QP
every hour and keep the window's data; it is what the batch ``fit`` does on a whole log.

**Guard rails** (what protects the controller from a bad estimate):

1. before ``min_hours`` observations, nothing is proposed (the estimate is not yet data-driven);
2. a candidate outside the bounds 0 < ε < 1, γ < 0 is rejected; β is projected onto [0, 1]
   (the paper's β = 1 sits on the bound and its estimate lands a hair either side); g is a
   balance temperature and may be tens of °F: it is not bounded;
3. a candidate is accepted only when its one-step prediction RMSE over the last ``window_h``
   hours is lower than the current model's by at least ``margin`` (relative), so the model
   only changes when it predicts the recent hours better;
4. the covariance is kept from blowing up when the data stops exciting the model (a room held
   at a constant temperature): its trace is capped at ``p0`` (no forgetting above the cap).

Every check is returned as an :class:`AdaptUpdate` (accepted or not, and why) for the log.

Pure numpy; no file or solver code.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Optional

import numpy as np

N_PARAMS = 4


@dataclass(frozen=True)
class ThermalModel:
    """ε (dimensionless), γ (°F/kW), β (dimensionless), g (°F)."""

    epsilon: float
    gamma_f_per_kw: float
    outdoor_coupling: float = 1.0
    heat_gain_f: float = 0.0

    @classmethod
    def from_settings(cls, settings) -> "ThermalModel":
        return cls(float(settings.epsilon), float(settings.gamma_f_per_kw), float(settings.outdoor_coupling),
                   float(settings.heat_gain_f))

    @classmethod
    def from_regression(cls, theta) -> "ThermalModel":
        """(a, b, c, d) → (ε, γ, β, g); a = 1 gives non-finite gains (rejected by :meth:`violation`)."""
        a, b, c, d = (float(v) for v in theta)
        one = 1.0 - a
        if one == 0.0:
            return cls(a, math.nan, math.nan, math.nan)
        return cls(a, c / one, b / one, d / one)

    def regression(self) -> np.ndarray:
        """(a, b, c, d) of this model."""
        one = 1.0 - self.epsilon
        return np.array([self.epsilon, one * self.outdoor_coupling, one * self.gamma_f_per_kw,
                         one * self.heat_gain_f])

    def violation(self) -> Optional[str]:
        """Why the model is outside the bounds (None: inside)."""
        values = (self.epsilon, self.gamma_f_per_kw, self.outdoor_coupling, self.heat_gain_f)
        if not all(math.isfinite(v) for v in values):
            return "not finite"
        if not 0.0 < self.epsilon < 1.0:
            return f"ε {self.epsilon:.3f} outside (0, 1)"
        if not self.gamma_f_per_kw < 0.0:
            return f"γ {self.gamma_f_per_kw:.3f} °F/kW not < 0"
        if not 0.0 <= self.outdoor_coupling <= 1.0:
            return f"β {self.outdoor_coupling:.3f} outside [0, 1]"
        return None

    def predict(self, temp_f, t_out_f, power_kw):
        """T(k+1) = ε·T + (1−ε)·(β·Tout + γ·P + g), °F (arrays broadcast)."""
        a, b, c, d = self.regression()
        return a * np.asarray(temp_f) + b * np.asarray(t_out_f) + c * np.asarray(power_kw) + d

    def driving_f(self, t_out_f):
        """β·Tout + g, °F: what the LP sees as the outdoor temperature for this model."""
        from ..thermal import driving_temperature_f

        # β = 1, g = 0 gives Tout itself, bit for bit (the paper's results unchanged).
        return driving_temperature_f(np.asarray(t_out_f, dtype=float), self.outdoor_coupling, self.heat_gain_f)

    def text(self) -> str:
        return (f"ε {self.epsilon:.4f}, γ {self.gamma_f_per_kw:.4f} °F/kW, β {self.outdoor_coupling:.4f}, "
                f"g {self.heat_gain_f:.3f} °F")


@dataclass(frozen=True)
class AdaptUpdate:
    """One check of the adapter: the candidate model, whether it was accepted, and why."""

    hours: int  # observations so far
    accepted: bool
    reason: str
    candidate: ThermalModel
    model: ThermalModel  # the model in use after this check
    rmse_candidate_f: float  # one-step RMSE over the recent window (°F); NaN when not evaluated
    rmse_current_f: float
    when: object = None  # the caller's label of the hour (index or datetime)

    def as_row(self) -> dict:
        c, m = self.candidate, self.model
        return {"when": self.when, "hours": self.hours, "accepted": self.accepted, "reason": self.reason,
                "cand_epsilon": c.epsilon, "cand_gamma_f_per_kw": c.gamma_f_per_kw,
                "cand_outdoor_coupling": c.outdoor_coupling, "cand_heat_gain_f": c.heat_gain_f,
                "epsilon": m.epsilon, "gamma_f_per_kw": m.gamma_f_per_kw, "outdoor_coupling": m.outdoor_coupling,
                "heat_gain_f": m.heat_gain_f, "rmse_candidate_f": self.rmse_candidate_f,
                "rmse_current_f": self.rmse_current_f}


ADAPT_COLUMNS = ("when", "hours", "accepted", "reason", "cand_epsilon", "cand_gamma_f_per_kw",
                 "cand_outdoor_coupling", "cand_heat_gain_f", "epsilon", "gamma_f_per_kw", "outdoor_coupling",
                 "heat_gain_f", "rmse_candidate_f", "rmse_current_f")


def rls_update(theta, cov, phi, y, forgetting, cov_cap):
    """One RLS step with forgetting λ, in place. Returns the prior prediction error y − φᵀθ.

    k = Pφ / (λ + φᵀPφ);  θ ← θ + k·(y − φᵀθ);  P ← (P − k·φᵀP) / λ  (the division skipped while
    trace P ≥ ``cov_cap``, so an unexciting stretch cannot blow P up).
    """
    p_phi = cov @ phi
    denom = forgetting + phi @ p_phi
    gain = p_phi / denom
    err = y - phi @ theta
    theta += gain * err
    cov -= np.outer(gain, p_phi)
    if np.trace(cov) < cov_cap:
        cov /= forgetting
    return err


class OnlineAdapter:
    """Recursive least squares on (T, Tout, P, 1) → T(k+1), with the guard rails of the module doc.

    ``observe(temp_f, t_out_f, power_kw, temp_next_f)`` feeds one hour and returns the
    :class:`AdaptUpdate` of the check made then (None before ``min_hours`` or between checks).
    ``model`` is the model in use (the initial one until a candidate is accepted).
    """

    def __init__(self, model: ThermalModel, forgetting: float = 0.99, min_hours: int = 48, window_h: int = 48,
                 margin: float = 0.05, every_h: int = 1, p0: float = 1e4):
        if not 0.0 < forgetting <= 1.0:
            raise ValueError(f"forgetting factor must be in (0, 1], got {forgetting}")
        self.model = model
        self.forgetting = float(forgetting)
        self.min_hours = int(min_hours)
        self.window_h = int(window_h)
        self.margin = float(margin)
        self.every_h = max(1, int(every_h))
        self.p0 = float(p0)
        self.theta = model.regression().astype(float)
        # Scaled like the regressors (°F ~ 10², kW ~ 10¹, 1): a flat prior the data overrides in hours.
        self.cov = np.eye(N_PARAMS) * self.p0 / N_PARAMS
        self.n = 0
        self.recent = deque(maxlen=self.window_h)  # (T, Tout, P, T next)

    def observe(self, temp_f, t_out_f, power_kw, temp_next_f, when=None) -> Optional[AdaptUpdate]:
        values = (float(temp_f), float(t_out_f), float(power_kw), float(temp_next_f))
        if not all(math.isfinite(v) for v in values):
            return None  # a missing reading teaches nothing
        phi = np.array([values[0], values[1], values[2], 1.0])
        rls_update(self.theta, self.cov, phi, values[3], self.forgetting, self.p0)
        self.recent.append(values)
        self.n += 1
        if self.n < self.min_hours or (self.n - self.min_hours) % self.every_h:
            return None
        return self.check(when)

    def rmse_f(self, model: ThermalModel) -> float:
        """One-step prediction RMSE (°F) of ``model`` over the recent window."""
        data = np.asarray(self.recent, dtype=float)
        pred = model.predict(data[:, 0], data[:, 1], data[:, 2])
        return float(np.sqrt(np.mean((pred - data[:, 3]) ** 2)))

    def check(self, when=None) -> AdaptUpdate:
        candidate = ThermalModel.from_regression(self.theta)
        clipped = ""
        if math.isfinite(candidate.outdoor_coupling) and not 0.0 <= candidate.outdoor_coupling <= 1.0:
            # β on its bound (the paper's β = 1) comes out a hair above it: re-fit with β on the
            # bound, then let the RMSE test below judge that model. β = 1 is a + b = 1 and β = 0
            # is b = 0, both linear in θ: the least-squares estimate under the constraint is the
            # projection of θ in the metric of the RLS covariance P,
            #   θc = θ − P·Aᵀ·(A·P·Aᵀ)⁻¹·(A·θ − r),
            # so ε, γ and g are re-fitted too (clipping β alone would shift β·Tout + g by
            # (β − 1)·Tout, degrees at 90 °F).
            beta = min(max(candidate.outdoor_coupling, 0.0), 1.0)
            row, target = (np.array([1.0, 1.0, 0.0, 0.0]), 1.0) if beta == 1.0 else (np.array([0.0, 1.0, 0.0, 0.0]), 0.0)
            p_row = self.cov @ row
            theta = self.theta - p_row * ((row @ self.theta - target) / (row @ p_row))
            projected = ThermalModel.from_regression(theta)
            clipped = f"; β {candidate.outdoor_coupling:.6g} clipped to {beta:g}, ε, γ and g re-fitted with it"
            candidate = ThermalModel(projected.epsilon, projected.gamma_f_per_kw, beta, projected.heat_gain_f)
        why = candidate.violation()
        current = self.rmse_f(self.model)
        if why is not None:
            return AdaptUpdate(self.n, False, f"out of bounds: {why}", candidate, self.model, math.nan, current, when)
        new = self.rmse_f(candidate)
        if not new < current * (1.0 - self.margin):
            return AdaptUpdate(self.n, False, f"not better on the last {len(self.recent)} h "
                               f"({new:.3f} vs {current:.3f} °F){clipped}", candidate, self.model, new, current, when)
        self.model = candidate
        return AdaptUpdate(self.n, True, f"better on the last {len(self.recent)} h ({new:.3f} vs {current:.3f} °F)"
                           f"{clipped}", candidate, candidate, new, current, when)

    # -- persistence between processes (``run --once`` from cron) -------------------------
    def state(self) -> dict:
        m = self.model
        return {"theta": self.theta.tolist(), "cov": self.cov.tolist(), "n": self.n, "recent": list(self.recent),
                "model": [m.epsilon, m.gamma_f_per_kw, m.outdoor_coupling, m.heat_gain_f]}

    def restore(self, state: dict) -> "OnlineAdapter":
        self.theta = np.array(state["theta"], dtype=float)
        self.cov = np.array(state["cov"], dtype=float)
        self.n = int(state["n"])
        self.recent = deque((tuple(r) for r in state["recent"]), maxlen=self.window_h)
        self.model = ThermalModel(*state["model"])
        return self
