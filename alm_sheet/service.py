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

Accounting: ``cost_hour_usd`` = price used for the hour × power of the level the board
acknowledged / 1000 (nothing acknowledged: 0 — the service sent nothing that hour). An hour
the service was not running at all (a ``missed`` row) has no cost and no discomfort (NULL:
unknown, not 0); "so far" totals cover the hours run and say how many were missed. The
room-temperature estimate and the discomfort use ``power_est_kw``: the level sent, else the
level the board is assumed to run (last plan, within its link timeout), else the thermostat.

Clocks: :class:`RealClock` (wall clock; sleeps to the next hour boundary) and
:class:`SimClock` (starts at a given hour; jumps, or sleeps 1/``speed`` of the time).
"""

from __future__ import annotations

import bisect
import datetime as dt
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from .errors import AlmSheetError, InfeasibleError, InputError
from .levels import level_to_power_kw, power_to_level
from .plan import hourly_cost, solve_power
from .runlog import RunLog, hour_key, settings_json, so_far_text
from .settings import Settings
from .thermal import discomfort_f_h, next_temperature_f, power_to_reach_kw

UTC = dt.timezone.utc
HOUR = dt.timedelta(hours=1)
BOARD_MAX_HOURS = 48


def hour_floor(when: dt.datetime) -> dt.datetime:
    """Start of the clock hour containing ``when`` (aware, UTC). The ISO zones have whole-hour
    UTC offsets, so their local hour boundaries are these instants (also across DST)."""
    return when.astimezone(UTC).replace(minute=0, second=0, microsecond=0)


def day_position(hour: dt.datetime, tz):
    """(index, hours in the day) of the hour starting at ``hour`` in ``tz``'s local day: the
    index counts the hours since local midnight, so a spring-forward day runs 0..22 and a
    fall-back day 0..24 (its two 01:00 hours are 1 and 2)."""
    day = hour.astimezone(tz).date()
    # Aware datetimes of one zone subtract as wall-clock times: compare them in UTC.
    midnight = dt.datetime.combine(day, dt.time(), tzinfo=tz).astimezone(UTC)
    next_midnight = dt.datetime.combine(day + dt.timedelta(days=1), dt.time(), tzinfo=tz).astimezone(UTC)
    return (hour_floor(hour) - midnight) // HOUR, (next_midnight - midnight) // HOUR


@dataclass(frozen=True)
class StepTime:
    """The next hourly step: the hour it runs and when it is due (both UTC: aware datetimes of
    one local zone compare and subtract as wall-clock times, wrong across a DST change)."""

    hour: dt.datetime  # start of the hour the step runs (UTC)
    due: dt.datetime  # when to run it: ``now`` when that hour is not logged yet, else its start (UTC)
    index: int  # hours since local midnight (0..22, 0..23 or 0..24)
    hours_in_day: int  # 23 (spring forward), 24, or 25 (fall back)
    tz: object

    @property
    def hour_local(self) -> dt.datetime:
        return self.hour.astimezone(self.tz)


def next_step(now: dt.datetime, tz, last_logged: Optional[dt.datetime] = None) -> StepTime:
    """The step to run at ``now`` (aware): the current hour if it has no row yet, otherwise
    the hour after the last logged one, due at its boundary. Pure: no clock is read."""
    now = now.astimezone(UTC)
    current = hour_floor(now)
    hour = current if last_logged is None or current > last_logged else hour_floor(last_logged) + HOUR
    index, n = day_position(hour, tz)
    return StepTime(hour, max(now, hour), index, n, tz)


# ------------------------------------------------------------------------------- clocks

class RealClock:
    """The wall clock in the ISO's time zone."""

    name = "real"

    def __init__(self, tz):
        self.tz = tz

    def now(self) -> dt.datetime:
        return dt.datetime.now(self.tz)

    def wait_until(self, when: dt.datetime, stop: threading.Event) -> bool:
        """Sleep until ``when``; False when ``stop`` was set first."""
        while True:
            left = (when - dt.datetime.now(UTC)).total_seconds()
            if left <= 0:
                return not stop.is_set()
            # Wake at least every minute: a suspended laptop or a clock step must not oversleep.
            if stop.wait(min(left, 60.0)):
                return False

    def sleep(self, seconds: float, stop: threading.Event) -> bool:
        return not stop.wait(max(0.0, seconds))


