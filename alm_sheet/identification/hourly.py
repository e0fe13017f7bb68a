"""Readings of any step (1 to 60 min) to hourly model inputs (pure numpy).

A log is a sequence of rows; row i starts at ``time_s[i]`` (seconds since the Unix epoch, UTC)
and lasts until the next row, at most one step (the file's median row spacing). Per hour k,
starting at t_k:

* ``temp_f[k]`` = T(k), the room temperature at the *start* of hour k: the reading stamped at
  t_k (within ±30 s, averaged if several). With no reading there it is interpolated linearly
  between the readings just before and after t_k when they are neighbours (at most 1.5 steps
  apart); otherwise it is missing. Readings are *not* averaged over a wider window around t_k:
  the readings after t_k already feel P(k) (and those before it P(k−1)), so such a mean mixes the
  hours and biases γ toward zero (by about 15 % on simulated five-minute thermostat data).
* ``t_out_f[k]``, ``power_kw[k]``: the means over [t_k, t_k + 1 h), each row weighted by how long
  it overlaps the hour (a row that crosses the boundary is split). An hour with less than
  ``MIN_COVERAGE`` of it covered by valid rows is missing.

  With ``epsilon`` given, the mean is *effect-weighted*: an instant t of the hour counts with
  ε^((t_k + 1 h − t)/1 h), how much of its effect is left at the hour's end in the model itself
  (the exact hourly equivalent of the continuous-time room: a kW run at the end of the hour moves
  T(k+1) more than one run at its start). For a power constant over the hour — what the hourly
  plan runs — it is the plain mean. A thermostat cycling within the hour switches on early when
  T(k) is high, so the plain mean biases γ toward zero (−3.8 instead of −4.0 °F/kW on simulated
  five-minute data); the fit therefore aggregates again with its own ε (see :mod:`.fit`).

A missing value breaks the log into segments; the fit never uses a transition across one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

HOUR_S = 3600
WINDOW_S = 30  # a reading this close to the hour start counts as taken at it (clock slack)
MIN_COVERAGE = 50.0 / 60.0  # share of an hour that valid rows must cover for its mean


@dataclass(frozen=True)
class HourlyLog:
    """Hourly model inputs on a regular grid of hours (NaN = missing).

    ``hour_s``: start of each hour, seconds since the epoch (UTC); ``temp_f``: T at the start of
    the hour (°F); ``t_out_f``: mean outdoor temperature (°F); ``power_kw``: mean AC power (kW).
    """

    hour_s: np.ndarray
    temp_f: np.ndarray
    t_out_f: np.ndarray
    power_kw: np.ndarray

    @property
    def n_hours(self):
        return len(self.hour_s)

    def segment_starts(self):
        """Hour indices after which the log resumes following missing values (for reports)."""
        ok = np.isfinite(self.temp_f) & np.isfinite(self.t_out_f) & np.isfinite(self.power_kw)
        return np.flatnonzero(ok[1:] & ~ok[:-1]) + 1


def row_durations_s(time_s, step_s):
    """How long each row lasts: until the next row, at most one step (the last row: one step)."""
    time_s = np.asarray(time_s, dtype=float)
    dur = np.full(len(time_s), float(step_s))
    if len(time_s) > 1:
        dur[:-1] = np.minimum(np.diff(time_s), step_s)
    return dur


def _effect_weight(u0, u1, epsilon):
    """∫ ε^(1−u) du from u0 to u1 (fractions of the hour), per unit of hour; plain u1 − u0
    without ε."""
    if epsilon is None:
        return u1 - u0
    ln = math.log(epsilon)
    return (epsilon ** (1.0 - u1) - epsilon ** (1.0 - u0)) / (-ln)


def _hour_means(time_s, dur_s, values, first_hour_s, n_hours, epsilon=None):
    """Duration- (or effect-) weighted means of ``values`` over each hour; NaN where under-covered."""
    ok = np.isfinite(values)
    t0 = time_s[ok] - first_hour_s
    d = dur_s[ok]
    v = values[ok]
    h = np.floor(t0 / HOUR_S).astype(np.int64)
    u0 = t0 / HOUR_S - h  # start within the hour, 0..1
    u1 = np.minimum(u0 + d / HOUR_S, 1.0)
    u2 = u0 + d / HOUR_S - 1.0  # > 0 only for a row crossing into the next hour: its end there
    cover = np.zeros(n_hours + 1)
    weights = np.zeros(n_hours + 1)
    sums = np.zeros(n_hours + 1)
    w1 = _effect_weight(u0, u1, epsilon)
    np.add.at(cover, h, u1 - u0)
    np.add.at(weights, h, w1)
    np.add.at(sums, h, w1 * v)
    cross = u2 > 0
    w2 = _effect_weight(0.0, u2[cross], epsilon)
    np.add.at(cover, h[cross] + 1, u2[cross])
    np.add.at(weights, h[cross] + 1, w2)
    np.add.at(sums, h[cross] + 1, w2 * v[cross])
    cover, weights, sums = cover[:n_hours], weights[:n_hours], sums[:n_hours]
    with np.errstate(invalid="ignore", divide="ignore"):
        means = sums / weights
    means[cover < MIN_COVERAGE - 1e-9] = np.nan
    return means


def _boundary_temps(time_s, temp_f, hour_s, dur_s):
    ok = np.isfinite(temp_f)
    t = time_s[ok]
    v = temp_f[ok]
    d = dur_s[ok]
    out = np.full(len(hour_s), np.nan)
    if len(t) == 0:
        return out
    center = float(np.median(v))  # cumulative sums of small numbers: a reading of 73.1 stays 73.1
    csum = np.concatenate([[0.0], np.cumsum(v - center)])
    lo = np.searchsorted(t, hour_s - WINDOW_S, side="left")
    hi = np.searchsorted(t, hour_s + WINDOW_S, side="right")
    count = hi - lo
    has = count > 0
    out[has] = center + (csum[hi[has]] - csum[lo[has]]) / count[has]
    one = count == 1
    out[one] = v[lo[one]]
    # No reading at the hour start: interpolate between neighbouring readings.
    idx = np.searchsorted(t, hour_s, side="left")
    need = ~has & (idx > 0) & (idx < len(t))
    i1 = idx[need]
    i0 = i1 - 1
    gap = t[i1] - t[i0]
    near = gap <= 1.5 * d[i0]  # a longer gap is a gap: no interpolation
    w = (hour_s[need] - t[i0]) / np.where(gap > 0, gap, 1.0)
    interp = v[i0] + w * (v[i1] - v[i0])
    target = np.flatnonzero(need)
    out[target[near]] = interp[near]
    return out


def to_hourly(time_s, temp_f, t_out_f, power_kw, dur_s, epsilon=None) -> HourlyLog:
    """Aggregate rows (sorted by ``time_s``, UTC seconds; NaN = missing reading) to hours.

    See the module docstring for what T(k), Tout(k) and P(k) are. ``dur_s``: how long each row
    lasts, seconds (:func:`row_durations_s`); ``epsilon``: effect-weighted means (None: plain).
    """
    time_s = np.asarray(time_s, dtype=float)
    temp_f, t_out_f, power_kw = (np.asarray(a, dtype=float) for a in (temp_f, t_out_f, power_kw))
    if len(time_s) == 0:
        return HourlyLog(*(np.empty(0) for _ in range(4)))
    first = np.floor(time_s[0] / HOUR_S) * HOUR_S
    dur = np.asarray(dur_s, dtype=float)
    last = np.floor((time_s[-1] + dur[-1]) / HOUR_S) * HOUR_S
    n = int((last - first) / HOUR_S) + 1
    hour_s = first + HOUR_S * np.arange(n)
    return HourlyLog(
        hour_s=hour_s,
        temp_f=_boundary_temps(time_s, temp_f, hour_s, dur),
        t_out_f=_hour_means(time_s, dur, t_out_f, first, n, epsilon),
        power_kw=_hour_means(time_s, dur, power_kw, first, n, epsilon),
    )
