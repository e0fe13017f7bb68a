"""The ``fit`` pipeline: logs → hourly arrays → constrained fit on all but a held-out tail →
quality on the tail → a report (used by ``alm-sheet fit``; no spreadsheet code here).

The model written is the one fitted on the training part, so the reported errors are those of
exactly the parameters a workbook gets.
"""

from __future__ import annotations

import datetime as dt
import math
from dataclasses import dataclass, field
from pathlib import Path
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

import numpy as np

from ..errors import InputError
from . import ecobee, runlog, tidy
from .hourly import HOUR_S, HourlyLog, to_hourly
from .lsq import ModelFit, fit_from_design, transitions
from .quality import (MIN_HOURS, free_run_f, identification_warnings, one_step_f, rmse)
from .readings import Readings, combine

DEFAULT_HOLDOUT_DAYS = 7.0
FULL_HOLDOUT_SPAN_DAYS = 28.0  # shorter logs hold out a quarter of their hours
EFFECT_ITERATIONS = 2  # re-aggregations with the fitted ε


@dataclass
class FitReport:
    """Everything ``fit`` found. Temperatures °F, power kW; ``*_pred`` arrays are per hour k the
    prediction of T(k+1) (NaN outside the held-out tail)."""

    model: ModelFit
    hourly: HourlyLog
    split: int  # first hour index of the held-out tail (== n_hours: none held out)
    holdout_hours: int  # held-out hourly transitions scored
    rmse_1h_f: float
    rmse_1h_persistence_f: float
    rmse_24h_f: float
    rmse_24h_persistence_f: float
    one_step_pred: np.ndarray
    free_run_pred: np.ndarray
    persistence_pred: np.ndarray
    warnings: list
    notes: list = field(default_factory=list)
    in_sample: bool = False
    sources: tuple = ()

    @property
    def quality(self) -> str:
        """'weak' (a warning: the data do not identify the model), 'poor' (no better than the
        temperature staying put, 24 h ahead), else 'good'."""
        if self.warnings:
            return "weak"
        if not math.isfinite(self.rmse_24h_f) or self.rmse_24h_f >= self.rmse_24h_persistence_f:
            return "poor"
        return "good"


def read_log(path, tz=None, rated_kw=None) -> Readings:
    """Read one log, recognising its kind from its content (run log, ecobee export, tidy CSV)."""
    path = Path(path)
    label = str(path)
    if not path.exists():
        raise InputError("no such file", where=label)
    if path.is_dir():
        raise InputError("is a folder, not a log", where=label)
    with open(path, "rb") as fh:
        head = fh.read(64)
    if runlog.looks_like(head):
        readings = runlog.read_run_log(path, label)
        if rated_kw is not None:
            readings.notes.append(f"{label} is a run log (power in kW): --rated-kw {rated_kw:g} does not scale it "
                                  f"(it is only written as the workbook's p_max_kw)")
        return readings
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        line = path.read_bytes()[:exc.start].count(b"\n") + 1
        raise InputError("is not a text (UTF-8) log", where=f"{label}: line {line}") from None
    first = text.split("\n", 1)[0].strip("\r")
    if ecobee.looks_like(first):
        return ecobee.read_ecobee(text, label, tz=tz, rated_kw=rated_kw)
    if tidy.looks_like(first):
        return tidy.read_tidy_csv(text, label, rated_kw=rated_kw)
    raise InputError("is not a log fit can read: a tidy CSV (header with timestamp, t_in_f, t_out_f, ac_power_kw), "
                     "an ecobee portal export ('#,Thermostat,...' lines and a 'Date,Time,...' header) or a run log",
                     where=f"{label}: line 1")


def check_zone(tz):
    if tz is None:
        return None
    try:
        return ZoneInfo(tz)
    except (ZoneInfoNotFoundError, ValueError):
        raise InputError(f"time zone {tz!r} is not known (use an IANA name like America/Chicago)",
                         where="--tz") from None