class SimClock:
    """Simulated time: starts at ``start``; waiting jumps ahead (``speed`` None) or sleeps
    1/``speed`` of the simulated span (``speed`` 3600: an hour per second)."""

    name = "sim"

    def __init__(self, start: dt.datetime, tz, speed: Optional[float] = None):
        if start.tzinfo is None:
            start = start.replace(tzinfo=tz)
        # Kept in UTC: local times of one zone compare as wall-clock times (the two 01:00 of a
        # fall-back day would be equal, and the clock would never pass the second).
        self._now = start.astimezone(UTC)
        self.tz = tz
        self.speed = speed

    def now(self) -> dt.datetime:
        return self._now.astimezone(self.tz)

    def wait_until(self, when: dt.datetime, stop: threading.Event) -> bool:
        when = when.astimezone(UTC)
        if when > self._now:
            if self.speed:
                if stop.wait((when - self._now).total_seconds() / self.speed):
                    return False
            elif stop.is_set():
                return False
            self._now = when
        return not stop.is_set()

    def sleep(self, seconds: float, stop: threading.Event) -> bool:
        return self.wait_until(self._now + dt.timedelta(seconds=seconds), stop)


# ------------------------------------------------------------------------------- inputs

def published(market: str, hour: dt.datetime, now: dt.datetime, tz, da_publish_hour: Optional[int]) -> bool:
    """Is the price of ``hour`` in ``market`` public at ``now``? RT once the hour has ended;
    DA for today and earlier, and for tomorrow from ``da_publish_hour`` (None: always)."""
    if market == "RT":
        return hour + HOUR <= now
    if da_publish_hour is None:
        return True
    day = hour.astimezone(tz).date()
    local = now.astimezone(tz)
    return day <= local.date() or (day == local.date() + dt.timedelta(days=1) and local.hour >= da_publish_hour)


class IsoPrices:
    """Prices from an ISO through :func:`alm_sheet.prices.get_prices` (with its cache)."""

    def __init__(self, iso, location, da_publish_hour=14, offline=False):
        from .prices.fetch import source_module

        self.module = source_module(iso)
        self.iso = self.module.NAME
        self.location = location
        self.tz = self.module.TIMEZONE
        self.da_publish_hour = da_publish_hour
        self.offline = offline

    def describe(self):
        return f"{self.module.LABEL} {self.location}"

    def fetch(self, now: dt.datetime):
        """{market: {aware hour: $/MWh}} of what is published at ``now``; PriceSourceError on
        a failed download. Today's RT is downloaded again every hour (it grows)."""
        from .prices import get_prices

        local = now.astimezone(self.tz)
        today = local.date()
        out = {"DA": {}, "RT": {}}
        days = [today]
        if self.da_publish_hour is None or local.hour >= self.da_publish_hour:
            days.append(today + dt.timedelta(days=1))
        for day in days:
            table = get_prices(self.iso, self.location, day, markets=("DA",), offline=self.offline)
            out["DA"].update(dict(zip(*table.series("DA", self.location))))
        rt_day = (now - HOUR).astimezone(self.tz).date()  # the day of the hour just cleared
        table = get_prices(self.iso, self.location, rt_day, markets=("RT",), partial=True,
                           refresh=not self.offline, offline=self.offline)
        out["RT"].update(dict(zip(*table.series("RT", self.location))))
        return _only_published(out, now, self.tz, self.da_publish_hour)


