"""Board sub-commands: push, board status|mode|set-code|set-level|pair, ports, board-sim."""

import argparse
import datetime as dt
import math
import os
import sys

from ..errors import InputError

DEFAULT_CODE_ENV = "ALM_SHEET_BOARD_CODE"
FACTORY_CODE = 1234
MAX_CODE = 65535  # 16 bits in the EEPROM


def _code(value, what="--code"):
    """The activation code from ``what`` (an option or the positional NEW_CODE), checked
    before the port is opened so the message names the argument the user typed."""
    if value is None:
        value = os.environ.get(DEFAULT_CODE_ENV, FACTORY_CODE)
        what = f"${DEFAULT_CODE_ENV}" if DEFAULT_CODE_ENV in os.environ else what
    try:
        code = int(value)
    except (TypeError, ValueError):
        raise InputError(f"activation code {value!r} is not a number", where=what) from None
    if not 0 <= code <= MAX_CODE:
        raise InputError(f"activation code {code} is outside 0..{MAX_CODE}", where=what)
    return code


def _levels_arg(text):
    from ..board.protocol import MAX_LEVEL

    try:
        levels = [int(v) for v in text.replace(";", ",").split(",") if v.strip()]
    except ValueError:
        raise InputError(f"{text!r}: expected comma-separated whole numbers 0..{MAX_LEVEL}", where="--levels") from None
    for k, v in enumerate(levels):
        if not 0 <= v <= MAX_LEVEL:
            raise InputError(f"level {v} at hour {k} is outside 0..{MAX_LEVEL}", where="--levels")
    return levels


def _client(args):
    from ..board.client import BoardClient

    check_link_options(args.timeout, args.retries)
    return BoardClient(args.port, timeout=args.timeout, retries=args.retries, key=getattr(args, "key", None),
                       tz=getattr(args, "zone", None))


def _tz_arg(args):
    """--tz as a zone (None when not given), checked before the port is opened."""
    from ..board.clock import parse_zone

    args.zone = None if getattr(args, "tz", None) is None else parse_zone(args.tz, "--tz")
    return args.zone


def workbook_zone(store, label, tz_option=None):
    """(zone, why) of the board clock for a push of this workbook: its Inputs ``timezone`` (the
    zone of its hours, which ``run`` uses too), else ``tz_option`` (--tz), else the PC's (None)."""
    from ..board.clock import parse_zone
    from ..sheetio import _cell, parse_ref, read_settings

    name = read_settings(store)[1]
    if name:
        ref = parse_ref(store.name_ref("timezone") or "")
        zone = parse_zone(name, _cell(store, ref[0], ref[1], ref[2], "timezone") if ref else f"{label}: timezone")
        if tz_option is not None and tz_option.key != zone.key:
            raise InputError(f"{tz_option.key}, but the workbook's hours are in {zone.key} (its timezone Input): "
                             "leave --tz out, or change the workbook's timezone", where="--tz")
        return zone, "the workbook's timezone"
    if tz_option is not None:
        return tz_option, "--tz"
    return None, "the PC's local zone: the workbook has no timezone; --tz gives one"


def _clock_line(st, zone, why):
    from ..board.clock import zone_name

    return f"  board clock set to {st.hour:02d}:{st.minute:02d} {zone_name(zone)} ({why})"


def _aware(wall, zone):
    """The instant of the naive wall-clock time ``wall`` (its ``fold`` picks a repeated hour) in
    ``zone`` (None: the PC's local zone)."""
    return wall.replace(tzinfo=zone) if zone is not None else wall.astimezone()