def fit_logs(paths, tz=None, rated_kw=None, holdout_days=None) -> FitReport:
    """Read, aggregate, fit and score (see the module docstring)."""
    check_zone(tz)
    if rated_kw is not None and not (math.isfinite(rated_kw) and rated_kw > 0):
        raise InputError(f"must be a positive number of kW, got {rated_kw:g}", where="--rated-kw")
    if holdout_days is not None and not (math.isfinite(holdout_days) and holdout_days >= 0):
        raise InputError(f"must be 0 or more days, got {holdout_days:g}", where="--holdout-days")
    parts = [read_log(p, tz, rated_kw) for p in paths]
    readings = combine(parts)
    report = fit_readings(readings, holdout_days, sources=tuple(str(p) for p in paths))
    report.warnings.extend(log_gap_warnings(parts))
    return report


MAX_LOG_GAP_DAYS = 14.0  # logs further apart than this are probably not one home in one season


def log_gap_warnings(parts) -> list:
    """A warning for each pair of consecutive logs more than :data:`MAX_LOG_GAP_DAYS` apart: they
    are fitted as one model, which is right only for the same home in the same condition."""
    parts = sorted(parts, key=lambda p: p.time_s[0])
    out = []
    for prev, nxt in zip(parts, parts[1:]):
        gap_days = (nxt.time_s[0] - prev.time_s[-1]) / 86400.0
        if gap_days > MAX_LOG_GAP_DAYS:
            out.append(f"{nxt.source} starts {gap_days:.0f} days after {prev.source} ends: both are fitted as one "
                       f"home with one model (fit them separately if they are not the same home and season)")
    return out


def fit_readings(readings: Readings, holdout_days=None, sources=(), iterations=EFFECT_ITERATIONS) -> FitReport:
    """Aggregate with plain hour means, fit, then re-aggregate with the fitted ε's effect weights
    (:mod:`.hourly`) and re-fit; a few rounds settle ε to well under its standard error."""
    r = readings
    epsilon = None
    for _ in range(1 + (iterations if r.step_s < HOUR_S else 0)):  # hourly rows: nothing to weight
        hourly = to_hourly(r.time_s, r.temp_f, r.t_out_f, r.power_kw, r.dur_s, epsilon=epsilon)
        report = fit_hourly_log(hourly, holdout_days, sources=sources, notes=r.notes)
        epsilon = report.model.epsilon
    return report


def fit_hourly_log(hourly: HourlyLog, holdout_days=None, sources=(), notes=()) -> FitReport:
    """Fit on all but the held-out tail of ``hourly`` and score the tail."""
    where = ", ".join(sources) or None
    usable = transitions(hourly.temp_f, hourly.t_out_f, hourly.power_kw)
    total = int(np.count_nonzero(usable))
    if total < MIN_HOURS:
        raise InputError(f"too short: {total} usable hours (room temperature at both ends, outdoor temperature and "
                         f"power over the hour, no gap); at least {MIN_HOURS} are needed", where=where)
    span_h = hourly.n_hours
    if holdout_days is None:
        span_days = span_h / 24.0
        holdout_days = DEFAULT_HOLDOUT_DAYS if span_days >= FULL_HOLDOUT_SPAN_DAYS else span_days / 4.0
    holdout_h = int(round(holdout_days * 24))
    split = max(hourly.n_hours - holdout_h, 0)
    train = usable.copy()
    train[max(split - 1, 0):] = False  # the transition into the tail's first hour is the tail's
    test = usable.copy()
    test[:split] = False
    n_train = int(np.count_nonzero(train))
    if holdout_h and n_train < MIN_HOURS:
        tail = f"{holdout_days:g} days" if holdout_h % 24 == 0 else f"{holdout_h} hours ({holdout_days:.2f} days)"
        raise InputError(f"too short for a held-out tail of {tail}: {n_train} usable hours are left to "
                         f"fit, at least {MIN_HOURS} are needed (lower --holdout-days)", where=where)
    in_sample = holdout_h == 0 or not test.any()
    temp, t_out, power = hourly.temp_f, hourly.t_out_f, hourly.power_kw
    k = np.flatnonzero(train)
    try:
        model = fit_from_design(np.column_stack([temp[k], t_out[k], power[k], np.ones(len(k))]), temp[k + 1],
                                index=k)
    except ValueError as exc:
        raise InputError(f"the log does not determine the model ({exc})", where=where) from None
    scored = train if in_sample else test
    step = np.where(scored, one_step_f(model, temp, t_out, power), np.nan)
    one_step = np.full(hourly.n_hours, np.nan)
    one_step[:-1] = step[:-1]
    free, persist = free_run_f(model, temp, t_out, power, scored)
    measured_next = np.append(temp[1:], np.nan)
    free_k = np.append(free[1:], np.nan)  # shift: per hour k the prediction of T(k+1)
    persist_k = np.append(persist[1:], np.nan)
    warnings = identification_warnings(model, temp, power, train)
    notes = list(notes)
    if in_sample:
        notes.append("no hours held out: the errors below are in-sample (on the hours fitted)" if holdout_h == 0 else
                     f"the held-out last {holdout_days:g} days have no usable hour: the errors below are in-sample "
                     f"(on the hours fitted)")
    return FitReport(
        model=model, hourly=hourly, split=split, holdout_hours=int(np.count_nonzero(scored)),
        rmse_1h_f=rmse(one_step, measured_next), rmse_1h_persistence_f=rmse(np.where(scored, temp, np.nan),
                                                                            measured_next),
        rmse_24h_f=rmse(free_k, measured_next), rmse_24h_persistence_f=rmse(persist_k, measured_next),
        one_step_pred=one_step, free_run_pred=free_k, persistence_pred=persist_k, warnings=warnings, notes=notes,
        in_sample=in_sample, sources=tuple(sources))