class FilePrices:
    """Prices from a local tidy CSV (DA and RT rows), read again only when the file changes
    (its size, modification time or inode: a season file is megabytes, a step every hour).
    Each step takes the hours from a week before to a day after its window: the log keeps
    what it needs (fallback, settling), not the whole season every hour."""

    LOOKBACK = dt.timedelta(days=7)

    def __init__(self, path, location, tz, da_publish_hour=14, horizon_h=24):
        self.path = Path(path)
        self.location = location
        self.tz = tz
        self.da_publish_hour = da_publish_hour
        self.horizon_h = horizon_h
        self.iso = "file"
        self.reads = 0  # times the file was parsed
        self._stamp = None
        self._series = None
        self._hours = {}  # market: sorted UTC hours
        self._days = []  # sorted local dates with any price

    def describe(self):
        return f"{self.path.name} {self.location}"

    def series(self):
        """{market: {UTC hour: $/MWh}} of the whole file (parsed again only when it changed)."""
        from .prices import read_prices

        try:
            st = self.path.stat()
            stamp = (st.st_mtime_ns, st.st_size, st.st_ino)
        except OSError:
            stamp = None  # let read_prices name the problem
        if stamp is None or stamp != self._stamp:
            table = read_prices(self.path, location=self.location)
            self.reads += 1
            out = {}
            for market in ("DA", "RT"):
                out[market] = {}
                if market in table.markets():
                    out[market] = {hour_floor(h): float(p) for h, p in zip(*table.series(market, self.location))
                                   if np.isfinite(p)}
            self._hours = {m: sorted(v) for m, v in out.items()}
            self._days = sorted({h.astimezone(self.tz).date() for v in out.values() for h in v})
            self._series, self._stamp = out, stamp
        return self._series

    def stale(self, now: dt.datetime) -> Optional[str]:
        """Why the file cannot price the window starting at ``now`` (no price on any of its
        local days, from the hour just cleared to the window's end), or None."""
        self.series()
        hour = hour_floor(now)
        first_day = (hour - HOUR).astimezone(self.tz).date()
        last_day = (hour + (self.horizon_h - 1) * HOUR).astimezone(self.tz).date()
        days = self._days
        i = bisect.bisect_left(days, first_day)
        if i < len(days) and days[i] <= last_day:
            return None
        span = f"it has {days[0]} to {days[-1]}" if days else "it has no price"
        replay = f" {days[0]}T01:00" if days else " DATE"
        return (f"no {self.location} price for {first_day}..{last_day} ({self.tz}); {span}: plans would rest "
                f"on old prices. Give a current file, or replay it with --clock sim --start{replay}")

    def fetch(self, now: dt.datetime):
        from .prices import PriceSourceError

        problem = self.stale(now)
        if problem:
            raise PriceSourceError(f"{self.path}: {problem}")
        series = self.series()
        hour = hour_floor(now)
        lo, hi = hour - self.LOOKBACK, hour + (self.horizon_h + 24) * HOUR
        near = {}
        for market, hours in self._hours.items():
            keep = hours[bisect.bisect_left(hours, lo):bisect.bisect_left(hours, hi)]
            near[market] = {h: series[market][h] for h in keep}
        return _only_published(near, now, self.tz, self.da_publish_hour)


def _only_published(prices, now, tz, da_publish_hour):
    return {m: {hour_floor(h): float(p) for h, p in series.items()
                if np.isfinite(p) and published(m, hour_floor(h), now, tz, da_publish_hour)}
            for m, series in prices.items()}


class Outdoor:
    """Outdoor temperature of an hour: a weather series (by hour; a missing hour repeats the
    same hour of the last day before it that the series has, or of its first day when the
    series starts later), else a per-hour profile of the settings workbook (its date-times,
    else its hour of day), else a constant."""

    def __init__(self, tz, constant_f=None, weather=None, profile=None, profile_hod=None, label=""):
        self.tz = tz
        self.constant_f = constant_f
        self.weather = {hour_floor(h): float(t) for h, t in zip(weather.hour_start, weather.temp_f)} \
            if weather is not None else {}
        # Hours of the series by their hour of the (UTC) day, sorted: a missing hour is found by bisection.
        self._hours = sorted(self.weather)
        self._by_hod = {}
        for h in self._hours:
            self._by_hod.setdefault(h.hour, []).append(h)
        self.profile = profile or {}
        self.profile_hod = profile_hod or {}
        self.label = label
        if constant_f is None and not self.weather and not self.profile and not self.profile_hod:
            raise InputError("no outdoor temperature: give --t-out F or --weather FILE, or fill the t_out_f "
                             "column of the settings workbook", where="--t-out")

    def at(self, hour: dt.datetime) -> float:
        """°F at the hour starting at ``hour`` (aware)."""
        hour = hour_floor(hour)
        if self.weather:
            if hour in self.weather:
                return self.weather[hour]
            # 24 h apart in UTC is the same sun time, also across a DST change; a series that
            # never has this hour of the day gives its last hour before (its first, if none).
            same = self._by_hod.get(hour.hour) or self._hours
            i = bisect.bisect_left(same, hour)
            return self.weather[same[i - 1] if i > 0 else same[0]]
        if self.constant_f is not None:
            return float(self.constant_f)
        local = hour.astimezone(self.tz).replace(tzinfo=None)
        if local in self.profile:
            return self.profile[local]
        if local.hour in self.profile_hod:
            return self.profile_hod[local.hour]
        values = list(self.profile_hod.values()) or list(self.profile.values())
        return float(np.mean(values))


# ------------------------------------------------------------------------------- config

