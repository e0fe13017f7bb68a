"""Sub-commands `run` (the autonomous hourly service) and `run-report` (its log as a workbook)."""

from __future__ import annotations

import contextlib
import datetime as dt
import signal
import sys
import threading
from pathlib import Path

from ..errors import AlmSheetError, InputError
from ..solvers import SOLVER_CHOICES



def _publish_hour(text):
    if str(text).lower() in ("none", "all"):
        return None
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 23:
        raise InputError(f"DA publish hour must be 0..23 or 'none', got {text!r}", where="--da-publish-hour")
    return value


def _backoff(text):
    try:
        values = tuple(float(v) for v in str(text).split(",") if v.strip())
    except ValueError:
        values = (-1.0,)
    if any(v < 0 for v in values):
        raise InputError(f"--backoff {text!r}: expected comma-separated seconds >= 0, e.g. 10,30,90",
                         where="--backoff")
    return values


def register(subparsers):
    p = subparsers.add_parser(
        "run", help="run unattended: every hour fetch prices, re-solve the window, push the plan, log a row",
        description="Every hour (aligned to the ISO's hour): newest prices, outdoor temperature, room "
                    "temperature estimate, re-solve the window, push the plan to the board, one row in the "
                    "SQLite log. Failures are logged and never stop the service; SIGTERM/Ctrl-C stop it "
                    "between steps.")
    p.add_argument("--settings", required=True, metavar="BOOK.xlsx",
                   help="workbook with the AC and comfort settings (and optionally a t_out_f column)")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--iso", help="price source: ercot, isone, nyiso or caiso")
    src.add_argument("--prices", metavar="FILE.csv", help="tidy price CSV with DA and RT rows (re-read every hour)")
    p.add_argument("--location", required=True, help="price location, e.g. HB_HOUSTON")
    p.add_argument("--port", required=True, help="board port (anything serial.serial_for_url opens)")
    p.add_argument("--code", help="activation code (default $ALM_SHEET_BOARD_CODE, else 1234)")
    p.add_argument("--log", metavar="RUN.sqlite", help="run log (default: BOOK.run.sqlite beside the settings)")
    p.add_argument("--once", action="store_true", help="run one step (the current hour) and exit (cron/timers)")
    p.add_argument("--clock", choices=("real", "sim"), default="real", help="real (default) or simulated time")
    p.add_argument("--start", help="sim clock: first hour, ISO 8601 (local time of the ISO without an offset)")
    p.add_argument("--steps", type=int, help="stop after this many hours from the first (sim: from --start)")
    p.add_argument("--speed", type=float, default=0.0,
                   help="sim clock: simulated seconds per real second (3600: an hour per second); "
                        "0 (default): no waiting")
    p.add_argument("--tz", help="time zone of --prices (default: the settings workbook's timezone)")
    p.add_argument("--horizon", type=int, default=24, help="window length in hours (default 24)")
    p.add_argument("--da-publish-hour", type=_publish_hour, default=14, metavar="H|none",
                   help="local hour from which tomorrow's DA prices are published (default 14)")
    p.add_argument("--t-out", type=float, metavar="F", help="constant outdoor temperature, °F")
    p.add_argument("--weather", metavar="FILE.csv", help="tidy weather CSV (timestamp,station,temp_F) as forecast")
    p.add_argument("--station", help="weather station in --weather")
    p.add_argument("--solver", choices=SOLVER_CHOICES, default="auto",
                   help="auto (default): HiGHS for LPs, CBC for part-load MILPs")
    p.add_argument("--offline", action="store_true", help="prices from the cache only (no download)")
    p.add_argument("--backoff", type=_backoff, default=(10.0, 30.0, 90.0), metavar="S,S,...",
                   help="waits (clock seconds) between push attempts when the board does not answer "
                        "(default 10,30,90)")
    p.add_argument("--board-timeout", type=float, default=0.3,
                   help="seconds to wait for each board reply (default 0.3)")
    p.add_argument("--board-retries", type=int, default=4, help="resends of a frame without reply (default 4)")
    p.add_argument("--room-temp", metavar="FILE|CMD",
                   help="measured room temperature each hour: a tidy CSV a logger appends to (timestamp,temp_f; "
                        "the newest reading is used) or a command that prints °F (default: the board's sensor "
                        "when its status reports one, else the model's prediction)")
    p.add_argument("--room-max-age", type=float, default=30.0, metavar="MIN",
                   help="readings older than this many minutes are not used (default 30)")
    p.add_argument("--no-board-room", action="store_true",
                   help="do not read the board's room sensor (the model's prediction, or --room-temp)")
    from .mpc import add_adapt_options

    add_adapt_options(p, "re-estimate the room model online from the measured hours (recursive least squares; "
                         "every check in the log's adaptation table)")
    p.set_defaults(func=cmd_run)

    p = subparsers.add_parser("run-report", help="write the run log as a workbook with the MPC sheet's charts")
    p.add_argument("log", help="run log (.sqlite) written by alm-sheet run")
    p.add_argument("-o", "--output", required=True, help="workbook to write (.xlsx)")
    p.set_defaults(func=cmd_run_report)