def hour_starts_local(report: FitReport, zone=None):
    """Naive local date-times of the hour starts (UTC when no zone is given)."""
    tzinfo = zone or dt.timezone.utc
    return [dt.datetime.fromtimestamp(float(s), tz=dt.timezone.utc).astimezone(tzinfo).replace(tzinfo=None)
            for s in report.hourly.hour_s]


_LABELS = (("epsilon", "ε  factor of inertia", "", "{:.4f}"),
           ("outdoor_coupling", "β  outdoor coupling", "", "{:.4f}"),
           ("gamma_f_per_kw", "γ  thermal gain", "°F/kW", "{:.3f}"),
           ("heat_gain_f", "g  heat gain", "°F", "{:.2f}"))


def format_report(report: FitReport) -> str:
    """The text ``alm-sheet fit`` prints."""
    m = report.model
    h = report.hourly
    def utc(k):
        return dt.datetime.fromtimestamp(float(h.hour_s[k]), dt.timezone.utc)

    # The span fitted: its last transition ends at hour split − 1, where the held-out tail starts.
    end = h.n_hours - 1 if report.in_sample else max(report.split - 1, 0)
    segments = len(h.segment_starts()) + 1
    held = "" if report.in_sample else (f"; {utc(end):%Y-%m-%d %H:%M} to {utc(h.n_hours - 1):%Y-%m-%d %H:%M}"
                                        f" held out")
    lines = [f"fit: {m.n_hours} hourly transitions fitted ({utc(0):%Y-%m-%d %H:%M} to {utc(end):%Y-%m-%d %H:%M} UTC"
             f"{held}; log of {segments} segment{'s' if segments > 1 else ''}), residual σ {m.sigma_f:.3f} °F",
             f"  room sensor noise {m.sensor_noise_f:.3f} °F (estimated from the residuals, compensated for)",
             "  parameter                value      95 % interval (delta method)"]
    for name, label, unit, fmt in _LABELS:
        lo, hi = m.intervals[name]
        bound = "  (at its bound)" if name in m.at_bound else ""
        lines.append(f"  {label:<22} {fmt.format(m.params[name]):>10}  {fmt.format(lo)} .. {fmt.format(hi)}"
                     f"{' ' + unit if unit else ''}{bound}")
    where = "in-sample" if report.in_sample else f"held-out last {report.holdout_hours} h"
    lines.append(f"  prediction error ({where}):      model    persistence")
    lines.append(f"    one hour ahead, RMSE         {report.rmse_1h_f:6.3f} °F   "
                 f"{report.rmse_1h_persistence_f:6.3f} °F")
    lines.append(f"    24-h free run, RMSE          {report.rmse_24h_f:6.3f} °F   "
                 f"{report.rmse_24h_persistence_f:6.3f} °F")
    lines.append(f"  quality: {report.quality}")
    return "\n".join(lines)