@dataclass
class RunConfig:
    settings: Settings
    prices: object  # IsoPrices | FilePrices
    outdoor: Outdoor
    port: str
    log_path: Path
    code: int = 1234
    horizon_h: int = 24
    solver: str = "auto"  # auto: HiGHS for LPs, CBC for part-load MILPs
    board_timeout_s: float = 0.3
    board_retries: int = 4
    backoff_s: tuple = (10.0, 30.0, 90.0)  # waits between push attempts within one hour (clock seconds)
    board_client: Callable = None  # BoardClient-like factory (port) -> context manager
    say: Callable[[str], None] = print
    # The model's heat gain g by local hour of day (24 values, °F); None: settings.heat_gain_f.
    heat_gain_profile_f: Optional[tuple] = None

    def heat_gain_f(self, hours) -> Optional[np.ndarray]:
        """g (°F) of each hour starting at ``hours`` (aware), or None: the settings' constant."""
        if self.heat_gain_profile_f is None:
            return None
        return np.array([self.heat_gain_profile_f[h.astimezone(self.tz).hour] for h in hours], dtype=float)

    @property
    def tz(self):
        return self.prices.tz

    @property
    def backend(self):
        if self.solver != "auto":
            return self.solver
        return "cbc" if self.settings.min_part_load > 0 else "highs"


@dataclass
class Window:
    hours: list
    price: np.ndarray
    forecast: np.ndarray  # bool per hour
    t_out: np.ndarray
    price_source: str  # of hour 0
    price_da_now: Optional[float]


def build_window(hour, horizon_h, da: dict, rt: dict, outdoor: Outdoor, previous: Optional[dict]):
    """The window's prices ($/MWh), forecast flags and outdoor temperatures, or None for the
    prices when some hour has no price at all (nothing fetched, no earlier window)."""
    hours = [hour + k * HOUR for k in range(horizon_h)]
    prev = {}
    if previous and previous.get("window_prices"):
        start = dt.datetime.fromisoformat(previous["plan_made_utc"]).astimezone(UTC)
        prev = {start + j * HOUR: p for j, p in enumerate(previous["window_prices"]) if p is not None}
    known_da = sorted(da)
    last_da = known_da[-1] if known_da else None
    price = np.full(horizon_h, np.nan)
    forecast = np.zeros(horizon_h, dtype=bool)
    source = ""
    by_local = None  # {(local date, local hour): UTC hour} of the DA hours, built when needed
    for k, h in enumerate(hours):
        if k == 0 and (h - HOUR) in rt:
            price[k], source = rt[h - HOUR], "RT just cleared"
            continue
        if h in da:
            price[k] = da[h]
            source = source or "DA"
            continue
        # Same local clock hour of the last day whose DA is known (as in alm_sheet.mpc); by the
        # local calendar, not 24 h steps, which miss by an hour across a DST change.
        if last_da is not None and h > last_da:
            if by_local is None:
                by_local = {}
                for j in known_da:
                    local = j.astimezone(outdoor.tz)
                    by_local.setdefault((local.date(), local.hour), j)
            local = h.astimezone(outdoor.tz)
            m = (local.date() - last_da.astimezone(outdoor.tz).date()).days
            # The last day may lack this hour (not published that far, or 02:00 of a spring-forward
            # day): then the day before.
            j = next((by_local[key] for key in ((local.date() - dt.timedelta(days=d), local.hour) for d in (m, m + 1))
                      if key in by_local), None)
            if j is not None:
                price[k], forecast[k] = da[j], True
                source = source or "forecast (DA of the same hour, last day known)"
                continue
        if h in prev:
            price[k], forecast[k] = prev[h], True
            source = source or "last forecast"
    t_out = np.array([outdoor.at(h) for h in hours])
    ok = bool(np.isfinite(price).all())
    return Window(hours, price if ok else None, forecast, t_out, source, da.get(hour))


# ------------------------------------------------------------------------------- one step

@dataclass(frozen=True)
class StepFailure:
    """Why a step pushed no plan: the exit code of a one-shot run (5 price source or board
    link, 6 wrong activation code, 4 solver) and a one-line message."""

    exit_code: int
    message: str


@dataclass
class StepOutcome:
    row: dict
    events: list = field(default_factory=list)
    failure: Optional[StepFailure] = None  # None: the board acknowledged this hour's plan


class StepFailedError(AlmSheetError):
    """The (last) step of ``run --once`` / ``--steps`` pushed no plan, or the first step met a
    wrong activation code; ``exit_code`` is the failure's."""

    def __init__(self, message, exit_code):
        self.exit_code = exit_code
        super().__init__(message)


@dataclass
class RunSummary:
    """What :func:`run` did: hours logged (steps and missed rows), steps run, the last step's
    failure (None: its plan was acknowledged) and whether a wrong activation code stopped it."""

    hours: int = 0
    steps: int = 0
    last_failure: Optional[StepFailure] = None
    wrong_code: bool = False
    reason: str = "done"  # "done", "stop requested" (hours were left) or "wrong activation code"
    hours_left: Optional[int] = None  # of a bounded run (``until``) when it stopped

    @property
    def interrupted(self) -> bool:
        """Stopped (SIGTERM/Ctrl-C) with hours of the run left to do."""
        return self.reason == "stop requested"


