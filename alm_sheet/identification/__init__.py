"""System identification: the room model fitted from measured logs (``alm-sheet fit``).

Pure numpy core, readers apart, one module per log source:

* :mod:`.lsq` — constrained least squares of T(k+1) = a·T(k) + b·Tout(k) + c·P(k) + d with
  ε = a, β = b/(1−a), γ = c/(1−a), g = d/(1−a) under 0 < ε < 1, γ < 0, 0 ≤ β ≤ 1, and 95 %
  delta-method intervals (:func:`.lsq.fit_hourly` takes hourly arrays and segment starts);
* :mod:`.hourly` — readings of any step (1–60 min) to hourly T (at the hour start), Tout and P
  (hour means);
* :mod:`.quality` — held-out one-step and 24-h free-run errors next to persistence, and the
  warnings of a weakly identified model;
* readers: :mod:`.tidy` (logger CSV), :mod:`.ecobee` (portal export), :mod:`.runlog` (the run
  log of ``alm-sheet run`` with measured room temperatures); shared checks in :mod:`.readings`;
* :mod:`.fit` — the pipeline; :mod:`.sheet` — the openpyxl edge (Inputs and the Model sheet).

Online adaptation (``--adapt``) lives in :mod:`.online`, on the same regression parametrization.
"""

from .lsq import ModelFit, fit_hourly, physical, regression, solve_normal_equations

__all__ = ["ModelFit", "fit_hourly", "physical", "regression", "solve_normal_equations"]