def _real_start(now, start, zone, naive=False):
    """(minutes until the next ``start``:00 in ``zone`` after the naive wall time ``now``, the hour
    the board's clock shows then).

    The wait is real (UTC) time: across a DST change the wall clock jumps an hour but the board's
    clock, set to the wall time at the push, does not, so its hour at the plan's start is
    ``now + wait`` (04:00 for 03:00 CST pushed at 22:10 CDT the day before). ``naive``: the zone
    is unknown (a clock kept from an earlier push), so the board's own wall-clock arithmetic."""
    wait_h = (start - now.hour) % 24
    begins = now.replace(minute=0, second=0, microsecond=0, fold=0) + dt.timedelta(hours=wait_h)
    delta = begins - now
    if not naive:
        delta = _aware(begins, zone).astimezone(dt.timezone.utc) - _aware(now, zone).astimezone(dt.timezone.utc)
    if not dt.timedelta(0) <= delta < dt.timedelta(hours=24):  # a LOAD waits 0..23 board hours
        return int((begins - now).total_seconds() // 60), start
    return int(delta.total_seconds() // 60), (now + delta).hour


def _starts_line(now, start, count, st, zone=None, naive=False):
    """(text for the pushed line, warning or None) of a plan that starts later than now's hour:
    when ("tomorrow at 16:00 (in 21 h 59 min)", real time: :func:`_real_start`) and whether the
    board's link timeout fires first."""
    wait_h = (start - now.hour) % 24
    if not wait_h:
        return "", None
    begins = now.replace(minute=0, second=0, microsecond=0) + dt.timedelta(hours=wait_h)
    wait_min = _real_start(now, start, zone, naive)[0]
    day = "tomorrow " if begins.date() > now.date() else ""
    text = f"; starts {day}at {start:02d}:00 (in {_minutes(wait_min)})"
    if st.mode != "optimized" or not st.waiting or wait_min < st.timeout_min:
        return text, None
    # The board hands the AC back at its link timeout, and a waiting plan never starts after that.
    return text, (f"the board's link timeout ({st.timeout_min} min) hands the AC back to its thermostat "
                  f"before the plan starts at {start:02d}:00 (in {_minutes(wait_min)}) unless you push again "
                  f"within {st.timeout_min} min (e.g. every hour from cron)")


def _minutes(n):
    return f"{n} min" if n < 60 else f"{n // 60} h {n % 60:02d} min"


def check_link_options(timeout, retries):
    """Refuse reply timeouts and retry counts that cannot work, before opening the port."""
    if not (math.isfinite(timeout) and 0 < timeout <= 60):
        raise InputError(f"must be a number of seconds above 0 and at most 60, not {timeout:g}",
                         where="--timeout")
    if not 0 <= retries <= 100:
        raise InputError(f"must be 0..100 resends, not {retries}", where="--retries")


def emit(lines):
    """Print to stdout; a reader that went away (``| head``) is not an error of ours."""
    try:
        for line in lines:
            print(line)
        sys.stdout.flush()
    except BrokenPipeError:
        # Point stdout at /dev/null so the interpreter's final flush does not fail again.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


def _print_status(st, prefix=""):
    emit(prefix + line for line in st.lines())


def _stored_levels(store, label, levels_name):
    """The levels (whole numbers 0..20) and hour starts of a workbook's current plan.

    A plan is pushed only while it matches the inputs: ``level_elastic`` needs solver_status
    'Optimal' and Results hours/prices equal to the Hourly table; ``mpc_level`` needs the MPC
    sheet's hours/prices equal to it (and not marked stale by ``fetch --into``).
    """
    from ..prices.into import STALE_PREFIX, results_status
    from ..sheetio import hour_value, read_output_column

    mpc = levels_name == "mpc_level"
    run = "mpc" if mpc else "optimize"
    if store.name_ref(levels_name) is None:
        if not mpc and store.name_ref("mpc_level") is not None:
            raise InputError("has no 'optimize' results (level_elastic) but has MPC levels: push those with "
                             "--levels-name mpc_level, or run 'alm-sheet optimize' on it first", where=label)
        raise InputError(f"has no '{levels_name}' results yet: run 'alm-sheet {run}' on it first", where=label)
    if not mpc:
        status = results_status(store)
        if status != "Optimal":
            if status and status.startswith(STALE_PREFIX):
                raise InputError(f"the plan cannot be pushed, solver status is \"{status}\"", where=label)
            shown = f"solver status is \"{status}\"" if status else "it has no solver status"
            raise InputError(f"{shown}, not \"Optimal\": run 'alm-sheet optimize' on it and push again",
                             where=label)
    elif store.name_ref("mpc_solved_at"):
        stamp = read_output_column(store, "mpc_solved_at")[0]
        if isinstance(stamp, str) and stamp.startswith(STALE_PREFIX):
            raise InputError(f"the MPC levels are {stamp!r}: run 'alm-sheet mpc' on it and push again",
                             where=label)
    values = read_output_column(store, levels_name)
    hours_name, price_name = ("mpc_hour_start", "mpc_price_da") if mpc else ("result_hour_start", "result_price")
    hours = read_output_column(store, hours_name) if store.name_ref(hours_name) else [None] * len(values)
    if store.name_ref(price_name) and store.name_ref("price_da_per_mwh"):
        planned = _plan_keys(hours, read_output_column(store, price_name))
        current = _plan_keys(*(read_output_column(store, n)[:len(values)] for n in ("hour_start", "price_da_per_mwh")))
        if planned != current:
            raise InputError(f"the {'MPC' if mpc else 'Results'} plan is for other hours or prices than the "
                             f"Hourly table (edited since?): run 'alm-sheet {run}' on it and push again", where=label)
    levels = []
    for k, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 <= v <= 20 or v != int(v):
            raise InputError(f"level {v!r} of hour {k} ({levels_name}) is not a whole number 0..20: "
                             f"run 'alm-sheet {run}' on it again", where=label)
        levels.append(int(v))
    return levels, [hour_value(h) for h in hours]


def _plan_keys(hours, prices):
    """Hours and prices as a plan check compares them: hour numbers as numbers however the cell
    shows them (a date format turns 24 into 1900-01-24), prices to 10 significant digits (what a
    save by openpyxl or a spreadsheet app keeps)."""
    from ..sheetio import hour_value

    def price(v):
        return f"{v:.10g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else v

    return [hour_value(h) for h in hours], [price(v) for v in prices]


def _window(levels, hours, args, label, now):
    """(first row, count, note) of the hours to push (:func:`_start_hour`: the hour of day the first
    goes to).

    --from-hour K sends row K first, at the hour of day of row K (a date-time's hour, or h mod 24
    for an hour number h: docs/hours.md), so every level keeps the table's hour; rows that do not
    include now's hour of day cannot run now and are refused unless --no-activate (or --start-hour,
    which moves them). Without it, the rows from the hour that contains ``now``; a plan that does
    not cover now (a day planned in advance, a sample, hour numbers) starts at its first row of the
    same clock hour (the hour --start-hour gives, else now's): its levels keep their hours of day;
    ``note`` then says so. Up to 48 hours."""
    from ..board.protocol import MAX_HOURS
    from ..sheetio import hour_of_day

    n = len(levels)
    note = None
    start = args.start_hour
    if args.start_hour is not None and not 0 <= args.start_hour <= 23:
        raise InputError(f"start hour {args.start_hour} is outside 0..23", where="--start-hour")
    numbered = bool(hours) and all(isinstance(h, float) for h in hours)
    if args.from_hour is not None:
        first = args.from_hour
        if not 0 <= first < n:
            raise InputError(f"--from-hour {first} is outside the plan's {n} hours (0..{n - 1})", where=label)
        start = _start_hour(hours, first, args)
    else:
        hour_now = now.replace(minute=0, second=0, microsecond=0)
        # Naive equality ignores fold: in a repeated (DST fall-back) hour, now.fold = 1 is its
        # second row, as the workbook reader (sheetio) reads the table's repeated hour.
        same = [k for k, h in enumerate(hours) if h == hour_now]
        first = same[min(now.fold, len(same) - 1)] if same else None
        dated = [h for h in hours if isinstance(h, dt.datetime)]
        clock = now.hour if args.start_hour is None else args.start_hour
        if first is None and dated and len(dated) == n:
            first = next((k for k, h in enumerate(hours) if h.hour == clock), None)
            days = f"{dated[0]:%Y-%m-%d}" + (f" to {dated[-1]:%Y-%m-%d}" if dated[-1].date() != dated[0].date() else "")
            if first is None:
                raise InputError(f"the plan ({dated[0]:%Y-%m-%d %H:%M} to {dated[-1]:%Y-%m-%d %H:%M}) has no row "
                                 f"at {clock:02d}:00, the hour the board starts: pick one with --from-hour",
                                 where=label)
            note = (f"the plan is for {days} and does not cover now: row {first} ({hours[first]:%Y-%m-%d %H:%M}) "
                    f"starts at {clock:02d}:00, so each level keeps its hour of day (--from-hour picks another row)")
        elif first is None and numbered and len(hours) == n:
            first = next((k for k, h in enumerate(hours) if hour_of_day(h) == clock), None)
            if first is None:
                raise InputError(f"the plan's hour numbers ({hours[0]:g} to {hours[-1]:g}) have no row at "
                                 f"{clock:02d}:00 (hour h is h mod 24 o'clock): pick one with --from-hour",
                                 where=label)
            note = (f"the plan's hours are hour numbers (hour h starts at h mod 24 o'clock): row {first} "
                    f"(hour {hours[first]:g}) starts at {clock:02d}:00, so each level keeps its hour of day "
                    f"(--from-hour picks another row)")
        first = first or 0
    if args.hours is not None:
        count = args.hours
        if not 1 <= count <= MAX_HOURS:
            raise InputError(f"must be 1..{MAX_HOURS} (what the board holds), not {count}", where="--hours")
        if first + count > n:
            raise InputError(f"--hours {count} from hour {first} runs past the plan's {n} hours "
                             f"(at most {n - first} from there)", where=label)
    else:
        count = min(MAX_HOURS, n - first)
    # Rows whose first hour of day is later today wait for it, as with --start-hour (the board
    # holds the AC's thermostat until then); rows wholly over today would run nothing now.
    if start is not None and args.start_hour is None and not getattr(args, "no_activate", False) \
            and start <= now.hour and (now.hour - start) % 24 >= count:
        last = (start + count - 1) % 24
        raise InputError(f"rows {first}..{first + count - 1} run {start:02d}:00..{last:02d}:00 (the table's hours), "
                         f"which are over today (now {now.hour:02d}:00), so the board would have nothing to run: add "
                         f"--start-hour {start} to run them at their hours tomorrow, or --no-activate to load them "
                         f"for later", where=label)
    return first, count, note


def _start_hour(hours, first, args):
    """The hour of day the board starts at: --start-hour; with --from-hour, row K's own hour of
    day (a date-time's hour, h mod 24 for an hour number); else None (now's hour)."""
    from ..sheetio import hour_of_day

    if args.start_hour is not None or args.from_hour is None or first >= len(hours):
        return args.start_hour
    return hour_of_day(hours[first])


def cmd_push(args):
    if (args.workbook is None) == (args.levels is None):
        raise InputError("give a workbook or --levels (one of them)", where="push")
    from ..board.clock import board_time

    check_link_options(args.timeout, args.retries)
    zone, why = _tz_arg(args), ("--tz" if args.tz else "the PC's local zone; --tz gives another")
    settings = None  # the workbook's board actuation (board_output, min_on_min, min_off_min)
    if args.levels is not None:
        levels, hours, label = _levels_arg(args.levels), [], "--levels"
        if args.from_hour is None and args.hours is None and len(levels) > 48:
            raise InputError(f"{len(levels)} levels; the board takes 1..48 (pick some with --from-hour/--hours)",
                             where="--levels")
        if not levels:
            raise InputError("no levels given", where="--levels")
    else:
        from ..workbook import _store

        from ..sheetio import read_settings

        label = str(args.workbook)
        store = _store(args.workbook)
        levels, hours = _stored_levels(store, label, args.levels_name)
        settings = read_settings(store)[0]
        zone, why = workbook_zone(store, label, zone)
        args.zone = zone
    # The plan's hours and the board's clock are in the workbook's zone, as for 'run'.
    # ``args.now`` (an aware instant; not a CLI option) stands for the wall clock in tests.
    at = getattr(args, "now", None)
    now = board_time(zone, at)
    first, count, note = _window(levels, hours, args, label, now)
    start = _start_hour(hours, first, args)
    if start is not None and args.start_hour is None:
        # --from-hour rows that include now: the ones before now's hour of day are over today, and
        # the board (protocol 2) starts a plan now or at a later hour, never in the past.
        skip = (now.hour - start) % 24
        if start <= now.hour and 0 < skip < count:  # (a later hour today waits for it)
            first, count, start = first + skip, count - skip, now.hour
    code = _code(args.code)
    keep = args.levels is not None and args.zone is None  # no workbook, no --tz: keep a set clock
    with _client(args) as board:
        kept = board.status() if keep else None
        if kept is not None and kept.clock_set:
            # The board's clock is in the zone of whoever set it (a workbook push, 'run'), which
            # may not be the PC's: --levels follow its hours.
            now = now.replace(hour=kept.hour, minute=kept.minute, second=kept.second, microsecond=0)
            first, count, note = _window(levels, hours, args, label, now)
            start = _start_hour(hours, first, args)
            if start is not None and args.start_hour is None:
                skip = (now.hour - start) % 24
                if start <= now.hour and 0 < skip < count:
                    first, count, start = first + skip, count - skip, now.hour
        else:
            kept = None
        window = levels[first:first + count]
        shown = now.hour if start is None else start
        board_start, dst = start, None
        if start is not None and (start - now.hour) % 24:
            # The board waits in its own (wall-clock, no DST) hours: across a DST change the
            # plan's hour is another hour on its clock.
            wait_min, board_start = _real_start(now, start, zone, naive=kept is not None)
            if board_start != start:
                dst = (f"the wait crosses a daylight-saving change and the board's clock keeps wall-clock time "
                       f"without DST: the plan's {start:02d}:00 is loaded at the board's {board_start:02d}:00 "
                       f"(in {_minutes(wait_min)}), and after the change its clock reads {_hours(board_start - start)} "
                       f"off until the next push or 'run' sets it again")
        # The board clock is set when the TIME frame is sent, not when the workbook was opened.
        st = board.push_schedule(window, start_hour=board_start, code=code, planned_at=now,
                                 now=None if at is None else board_time(zone, at),
                                 activate=not args.no_activate, keep_clock=kept is not None)
    start = shown
    part = ""
    if count < len(levels):
        part = f", hours {first}..{first + count - 1} of {len(levels)}"
        if hours and isinstance(hours[first], dt.datetime):
            part += f" = {hours[first]:%Y-%m-%d %H:%M} on"
    starts, late = _starts_line(now, start, count, st, zone, naive=kept is not None)
    clock = (f"  board clock kept at {st.hour:02d}:{st.minute:02d} (set by the last push or run; --tz sets it)"
             if kept is not None else _clock_line(st, zone, why))
    emit([f"pushed {count} h from {start:02d}:00 ({label}{part}) to {args.port}; read back and verified{starts}",
          clock, _delivered_line(window, st, settings)])
    _print_status(st, "  ")
    differs = _actuation_mismatch(st, settings, args.port) if settings is not None else None
    if differs is not None:
        print(f"alm-sheet: warning: the board runs {differs.board} but the workbook's Inputs (board_output, "
              f"min_on_min, min_off_min) say {differs.settings}: its Results account the workbook's; set the board "
              f"with '{differs.command}' (or the workbook's Inputs to the board's: {differs.inputs})", file=sys.stderr)
    if st.room_temp_f is not None and getattr(st, "hand_back_adc", None) == 0:
        # A sensor is fitted but nothing hands the AC back if the plan leaves the room too warm.
        top = float(settings.comfort_max_f) if settings is not None else None
        hint = f"{top + 4:g}" if top is not None else "F (e.g. the comfort band's top + 4)"
        print(f"alm-sheet: warning: the board has a room sensor ({st.room_temp_f:.1f} °F) but no hand-back "
              f"limit, so a plan that leaves the room too warm keeps the thermostat out; set one with "
              f"'alm-sheet board actuation {st.output_mode} --hand-back-f {hint} --port {args.port} --code CODE'",
              file=sys.stderr)
    if note:
        print(f"alm-sheet: note: {note}", file=sys.stderr)
    if late:
        print(f"alm-sheet: warning: {late}", file=sys.stderr)
    if dst:
        print(f"alm-sheet: warning: {dst}", file=sys.stderr)
    return 0


def _hours(n):
    return f"{abs(n) if abs(n) < 12 else 24 - abs(n)} h"


def _actuation_mismatch(st, settings, port):
    from ..board.actuation import mismatch

    return mismatch(st, settings, port)


def _delivered_line(levels, st, settings=None):
    """What the board will run of the plan: n * 3 min per hour, less its minimum on/off times: the
    board's own (its STATUS, firmware 2.1); from firmware 2.0, which does not report them, the
    workbook's ``settings`` (None: the board's factory 3/5 min), and the line says whose."""
    from ..board.actuation import DEFAULT_MIN_OFF_MIN, DEFAULT_MIN_ON_MIN, ON_S_PER_LEVEL, compressor_seconds

    planned = sum(levels) * ON_S_PER_LEVEL
    if getattr(st, "min_on_min", None) is not None:
        min_on, min_off, whose = st.min_on_min, st.min_off_min, "the board's"
    elif settings is None:
        min_on, min_off, whose = DEFAULT_MIN_ON_MIN, DEFAULT_MIN_OFF_MIN, "the board's factory settings"
    else:
        min_on, min_off = int(settings.min_on_min), int(settings.min_off_min)
        whose = "the workbook's: set the board the same with 'alm-sheet board actuation'"
    runs = int(compressor_seconds(levels, min_on, min_off, mode=st.output_mode).sum())
    times = "" if st.output_mode == "pwm" else f"; compressor minimum on {min_on} / off {min_off} min, {whose}"
    return (f"  the board runs {runs / 3600:.2f} h of full power of the {planned / 3600:.2f} h planned "
            f"({st.output_mode} output{times})")


def cmd_status(args):
    with _client(args) as board:
        _print_status(board.status())
    return 0


def _clock_said(board, args, st=None):
    """Set the board clock for a command without a workbook (mode optimized, set-level): in --tz
    when given; else keep the board's clock when it is set (the last push set it in its plan's
    zone, e.g. the workbook's timezone, which may not be the PC's); else the PC's local zone.
    ``st``: the board's Status, when just read. Returns what was done, for the command's output."""
    from ..board.clock import zone_name

    st, when = board.ensure_clock(force=args.zone is not None, st=st)
    if when is None:
        return f"board clock kept at {st.hour:02d}:{st.minute:02d} (set by the last push or run; --tz sets it)"
    moved = _clock_moved(st, when)
    if moved:
        print(f"alm-sheet: warning: {moved}", file=sys.stderr)
    why = "--tz" if args.zone is not None else "the PC's local zone: the board's clock was not set; --tz gives another"
    return f"board clock set to {when:%H:%M} {zone_name(args.zone)} ({why})"


def _offset_min(hour, minute, utc_now):
    """The UTC offset (minutes, in −12 h..+12 h) of a wall clock reading ``hour``:``minute`` at
    ``utc_now``: STATUS has no date, so the board's zone is told from its time of day."""
    return (hour * 60 + minute - utc_now.hour * 60 - utc_now.minute + 720) % 1440 - 720


def _clock_moved(st, when, tolerance_min=5, utc_now=None):
    """The warning when setting the board's clock from ``st`` (its Status before) to ``when``
    moves a set clock by more than ``tolerance_min``: the loaded plan plays by the board's clock,
    so it shifts by as many hours (another zone, or a DST change since the last push). The shift
    is the change of UTC offset, so a move across midnight (Chicago to Tokyo: +15 h, into
    tomorrow) is not read as −9 h."""
    if not st.clock_set:
        return None
    utc_now = utc_now or dt.datetime.now(dt.timezone.utc)
    new_offset = round((when - utc_now.replace(tzinfo=None)).total_seconds() / 60)
    moved = new_offset - _offset_min(st.hour, st.minute, utc_now)
    if abs(moved) <= tolerance_min:
        return None
    text = (f"--tz moved the board's clock by {'+' if moved > 0 else '-'}{_minutes(abs(moved))} "
            f"({st.hour:02d}:{st.minute:02d} to {when:%H:%M})")
    shift_h = round(moved / 60)
    if not st.count or not shift_h:
        return text
    how = f"ahead (it skips {abs(shift_h)} h of levels)" if shift_h > 0 else f"behind (it replays {abs(shift_h)} h)"
    return (f"{text}: the loaded plan now runs {abs(shift_h)} h {how}; push it again in that zone to keep "
            "its hours")


def cmd_mode(args):
    code, _ = _code(args.code), _tz_arg(args)
    clock = None
    with _client(args) as board:
        board.login(code)
        if args.mode == "optimized":
            from ..board.client import NakError

            before = board.status()
            clock = _clock_said(board, args, before)
            try:
                board.set_mode(args.mode)
            except NakError:
                if args.zone is not None and before.clock_set:  # a refused command leaves the clock as it was
                    utc = dt.datetime.now(dt.timezone.utc)
                    board.sync_time((utc + dt.timedelta(minutes=_offset_min(before.hour, before.minute, utc)))
                                    .replace(tzinfo=None, second=before.second))
                raise
        else:
            board.set_mode(args.mode)
        st = board.status()
    emit([f"board on {args.port} is now in {st.mode} mode"] + ([f"  {clock}"] if clock else []))
    return 0


def cmd_set_code(args):
    new, old = _code(args.new_code, "NEW_CODE"), _code(args.code)
    with _client(args) as board:
        board.login(old)
        board.set_code(new)
        board.login(new)  # proves the new code is stored before we report success
    emit([f"activation code of the board on {args.port} changed"])
    return 0


def cmd_set_level(args):
    from ..board.protocol import MAX_LEVEL

    if not 0 <= args.level <= MAX_LEVEL:
        raise InputError(f"level {args.level} is outside 0..{MAX_LEVEL}", where="LEVEL")
    code, _ = _code(args.code), _tz_arg(args)
    with _client(args) as board:
        board.login(code)
        clock = _clock_said(board, args)
        board.set_level(args.level)
        st = board.status()
    emit([f"board on {args.port}: level {st.output_level} now  [{st.leds()}]", f"  {clock}"])
    return 0


def cmd_pair(args):
    """Pair an erased board: the activation code and a 128-bit key, once, at installation."""
    import secrets

    from ..board.client import parse_key

    code = _code(args.new_code, "NEW_CODE")
    key = parse_key(args.key, "--key") if args.key else secrets.token_bytes(16)
    with _client(args) as board:
        board.pair(code, key)
        board.login(code)  # the board now answers to this code and key
    emit([f"board on {args.port} paired; keep this key and give it as --key or ${_key_env()}:",
          key.hex()])
    return 0


def _key_env():
    from ..board.client import KEY_ENV

    return KEY_ENV


def cmd_actuation(args):
    from ..board.client import actuation_args
    from ..board.protocol import adc_to_f

    # Check what was given before the port is opened: a bad value costs no authentication.
    actuation_args(args.output, 3 if args.min_on is None else args.min_on,
                   5 if args.min_off is None else args.min_off,
                   None if args.hand_back_f in (None, "off") else args.hand_back_f)
    code = _code(args.code)
    with _client(args) as board:
        before = board.status()
        # SET_ACTUATION sets everything at once: an option left out keeps what the board runs
        # (firmware 2.0 does not report its settings: the factory 3/5 min, hand-back off).
        min_on = args.min_on if args.min_on is not None else (before.min_on_min or 3)
        min_off = args.min_off if args.min_off is not None else (before.min_off_min or 5)
        if args.hand_back_f == "off":
            hand_back_f = None
        elif args.hand_back_f is not None:
            hand_back_f = args.hand_back_f
        else:
            hand_back_f = adc_to_f(before.hand_back_adc) if before.hand_back_adc else None
        board.login(code)
        board.set_actuation(args.output, min_on, min_off, hand_back_f)
        st = board.status()
    if st.min_on_min is None:  # firmware 2.0 does not report its settings: say what was sent
        limit = "off" if hand_back_f is None else f"above {hand_back_f:.1f} °F"
        emit([f"board on {args.port}: output {st.output_mode}, compressor minimum on {min_on} min, "
              f"off {min_off} min, room hand-back {limit}"])
    else:  # what the board reports it now runs
        limit = "off" if not st.hand_back_adc else f"above {st.hand_back_f:.1f} °F"
        emit([f"board on {args.port}: output {st.output_mode}, compressor minimum on {st.min_on_min} min, "
              f"off {st.min_off_min} min, room hand-back {limit}"])
    if hand_back_f is None:
        print("alm-sheet: warning: the room hand-back is off, so the board keeps the AC whatever the room "
              "temperature (--hand-back-f F, e.g. comfort max + 4, sets one)", file=sys.stderr)
    return 0


def _hand_back_f(text):
    """--hand-back-f: a temperature in °F, or 'off'."""
    if text.strip().lower() == "off":
        return "off"
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected °F or 'off', got {text!r}") from None


def cmd_ports(args):
    from serial.tools import list_ports

    ports = sorted(list_ports.comports(), key=lambda p: p.device)
    if not ports:
        emit(["no serial ports found (use 'alm-sheet board-sim' for a virtual board)"])
        return 0
    emit(f"{p.device}\t{p.description}\t{p.hwid}" for p in ports)
    return 0


def cmd_board_sim(args):
    from ..board.client import KEY_ENV, parse_key
    from ..board.sim import run_foreground, run_room_foreground

    # A malformed key is said to be malformed (the board would call it missing).
    if args.key is not None:
        parse_key(args.key, "--key")
    elif args.code is not None and os.environ.get(KEY_ENV):
        parse_key(os.environ[KEY_ENV], f"${KEY_ENV}")

    if args.room:
        room, tz = room_from_args(args)
        return run_room_foreground(code=args.code, speed=args.speed, eeprom=args.eeprom, key=args.key, room=room,
                                   room_tz=tz)
    return run_foreground(code=args.code, speed=args.speed, eeprom=args.eeprom, key=args.key)


def room_from_args(args):
    """(RoomModel, time zone) of ``board-sim --room``; InputError on bad parameters."""
    from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

    from ..board.room import RoomModel, RoomParams

    try:
        tz = ZoneInfo(args.room_tz)
    except (ZoneInfoNotFoundError, ValueError):
        raise InputError(f"unknown time zone {args.room_tz!r}", where="--room-tz") from None
    if args.room_weather and args.room_t_out is not None:
        raise InputError("give either --room-t-out or --room-weather, not both", where="--room-t-out")
    if args.room_start:
        try:
            start = dt.datetime.fromisoformat(args.room_start)
        except ValueError:
            raise InputError(f"--room-start {args.room_start!r} is not an ISO 8601 date-time", where="--room-start") \
                from None
        start = start if start.tzinfo else start.replace(tzinfo=tz)
    elif args.room_weather:
        raise InputError("--room-weather needs --room-start (the date and hour the board's clock starts at)",
                         where="--room-start")
    else:
        start = dt.datetime.now(tz).replace(minute=0, second=0, microsecond=0)
    if args.room_weather:
        from ..service.inputs import Outdoor
        from ..weather import read_weather

        outdoor = Outdoor(tz, weather=read_weather(args.room_weather, args.room_station))
        t_out_at = outdoor.at
    else:
        t_out = 85.0 if args.room_t_out is None else float(args.room_t_out)
        t_out_at = lambda hour: t_out  # noqa: E731 - a constant outdoor temperature
    params = RoomParams(args.room_epsilon, args.room_gamma, args.room_outdoor_coupling, args.room_heat_gain,
                        args.room_p_max, args.room_t_set)
    try:
        params.check()
    except ValueError as exc:
        raise InputError(str(exc), where="--room-epsilon/--room-gamma/--room-outdoor-coupling/--room-p-max") \
            from None
    return RoomModel(params, t_out_at, start, args.room_t_initial), tz


def _link_options(p, login=True):
    p.add_argument("--port", required=True, help="serial port: a device, a pty path, or any pyserial URL")
    p.add_argument("--timeout", type=float, default=0.3, help="seconds to wait for each reply (default 0.3)")
    p.add_argument("--retries", type=int, default=4, help="resends of an unanswered frame (default 4)")
    if login:
        p.add_argument("--code", help=f"activation code (default ${DEFAULT_CODE_ENV} or {FACTORY_CODE})")
        p.add_argument("--key", help="pairing key, 32 hex digits (default $ALM_SHEET_BOARD_KEY)")


def _tz_option(p):
    p.add_argument("--tz", help="set the board's clock to now in this time zone, e.g. America/Chicago (default: "
                                "keep the board's clock when it is set, else the PC's local zone)")


def register(subparsers):
    p = subparsers.add_parser("push", help="send the workbook's elastic schedule to the board and verify it")
    p.add_argument("workbook", nargs="?", help="optimized workbook (its level_elastic output)")
    p.add_argument("--levels", help="comma-separated levels 0..20 instead of a workbook")
    p.add_argument("--levels-name", default="level_elastic", choices=("level_elastic", "mpc_level"),
                   help="which levels of the workbook: level_elastic (optimize, default) or mpc_level (mpc)")
    p.add_argument("--from-hour", type=int, metavar="K",
                   help="first row of the plan to send, 0 = its first row; it runs at its own hour of day "
                        "(default: the hour of now when the plan covers it, else its first row at now's hour "
                        "of day)")
    p.add_argument("--hours", type=int, metavar="N", help="how many hours to send, 1..48 (default: up to 48)")
    p.add_argument("--start-hour", type=int, help="hour of day of the first level (default: now)")
    p.add_argument("--no-activate", action="store_true", help="load only; leave the board's mode as it is")
    p.add_argument("--tz", help="time zone of the board's clock for --levels or a workbook without a timezone "
                                "(default: the workbook's timezone Input, else the PC's local zone)")
    _link_options(p)
    p.set_defaults(func=cmd_push)

    p = subparsers.add_parser("board", help="query or control the AC interface board")
    sub = p.add_subparsers(dest="board_command", metavar="ACTION")
    sub.required = True
    q = sub.add_parser("status", help="show mode, hour, level, schedule and errors")
    _link_options(q, login=False)
    q.set_defaults(func=cmd_status)
    q = sub.add_parser("mode", help="switch between default (AC thermostat) and optimized")
    q.add_argument("mode", choices=["default", "optimized"],
                   help="default: the AC's own thermostat; optimized: the loaded schedule")
    _tz_option(q)
    _link_options(q)
    q.set_defaults(func=cmd_mode)
    q = sub.add_parser("set-code", help="change the activation code stored in the board's EEPROM")
    q.add_argument("new_code", metavar="NEW_CODE", help="the new activation code, 0..65535")
    _link_options(q)
    q.set_defaults(func=cmd_set_code)
    q = sub.add_parser("set-level", help="drive the AC at one level (0..20) for the current hour")
    q.add_argument("level", type=int, metavar="LEVEL", help="power level 0..20 (20 = Pmax)")
    _tz_option(q)
    _link_options(q)
    q.set_defaults(func=cmd_set_level)
    q = sub.add_parser("actuation", help="output mode (relay: single-stage, pwm: 0-10 V) and compressor "
                                         "minimum on/off times")
    q.add_argument("output", choices=["relay", "pwm"],
                   help="relay: a single-stage AC, level n = n·3 min on per hour; pwm: the 0-10 V input of a "
                        "variable-speed unit (CCP PWM through an RC filter)")
    q.add_argument("--min-on", type=int, help="minutes, 1..15 (default: keep the board's; factory 3)")
    q.add_argument("--min-off", type=int, help="minutes, 1..15 (default: keep the board's; factory 5)")
    q.add_argument("--hand-back-f", type=_hand_back_f, metavar="F|off",
                   help="room °F (sensor on AN0) above which the board hands the AC back to its thermostat, "
                        "e.g. comfort max + 4, or 'off' (default: keep the board's; factory off)")
    _link_options(q)
    q.set_defaults(func=cmd_actuation)
    q = sub.add_parser("pair", help="pair an erased board: set its activation code and pairing key (once)")
    q.add_argument("new_code", metavar="NEW_CODE", help="the activation code to pair with, 0..65535")
    _link_options(q, login=False)
    q.add_argument("--key", help="pairing key, 32 hex digits (default: a new random key, printed)")
    q.set_defaults(func=cmd_pair)

    p = subparsers.add_parser("ports", help="list serial ports")
    p.set_defaults(func=cmd_ports)

    p = subparsers.add_parser("board-sim", help="run the virtual board on a pseudo-terminal")
    p.add_argument("--code", type=int, help="activation code to pair it with, with --key (default: the one kept "
                                            "in --eeprom, else an erased board that takes only 'board pair')")
    p.add_argument("--speed", type=float, help="clock speed-up, e.g. 3600 = one board hour per second "
                                               "(default 1: real time)")
    p.add_argument("--eeprom", help="file that keeps the EEPROM between runs")
    p.add_argument("--key", help="pairing key to program with --code, 32 hex digits (default $ALM_SHEET_BOARD_KEY)")
    room = p.add_argument_group("simulated room (--room): the board's room sensor (AN0) reads it")
    room.add_argument("--room", action="store_true",
                      help="simulate a room cooled by what the board runs (compressor on/off, PWM level, or the AC's own "
                           "thermostat); STATUS reports it (room_temp_f)")
    room.add_argument("--room-epsilon", type=float, default=0.8, help="true ε of the room (default 0.8)")
    room.add_argument("--room-gamma", type=float, default=-1.5, help="true γ, °F/kW (default -1.5)")
    room.add_argument("--room-outdoor-coupling", type=float, default=1.0, help="true β (default 1)")
    room.add_argument("--room-heat-gain", type=float, default=0.0, help="true g, °F (default 0)")
    room.add_argument("--room-p-max", type=float, default=20.0, help="the unit's Pmax, kW (level 20; default 20)")
    room.add_argument("--room-t-set", type=float, default=72.0,
                      help="the AC thermostat's set point when the board hands it back (default 72 °F)")
    room.add_argument("--room-t-initial", type=float, default=74.0, help="room temperature at the start (default 74 °F)")
    room.add_argument("--room-weather", metavar="FILE.csv", help="tidy weather CSV (timestamp,station,temp_F)")
    room.add_argument("--room-station", help="station in --room-weather")
    room.add_argument("--room-t-out", type=float, help="constant outdoor temperature, °F (default 85)")
    room.add_argument("--room-start", help="date-time the room's clock starts at, ISO 8601 (local without offset; default: this hour); "
                           "it runs at --speed")
    room.add_argument("--room-tz", default="America/Chicago", help="time zone of the board's clock (default "
                                                                  "America/Chicago)")
    p.set_defaults(func=cmd_board_sim)