def _thermostat_power(settings: Settings, temp_f, t_out_f, heat_gain_f=None):
    """What the AC's own thermostat runs for one hour (the board's fail-safe)."""
    want = power_to_reach_kw(temp_f, settings.t_set_f, t_out_f, settings.epsilon, settings.gamma_f_per_kw,
                             **settings.drive(heat_gain_f))
    return float(min(max(want, settings.p_min_kw), settings.p_max_kw))


def assumed_level(last_acked: Optional[dict], hour: dt.datetime):
    """The level the board runs at ``hour`` on its own: the last acknowledged plan, as long as
    its link timeout has not fired (no contact since that push) and the plan reaches the hour."""
    if not last_acked or not last_acked.get("plan_levels"):
        return None
    made = dt.datetime.fromisoformat(last_acked["hour_utc"]).astimezone(UTC)
    idle = hour - made
    timeout = dt.timedelta(minutes=last_acked.get("board_timeout_min") or 90)
    j = int(idle / HOUR)
    if idle >= timeout or j >= len(last_acked["plan_levels"]):
        return None
    return int(last_acked["plan_levels"][j])


def _state(cfg: RunConfig, log: RunLog):
    last = log.last_row()
    s = cfg.settings
    if last is None:
        return float(s.t_initial_f), s.p_initial_kw, 0.0, 0.0, last
    return (float(last["temp_end_f"]), last["power_est_kw"], float(last["cost_so_far_usd"] or 0.0),
            float(last["discomfort_so_far_f_h"] or 0.0), last)


def _estimate(cfg, hour, temp0, t_out, level_sent, last_acked, events):
    """(power estimate kW, basis, temp at end)."""
    s = cfg.settings
    gain = cfg.heat_gain_f([hour])
    gain = None if gain is None else float(gain[0])
    if level_sent is not None:
        p, basis = float(level_to_power_kw(level_sent, s.p_max_kw)), "level sent"
    else:
        lvl = assumed_level(last_acked, hour)
        if lvl is not None:
            p, basis = float(level_to_power_kw(lvl, s.p_max_kw)), f"board on its last plan (level {lvl})"
        else:
            p, basis = _thermostat_power(s, temp0, t_out, gain), "thermostat (board in its fail-safe)"
    return p, basis, float(next_temperature_f(temp0, t_out, p, s.epsilon, s.gamma_f_per_kw, **s.drive(gain)))


def solve_window(cfg: RunConfig, window: Window, temp0, p_prev, events):
    """(power_kw, objective) of the window, or None when solving failed (reported in events)."""
    s = cfg.settings
    cmin = np.full(len(window.hours), s.comfort_min_f)
    cmax = np.full(len(window.hours), s.comfort_max_f)
    gain = cfg.heat_gain_f(window.hours)
    try:
        power, sol = solve_power(s, window.price, window.t_out, cmin, cmax, cfg.backend, temp0, p_prev,
                                 heat_gain_f=gain)
        return power, float(sol.objective)
    except InfeasibleError:
        events.append(("solver", f"the comfort zone cannot be kept from {temp0:.2f} °F (comfort_mode 'hard'); "
                                 "planned with the soft zone instead"))
        try:
            power, sol = solve_power(s.with_values(comfort_mode="soft"), window.price, window.t_out, cmin, cmax,
                                     cfg.backend, temp0, p_prev, heat_gain_f=gain)
            return power, float(sol.objective)
        except Exception as exc:  # noqa: BLE001 - any solver failure keeps the previous plan
            events.append(("solver", f"solver failed: {exc}; keeping the previous plan"))
    except Exception as exc:  # noqa: BLE001 - the service must keep running whatever the solver does
        events.append(("solver", f"solver failed ({type(exc).__name__}: {exc}); keeping the previous plan"))
    return None


