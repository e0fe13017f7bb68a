"""Autonomous hourly operation (``alm-sheet run``): every hour fetch → forecast → estimate →
solve → push → log, unattended.

One step, at the start of hour ``h`` (aligned to the ISO's clock hour in its time zone):

1. **prices** — the newest published prices: the real-time price of the hour just cleared
   (``h−1``) and the day-ahead prices of today and, from ``da_publish_hour`` on, tomorrow. Only
   what is published by ``now`` is used (RT of an hour once it has ended, tomorrow's DA after
   the publish hour), so a simulated day sees what a live one would. A failed download
   falls back to the prices fetched earlier (kept in the log) and the last window's forecast,
   and says so.
2. **forecast** — the window ``h..h+H−1``: hour 0 at the RT price just cleared (else its DA
   price), later hours at their DA price where published, otherwise the DA price of the same
   hour on the last day known (the rule of :mod:`alm_sheet.mpc`); outdoor temperature from a
   weather file, a constant, or the settings workbook's ``t_out_f`` column.
3. **state** — the room temperature: the board reports none, so it is the model's prediction
   from the previous hour (Eq. 1 with the power the AC was estimated to run).
4. **solve** — the window LP of :func:`alm_sheet.plan.solve_power` (the one formulation). A
   failed solve keeps the previous plan (shifted to this hour).
5. **push** — the plan's levels to the board (:meth:`BoardClient.push_schedule`: login, clock
   sync, load, read back, optimized mode). An unreachable board is retried with backoff
   (``backoff_s``), then reported; the board's own fail-safe takes over (it runs the last
   plan until its link timeout, then hands the AC back to its thermostat).
6. **log** — one row in the SQLite log (:mod:`alm_sheet.runlog`).

Accounting: ``cost_hour_usd`` = price used for the hour × energy the board delivers for the
level it ran (``energy_board_kwh``: the level acknowledged, else its last plan's, min on/off times
included, with the output mode and minimum times the board reports in its STATUS, the settings'
only when it did not answer; :mod:`alm_sheet.actuation`) / 1000; in its fail-safe the thermostat's estimate. An hour
the service was not running at all (a ``missed`` row) has no cost and no discomfort (NULL:
unknown, not 0); "so far" totals cover the hours run and say how many were missed. The
room-temperature estimate and the discomfort use the same power, ``power_est_kw``: what the board
delivers for the level sent, else for the level it is assumed to run (last plan, within its link
timeout), else the thermostat.

Clocks: :class:`RealClock` (wall clock; sleeps to the next hour boundary) and
:class:`SimClock` (starts at a given hour; jumps, or sleeps 1/``speed`` of the time).
"""

from .accounting import _estimate, _state, _thermostat_power, assumed_level, format_row
from .clock import HOUR, UTC, RealClock, SimClock, StepTime, day_position, hour_floor, next_step
from .config import RunConfig, RunSummary, StepFailedError, StepFailure, StepOutcome
from .inputs import FilePrices, IsoPrices, Outdoor, _only_published, published
from .loop import BOARD_MAX_HOURS, check_meta, missed_row, push_levels, run, run_step
from .window import Window, build_window, solve_window

__all__ = [
    "BOARD_MAX_HOURS", "FilePrices", "HOUR", "IsoPrices", "Outdoor", "RealClock", "RunConfig", "RunSummary",
    "SimClock", "StepFailedError", "StepFailure", "StepOutcome", "StepTime", "UTC", "Window", "assumed_level",
    "build_window", "check_meta", "day_position", "format_row", "hour_floor", "missed_row", "next_step",
    "published", "push_levels", "run", "run_step", "solve_window",
]