def _parse_start(text, tz):
    try:
        when = dt.datetime.fromisoformat(str(text))
    except ValueError:
        raise InputError(f"--start {text!r} is not an ISO 8601 date-time (e.g. 2023-08-15T01:00)",
                         where="--start") from None
    if when.tzinfo is None:
        when = when.replace(tzinfo=tz)
    if (when.minute, when.second, when.microsecond) != (0, 0, 0):
        raise InputError(f"--start {text!r} is not at the start of an hour", where="--start")
    return when


def _outdoor(args, tz, store_path):
    from ..service import Outdoor
    from ..weather import read_weather

    if args.weather and args.t_out is not None:
        raise InputError("give either --t-out or --weather, not both", where="--t-out")
    if args.station and not args.weather:
        raise InputError("--station names a station of --weather FILE.csv; give --weather too", where="--station")
    weather = read_weather(args.weather, args.station) if args.weather else None
    profile, profile_hod = {}, {}
    if args.t_out is None and weather is None:
        from ..workbook import read_workbook

        try:
            _, hourly, _ = read_workbook(store_path)
        except InputError as exc:
            raise InputError(f"no outdoor temperature: give --t-out F or --weather FILE, or fill the hourly "
                             f"t_out_f column ({exc})", where="--t-out") from None
        for k, (h, t) in enumerate(zip(hourly.hour_start, hourly.t_out_f)):
            if isinstance(h, dt.datetime):
                profile[h] = float(t)
                profile_hod.setdefault(h.hour, float(t))
            else:
                profile_hod.setdefault(k % 24, float(t))
    return Outdoor(tz, constant_f=args.t_out, weather=weather, profile=profile, profile_hod=profile_hod)


class RunInterrupted(AlmSheetError):
    """A bounded run (``--steps``/``--once``, or Ctrl-C on any run) stopped by a signal with
    hours left: 128 + the signal's number (130 SIGINT, 143 SIGTERM), as a shell reports it."""

    def __init__(self, message, signum):
        self.exit_code = 128 + int(signum)
        super().__init__(message)