def push_levels(cfg: RunConfig, levels, hour: dt.datetime, clock, stop, events):
    """Push with retries and backoff; returns (board Status, None) or (None, StepFailure) with
    the failure reported in ``events``."""
    from .board.client import BoardClient, BoardError, WrongCodeError

    factory = cfg.board_client or (lambda port: BoardClient(port, timeout=cfg.board_timeout_s,
                                                            retries=cfg.board_retries))
    local = hour.astimezone(cfg.tz)
    errors = []
    waits = (0.0,) + tuple(cfg.backoff_s)
    for attempt, wait in enumerate(waits):
        if wait and not clock.sleep(wait, stop):
            errors.append("stopped before the next retry")
            break
        # Later attempts happen later in the hour: sync the board to the time it really is.
        now_local = max(clock.now().astimezone(UTC), hour).astimezone(cfg.tz).replace(tzinfo=None)
        try:
            with factory(cfg.port) as board:
                return board.push_schedule(levels, start_hour=local.hour, code=cfg.code, now=now_local), None
        except WrongCodeError as exc:
            # Not retried: the board locks out after repeated wrong codes. A configuration error.
            message = (f"wrong activation code ({exc}); not retried, it would lock the board out: "
                       "check --code or $ALM_SHEET_BOARD_CODE")
            events.append(("board", message))
            return None, StepFailure(WrongCodeError.exit_code, message)
        except BoardError as exc:
            errors.append(str(exc))
    tries = len(errors) - (1 if errors and errors[-1].startswith("stopped") else 0)
    message = f"board unreachable after {tries} attempt(s): {errors[-1] if errors else '?'}"
    events.append(("board", f"{message}; its fail-safe runs the last plan until the link timeout, then the AC's "
                            "thermostat"))
    return None, StepFailure(BoardError.exit_code, message)


def run_step(cfg: RunConfig, log: RunLog, hour: dt.datetime, clock, stop: threading.Event) -> StepOutcome:
    """One hour: fetch → forecast → estimate → solve → push → log row."""
    s = cfg.settings
    events = []
    # 1. prices
    try:
        fetched = cfg.prices.fetch(clock.now())
        for market, series in fetched.items():
            log.store_prices(market, series, source=cfg.prices.iso)
        price_failed = None
    except AlmSheetError as exc:
        price_failed = exc
        what = "price file unusable" if isinstance(cfg.prices, FilePrices) else "price download failed"
        events.append(("price", f"{what}: {exc}; using the prices fetched before and the last forecast"))
    da, rt = log.prices("DA"), log.prices("RT")
    temp0, p_prev, cost0, disc0, last = _state(cfg, log)
    previous_plan = log.last_planned_row()
    last_acked = log.last_acked_row()
    # 2. forecast
    window = build_window(hour, cfg.horizon_h, da, rt, cfg.outdoor, previous_plan)
    # 4. solve (3. the state estimate is temp0: the model's prediction from the last row)
    plan_power = plan_levels = None
    objective = None
    plan_made = hour
    if window.price is None:
        events.append(("price", "no price for some hour of the window (nothing fetched yet); "
                                "keeping the previous plan"))
        solved = None
    else:
        solved = solve_window(cfg, window, temp0, p_prev, events)
    if solved is not None:
        plan_power, objective = solved
        plan_levels = [int(v) for v in power_to_level(plan_power, s.p_max_kw)]
    elif previous_plan is not None:
        made = dt.datetime.fromisoformat(previous_plan["plan_made_utc"]).astimezone(UTC)
        j = int((hour - made) / HOUR)
        if j < len(previous_plan["plan_levels"]):
            plan_levels = previous_plan["plan_levels"][j:]
            plan_power = previous_plan["plan_power_kw"][j:]
            plan_made = made
    # 5. push
    status = failure = None
    if plan_levels:
        status, failure = push_levels(cfg, plan_levels[:BOARD_MAX_HOURS], hour, clock, stop, events)
    else:
        events.append(("plan", "no plan to push: the board stays on its fail-safe"))
        if window.price is None:
            failure = StepFailure(getattr(price_failed, "exit_code", 5), "no plan to push: "
                                  + (str(price_failed) if price_failed else "no price for some hour of the window"))
        else:
            failure = StepFailure(4, "no plan to push: the solver failed and there is no earlier plan")
    level_sent = int(status.level) if status is not None else None
    # 6. accounting
    t_out = float(window.t_out[0])
    p_est, basis, temp_end = _estimate(cfg, hour, temp0, t_out, level_sent, last_acked, events)
    keep = plan_made != hour
    kept_prices = previous_plan["window_prices"][int((hour - plan_made) / HOUR):] if keep else None
    if window.price is not None:
        price_used, price_source = float(window.price[0]), window.price_source
    elif kept_prices:
        price_used, price_source = float(kept_prices[0]), "last forecast"
    else:
        price_used, price_source = da.get(hour), ("DA" if hour in da else None)
    if price_failed and price_source:
        price_source += " (cached)"
    power_sent = float(level_to_power_kw(level_sent, s.p_max_kw)) if level_sent is not None else None
    cost_hour = float(hourly_cost(price_used, power_sent)) if (power_sent is not None and price_used is not None) \
        else 0.0
    disc = float(discomfort_f_h(temp_end, s.comfort_min_f, s.comfort_max_f))
    disc = 0.0 if disc < 1e-6 else disc
    row = {
        "hour_utc": hour_key(hour),
        "hour_local": hour.astimezone(cfg.tz).isoformat(),
        "kind": "step",
        "price_used_per_mwh": price_used,
        "price_source": price_source,
        "price_da_per_mwh": window.price_da_now,
        "rt_settled_per_mwh": rt.get(hour),
        "window_forecast_h": int(window.forecast.sum()) if window.price is not None else None,
        "t_out_f": t_out,
        "temp_start_f": temp0,
        "temp_end_f": temp_end,
        "plan_made_utc": hour_key(plan_made) if plan_levels else None,
        "objective_usd": objective,
        "level_planned": plan_levels[0] if plan_levels else None,
        "level_sent": level_sent,
        "power_sent_kw": power_sent,
        "power_est_kw": p_est,
        "power_basis": basis,
        "board_ack": ("ack" if status is not None else "no ack") if plan_levels else "nothing to send",
        "board_level": int(status.output_level) if status is not None else None,
        "board_mode": status.mode if status is not None else None,
        "board_timeout_min": int(status.timeout_min) if status is not None else None,
        "cost_hour_usd": cost_hour,
        "cost_so_far_usd": cost0 + cost_hour,
        "discomfort_hour_f_h": disc,
        "discomfort_so_far_f_h": disc0 + disc,
        "events": "; ".join(f"{k}: {m}" for k, m in events) or None,
        # A kept plan stores the rest of the plan and prices it was made with, from this hour.
        "plan_levels": plan_levels or None,
        "plan_power_kw": [float(v) for v in plan_power] if plan_power is not None else None,
        "window_prices": kept_prices if keep else [float(v) for v in window.price] if window.price is not None
        else None,
        "window_forecast": None if keep or window.price is None else [bool(v) for v in window.forecast],
    }
    return StepOutcome(row, events, failure)


