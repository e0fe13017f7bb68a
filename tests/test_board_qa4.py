"""The board commands after QA round 4 (items 5-9): a --tz that moves a set board clock says how
far the running plan shifts, and every command without a workbook keeps a set clock; --from-hour
with a row later today waits for it like --start-hour; the status lines of a waiting board that
still holds the relay; the repeated DST hour and waits across a DST change (fixed ``now``).
Real pty and host build of the firmware for the CLI cases.
"""

import argparse
import datetime as dt
from zoneinfo import ZoneInfo

import pytest

from alm_sheet.board import BoardClient
from alm_sheet.board.clock import board_time
from alm_sheet.commands import board as cb

CODE = 4321
CHICAGO = ZoneInfo("America/Chicago")
UTC = dt.timezone.utc


def _seconds_apart(st, wall):
    d = ((wall.hour - st.hour) * 3600 + (wall.minute - st.minute) * 60 + wall.second - st.second) % 86400
    return min(d, 86400 - d)


def _args(**kw):
    base = dict(start_hour=None, from_hour=None, hours=None, no_activate=False)
    base.update(kw)
    return argparse.Namespace(**base)


# ------------------------------------------------------------------ QA4 6: --tz and a set clock

def test_mode_tz_that_moves_a_set_clock_warns_how_far_the_plan_shifts(utc_machine, vboard, run_cli):
    code, out, err = run_cli("push", "--levels", ",".join(["5"] * 12), "--port", vboard.port, "--code", CODE,
                             "--tz", "America/Chicago")
    assert code == 0, err
    shift_h = -int(dt.datetime.now(CHICAGO).utcoffset().total_seconds() // 3600)  # 6 in winter, 5 in summer
    code, out, err = run_cli("board", "mode", "optimized", "--port", vboard.port, "--code", CODE, "--tz", "UTC")
    assert code == 0, err
    assert f"moved the board's clock by +{shift_h} h" in err, err
    assert f"the loaded plan now runs {shift_h} h ahead" in err, err
    # The same clock again: no warning.
    code, out, err = run_cli("board", "set-level", "3", "--port", vboard.port, "--code", CODE, "--tz", "UTC")
    assert code == 0 and "moved the board's clock" not in err, err


def test_push_levels_without_tz_keeps_a_clock_a_workbook_push_set(utc_machine, vboard, run_cli):
    code, out, err = run_cli("push", "--levels", "5,6", "--port", vboard.port, "--code", CODE,
                             "--tz", "America/Chicago")
    assert code == 0, err
    code, out, err = run_cli("push", "--levels", "7,8", "--port", vboard.port, "--code", CODE)
    assert code == 0, err
    assert "board clock kept at" in out, out
    with BoardClient(vboard.port) as board:
        st = board.status()
    assert _seconds_apart(st, dt.datetime.now(CHICAGO)) <= 2
    assert st.start_hour == dt.datetime.now(CHICAGO).hour or st.start_hour == (st.hour % 24)


# ------------------------------------------------------------------ QA4 5: --from-hour later today

def test_from_hour_later_today_waits_like_start_hour():
    hours = [dt.datetime(2023, 8, 15, h) for h in range(24)]
    now = dt.datetime(2023, 8, 15, 13, 3)
    first, count, note = cb._window([5] * 24, hours, _args(from_hour=14, hours=2), "hot.xlsx", now)
    assert (first, count) == (14, 2)
    # Rows wholly past today are still refused, with a hint that keeps their hours.
    with pytest.raises(Exception) as exc:
        cb._window([5] * 24, hours, _args(from_hour=2, hours=2), "hot.xlsx", now)
    assert "--start-hour 2" in str(exc.value) and "--start-hour 13" not in str(exc.value)
    # A later row of a 24-row window waits for its hour instead of jumping to the row at now.
    first, count, note = cb._window([5] * 24, hours, _args(from_hour=14), "hot.xlsx", now)
    assert (first, count) == (14, 10)


# ------------------------------------------------------------------ QA4 9: waiting, relay still held

def test_a_waiting_board_that_still_holds_the_relay_says_it_hands_back(vboard, run_cli):
    now = dt.datetime.now()
    code, out, err = run_cli("push", "--levels", "20,20", "--port", vboard.port, "--code", CODE)
    assert code == 0, err
    code, out, err = run_cli("push", "--levels", "5", "--port", vboard.port, "--code", CODE,
                             "--start-hour", (now.hour + 2) % 24)
    assert code == 0, err
    with BoardClient(vboard.port) as board:
        st = board.status()
    assert st.waiting and st.relay_engaged, st.lines()
    text = "\n".join(st.lines())
    assert "AC on its thermostat until then" not in text
    assert "handing back after the compressor's minimum time" in text


# ------------------------------------------------------------------ QA4 7/8: DST

def test_a_push_in_the_repeated_hour_picks_the_second_row():
    hours = [dt.datetime(2024, 11, 3, h) for h in (0, 1, 1)] + [dt.datetime(2024, 11, 3, h) for h in range(2, 24)]
    first_cdt = cb._window([1] * 25, hours, _args(), "fall.xlsx",
                        board_time(CHICAGO, dt.datetime(2024, 11, 3, 6, 30, tzinfo=UTC)))[0]
    first_cst = cb._window([1] * 25, hours, _args(), "fall.xlsx",
                        board_time(CHICAGO, dt.datetime(2024, 11, 3, 7, 30, tzinfo=UTC)))[0]
    assert (first_cdt, first_cst) == (1, 2)


class _St:
    mode, waiting, timeout_min = "optimized", True, 255


@pytest.mark.parametrize("utc_now, start, wait_min, board_hour", [
    (dt.datetime(2024, 11, 3, 3, 10, tzinfo=UTC), 3, 350, 4),  # 22:10 CDT -> 03:00 CST: 5 h 50 min
    (dt.datetime(2024, 3, 10, 6, 30, tzinfo=UTC), 4, 150, 3),  # 00:30 CST -> 04:00 CDT: 2 h 30 min
    (dt.datetime(2024, 8, 15, 18, 10, tzinfo=UTC), 16, 170, 16),  # no change: wall clock = real time
])
def test_waits_across_a_dst_change_are_real_time(utc_now, start, wait_min, board_hour):
    now = board_time(CHICAGO, utc_now)
    assert cb._real_start(now, start, CHICAGO) == (wait_min, board_hour)
    text, _ = cb._starts_line(now, start, 3, _St(), CHICAGO)
    h, m = divmod(wait_min, 60)
    assert f"at {start:02d}:00 (in {h} h {m:02d} min)" in text, text


def test_push_from_hour_later_today_loads_a_waiting_plan(chicago_book, vboard, run_cli):
    now = dt.datetime.now(CHICAGO)
    if now.hour >= 22 or now.minute >= 58:
        pytest.skip("no later row today (or the hour turns during the push)")
    code, out, err = run_cli("push", chicago_book, "--port", vboard.port, "--code", CODE,
                             "--from-hour", now.hour + 1, "--hours", 2)
    assert code == 0, err
    assert f"pushed 2 h from {now.hour + 1:02d}:00" in out and f"; starts at {now.hour + 1:02d}:00 (in " in out, out
    with BoardClient(vboard.port) as board:
        st = board.status()
    assert st.mode == "optimized" and st.waiting and st.start_hour == now.hour + 1


def test_a_push_the_evening_before_fall_back_starts_at_the_real_hour(vboard, capsys):
    """22:10 CDT on 2024-11-02, --start-hour 3: 03:00 CST is 5 h 50 min away, i.e. 04:00 on the
    board's (DST-less) clock; the push says so and the board holds exactly that."""
    from alm_sheet.cli import build_parser
    from alm_sheet.commands.board import cmd_push

    args = build_parser().parse_args(["push", "--levels", "5,6,7", "--start-hour", "3", "--tz", "America/Chicago",
                                      "--port", vboard.port, "--code", str(CODE)])
    args.now = dt.datetime(2024, 11, 3, 3, 10, tzinfo=UTC)
    assert cmd_push(args) == 0
    out, err = capsys.readouterr()
    assert "pushed 3 h from 03:00" in out and "starts tomorrow at 03:00 (in 5 h 50 min)" in out, out
    assert "the plan's 03:00 is loaded at the board's 04:00" in err and "1 h off" in err, err
    with BoardClient(vboard.port) as board:
        st = board.status()
    assert (st.hour, st.start_hour, st.waiting) == (22, 4, True)


def test_a_tz_move_across_midnight_says_the_real_shift_and_a_refused_mode_keeps_the_clock(utc_machine, vboard,
                                                                                            run_cli):
    """QA 5 #3: a board on Chicago time moved to Tokyo is +15 h (tomorrow), not −9 h; the plan is
    then over, the board refuses optimized mode, and the refused command leaves the clock alone."""
    code, out, err = run_cli("push", "--levels", "5,6", "--port", vboard.port, "--code", CODE, "--tz", "America/Chicago")
    assert code == 0, err
    now = dt.datetime.now(ZoneInfo("Asia/Tokyo"))
    shift_h = round((now.utcoffset() - dt.datetime.now(CHICAGO).utcoffset()).total_seconds() / 3600)  # 14 or 15
    code, out, err = run_cli("board", "mode", "optimized", "--port", vboard.port, "--code", CODE, "--tz", "Asia/Tokyo")
    assert f"moved the board's clock by +{shift_h} h" in err, err
    assert code == 5 and "no schedule for the current hour" in err, err
    with BoardClient(vboard.port) as board:
        st = board.status()
    assert _seconds_apart(st, dt.datetime.now(CHICAGO)) <= 2  # put back