@contextlib.contextmanager
def _stop_on_signals(stop: threading.Event, say, received: list):
    """SIGTERM / Ctrl-C set ``stop`` (and append the signal to ``received``): the step in
    progress finishes, then the loop ends. A second Ctrl-C interrupts at once."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        if stop.is_set() and signum == signal.SIGINT:
            raise KeyboardInterrupt
        say(f"alm-sheet run: {signal.Signals(signum).name} received; stopping after this step")
        received.append(signal.Signals(signum))
        stop.set()

    old = {sig: signal.signal(sig, handler) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


def _check_location(iso, location):
    """A location the ISO does not know would log 'no price' every hour: refuse it now."""
    from ..prices import locations
    from ..prices.fetch import close_locations, source_module

    names = [name for name, _ in locations(iso)]
    if location in names:
        return
    close = close_locations(iso, location)  # the same suggestions as fetch --location
    hint = f"did you mean {' or '.join(close)}?" if close else f"e.g. {', '.join(names[:4])}"
    raise InputError(f"{location!r} is not one of the {source_module(iso).LABEL} locations; {hint} "
                     f"(all: 'alm-sheet locations --iso {iso}')", where="--location")


def cmd_run(args):
    from ..atomic import check_output
    from ..commands.board import _code
    from ..runlog import RunLog
    from ..service import (FilePrices, HOUR, IsoPrices, RealClock, RunConfig, SimClock, StepFailedError, hour_floor,
                           run)
    from ..sheetio import read_settings
    from ..workbook import _store

    settings_path = Path(args.settings)
    if not settings_path.is_file():
        raise InputError("no such file", where=str(settings_path))
    from ..backtest import read_heat_gain_profile

    store = _store(settings_path)
    settings, timezone, _location, _ = read_settings(store)
    gain_profile = read_heat_gain_profile(store, settings)  # g by hour of day, as the backtest applies it
    if not 1 <= args.horizon <= 48:
        raise InputError(f"horizon must be 1..48 hours (what the board holds), got {args.horizon}",
                         where="--horizon")
    if args.iso:
        prices = IsoPrices(args.iso, args.location, args.da_publish_hour, offline=args.offline)
        _check_location(args.iso, args.location)
    else:
        from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

        try:
            tz = ZoneInfo(args.tz or timezone)
        except (ZoneInfoNotFoundError, ValueError):
            raise InputError(f"unknown time zone {args.tz or timezone!r}", where="--tz") from None
        prices = FilePrices(args.prices, args.location, tz, args.da_publish_hour, horizon_h=args.horizon)
        prices.series()  # a bad file is an error now, not a failure every hour
    tz = prices.tz
    outdoor = _outdoor(args, tz, settings_path)  # bad weather input is an error before the log is touched
    log_path = Path(args.log) if args.log else settings_path.with_suffix(".run.sqlite")
    inputs = [settings_path] + [Path(f) for f in (args.prices, args.weather) if f]
    check_output(log_path, inputs=inputs, what="run log")
    if args.steps is not None and args.steps < 1:
        raise InputError(f"--steps must be at least 1, got {args.steps}", where="--steps")

    until = None
    if args.clock == "sim":
        if not args.start:
            raise InputError("the sim clock needs --start (the first simulated hour)", where="--start")
        start = _parse_start(args.start, tz)
        last = None
        if log_path.exists():  # resume after its last hour (a new log is created by the run only)
            with RunLog.open(log_path, create=False) as log:
                last = log.last_hour()
        begin = max(start, last + HOUR) if last is not None else start
        clock = SimClock(begin, tz, speed=args.speed or None)
        if args.steps:
            until = hour_floor(start) + args.steps * HOUR
    else:
        if args.start:
            raise InputError("--start is for the sim clock (add --clock sim)", where="--start")
        clock = RealClock(tz)
        if args.steps:
            until = hour_floor(clock.now()) + args.steps * HOUR
    if isinstance(prices, FilePrices):
        problem = prices.stale(clock.now())
        if problem:  # e.g. last season's file with the real clock: plans on years-old prices
            raise InputError(problem, where=args.prices)

    def say(line):
        print(line, flush=True)

    room = None
    if args.room_temp:
        from ..service.inputs import room_source

        room = room_source(args.room_temp).check()  # a source that can never work: exit 2 now
    if not args.room_max_age > 0:
        raise InputError(f"--room-max-age must be > 0 minutes, got {args.room_max_age:g}", where="--room-max-age")
    if not 0 < args.adapt_forgetting <= 1 or args.adapt_min_hours < 1:
        raise InputError("--adapt-forgetting must be in (0, 1] and --adapt-min-hours at least 1",
                         where="--adapt-forgetting")
    cfg = RunConfig(settings=settings, prices=prices, outdoor=outdoor, port=args.port,
                    log_path=log_path, code=_code(args.code), horizon_h=args.horizon, solver=args.solver,
                    board_timeout_s=args.board_timeout, board_retries=args.board_retries, backoff_s=args.backoff,
                    say=say, heat_gain_profile_f=None if gain_profile is None else tuple(gain_profile.heat_gain_f),
                    room_temp=room, room_from_board=not args.no_board_room,
                    room_max_age_s=args.room_max_age * 60.0, adapt=args.adapt,
                    adapt_forgetting=args.adapt_forgetting, adapt_min_hours=args.adapt_min_hours)
    stop = threading.Event()
    received = []
    with _stop_on_signals(stop, lambda line: print(line, file=sys.stderr, flush=True), received):
        summary = run(cfg, clock, until=until, once=args.once, stop=stop)
    failure = summary.last_failure
    if summary.wrong_code:
        # A configuration error: every retry counts toward the board's lockout.
        raise StepFailedError(f"stopped: {failure.message}", failure.exit_code)
    if summary.interrupted and received:
        sig = received[0]
        bounded = bool(args.once or args.steps)
        # `systemctl stop` (SIGTERM) of the endless service is its normal end: 0. A bounded run
        # with hours left, or Ctrl-C, did not finish: 130/143 so a script can tell.
        if bounded or sig == signal.SIGINT:
            left = f"{summary.hours_left} hour(s) left" if summary.hours_left else "not finished"
            raise RunInterrupted(f"interrupted by {sig.name} after {summary.steps} step(s), {left} (the same "
                                 "command resumes after the last logged hour)", sig)
    if failure is not None and (args.once or args.steps):
        raise StepFailedError(f"the last hour pushed no plan: {failure.message}", failure.exit_code)
    return 0


def cmd_run_report(args):
    from ..atomic import check_output
    from ..runlog import write_report

    # Never over the log itself (its history is the only copy) nor as anything but a workbook.
    check_output(args.output, inputs=(args.log,), what="report workbook")
    check_output(args.output, suffixes=(".xlsx",), what="report workbook")
    info = write_report(args.log, args.output)
    print(f"wrote {args.output}: {info['hours']} hour(s), {info['events']} event(s), {info['so_far']}")
    return 0