def missed_row(cfg: RunConfig, log: RunLog, hour: dt.datetime) -> StepOutcome:
    """A row for an hour the service was not running: what the board did on its own. Its cost
    and discomfort are unknown (NULL): nothing says what the AC really drew."""
    temp0, _, cost0, disc0, _ = _state(cfg, log)
    last_acked = log.last_acked_row()
    t_out = cfg.outdoor.at(hour)
    p_est, basis, temp_end = _estimate(cfg, hour, temp0, t_out, None, last_acked, [])
    da = log.prices("DA")
    rt = log.prices("RT")
    message = f"the service was not running at this hour; estimate: {basis}"
    row = {
        "hour_utc": hour_key(hour), "hour_local": hour.astimezone(cfg.tz).isoformat(), "kind": "missed",
        "price_used_per_mwh": da.get(hour), "price_source": "DA" if hour in da else None,
        "price_da_per_mwh": da.get(hour), "rt_settled_per_mwh": rt.get(hour), "t_out_f": t_out,
        "temp_start_f": temp0, "temp_end_f": temp_end, "power_est_kw": p_est, "power_basis": basis,
        # Unknown, not 0: the "so far" totals stay those of the hours run (they say how many were missed).
        "board_ack": "not run", "cost_hour_usd": None, "cost_so_far_usd": cost0, "discomfort_hour_f_h": None,
        "discomfort_so_far_f_h": disc0, "events": f"missed: {message} (cost and discomfort unknown)",
    }
    return StepOutcome(row, [("missed", message)])


def format_row(row: dict, tz=None, counts=None) -> str:
    """One readable log line per hour (on a DST change day, which hour of how many);
    ``counts`` = (hours run, hours missed) so far, for the cost total."""
    local = dt.datetime.fromisoformat(row["hour_local"])
    price = row["price_used_per_mwh"]
    when = local.isoformat(" ", "minutes")
    if tz is not None:
        index, n = day_position(local, tz)
        if n != 24:
            when += f" (hour {index} of a {n}-hour day)"
    parts = [when,
             f"price {price:.2f} $/MWh ({row['price_source']})" if price is not None else "price -"]
    if row["kind"] == "missed":
        parts.append("MISSED (service not running)")
    else:
        levels = row.get("plan_levels") or []
        parts.append(f"plan {','.join(str(v) for v in levels[:12])}{'…' if len(levels) > 12 else ''}"
                     if levels else "no plan")
        parts.append(f"sent level {row['level_sent']} (board {row['board_mode']})" if row["level_sent"] is not None
                     else f"not sent ({row['board_ack']})")
    parts.append(f"room {row['temp_end_f']:.2f} °F")
    parts.append(so_far_text(row["cost_so_far_usd"], *counts) if counts is not None
                 else f"cost so far ${row['cost_so_far_usd']:.4f}")
    parts.append(f"discomfort {row['discomfort_so_far_f_h']:.2f} °F·h")
    line = "  ".join(parts)
    if row.get("events"):
        line += f"  [{row['events']}]"
    return line


# ------------------------------------------------------------------------------- the loop

def check_meta(cfg: RunConfig, log: RunLog, clock_name: str):
    """A log belongs to one ISO and location; settings changes are recorded as an event."""
    meta = log.meta()
    iso = cfg.prices.iso
    loc = cfg.prices.location
    if "iso" in meta and (meta["iso"], meta["location"]) != (iso, loc):
        raise InputError(f"this log was written for {meta['iso']} {meta['location']}, not {iso} {loc}; "
                         "use another --log", where=str(log.path))
    new = settings_json(cfg.settings)
    if cfg.heat_gain_profile_f is not None:  # part of the model: a changed profile is a settings change
        import json

        new = json.dumps({**json.loads(new), "heat_gain_profile_f": [float(v) for v in cfg.heat_gain_profile_f]},
                         sort_keys=True)
    changed = "settings" in meta and meta["settings"] != new
    log.set_meta(iso=iso, location=loc, port=cfg.port, horizon_h=cfg.horizon_h,
                 da_publish_hour=getattr(cfg.prices, "da_publish_hour", None), settings=new,
                 solver=cfg.backend, clock=clock_name)
    return changed


def run(cfg: RunConfig, clock, until: Optional[dt.datetime] = None, once: bool = False,
        stop: Optional[threading.Event] = None) -> RunSummary:
    """Run hourly steps until ``stop`` is set (SIGTERM/Ctrl-C), ``until`` (exclusive hour) is
    reached, or — with ``once`` — after one step. A wrong activation code on the first step
    stops at once (a configuration error; retrying every hour would lock the board out);
    every other failure is logged and the next hour runs."""
    stop = stop or threading.Event()
    say = cfg.say
    summary = RunSummary()
    with RunLog.open(cfg.log_path) as log:
        if check_meta(cfg, log, clock.name):
            log.add_event("settings", "settings changed since the last run", hour_floor(clock.now()))
        resumed = log.last_hour()
        say(f"alm-sheet run: {cfg.prices.describe()} -> board {cfg.port}; log {cfg.log_path}"
            + (f" (resuming after {resumed.astimezone(cfg.tz):%Y-%m-%d %H:%M %Z})" if resumed else ""))
        log.add_event("start", f"service started ({clock.name} clock)", hour_floor(clock.now()))
        reason = None
        while not stop.is_set():
            now = clock.now().astimezone(UTC)
            last = log.last_hour()
            step = next_step(now, cfg.tz, last)
            hour = step.hour
            if until is not None and hour >= until:
                break
            if step.due > now:  # this hour is logged already
                if once:
                    say(f"hour {hour_floor(now).astimezone(cfg.tz):%Y-%m-%d %H:%M %Z} is already logged; "
                        "nothing to do")
                    break
                if not clock.wait_until(step.due, stop):
                    break
                continue
            if last is not None and hour > last + HOUR:
                gap = last + HOUR
                while gap < hour:
                    out = missed_row(cfg, log, gap)
                    if log.append(out.row, out.events):
                        say(format_row(out.row, cfg.tz, log.counts()))
                        summary.hours += 1
                    gap += HOUR
            out = run_step(cfg, log, hour, clock, stop)
            if log.append(out.row, out.events):
                say(format_row(out.row, cfg.tz, log.counts()))
                summary.hours += 1
            summary.steps += 1
            summary.last_failure = out.failure
            if summary.steps == 1 and out.failure is not None and out.failure.exit_code == 6:
                summary.wrong_code = True
                reason = "wrong activation code"
                break
            if once:
                break
        if reason is None and stop.is_set() and not (once and summary.steps):
            # A stop during the last step of a bounded run left nothing to do: that run is done.
            left = None if until is None else max(0, (until - next_step(clock.now(), cfg.tz, log.last_hour()).hour)
                                                  // HOUR)
            summary.hours_left = left
            reason = "stop requested" if left is None or left > 0 else None
        reason = reason or "done"
        summary.reason = reason
        log.add_event("stop", f"service stopped ({reason}) after {summary.hours} hour(s)", hour_floor(clock.now()))
    say(f"alm-sheet run: stopped ({reason}); {summary.hours} hour(s) logged")
    return summary
