"""The host build of the firmware on a real pseudo-terminal, driven by the real
alm_sheet pyserial code and CLI (push, status, wrong code, mode, fail-safe)."""

import datetime as dt
import subprocess
import sys
from zoneinfo import ZoneInfo

import pytest
import serial

from alm_sheet.board import BoardClient, NoReplyError, PortError, WrongCodeError
from alm_sheet.board.sim import VirtualBoard
from alm_sheet.cli import main

CODE = 4321


def run_cli(capsys, *argv):
    rc = main([str(a) for a in argv])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_push_from_optimized_workbook_lights_the_leds(tmp_path, vboard, capsys):
    book, done = tmp_path / "in.xlsx", tmp_path / "out.xlsx"
    assert main(["new", str(book)]) == 0
    assert main(["optimize", str(book), "-o", str(done)]) == 0
    capsys.readouterr()
    from alm_sheet.workbook import read_levels

    levels = read_levels(done)
    hour = dt.datetime.now(ZoneInfo("America/Chicago")).hour  # the template's timezone: the board clock's zone
    rc, out, err = run_cli(capsys, "push", done, "--port", vboard.port, "--code", CODE)
    assert rc == 0, err
    assert "read back and verified" in out
    with BoardClient(vboard.port) as board:
        start, got = board.read_schedule()
        st = board.status()
    assert (start, got) == (hour, levels[hour:])  # the template's day keeps its hours of day
    assert st.mode == "optimized" and st.hours_left == len(levels) - hour - st.index
    line = vboard.wait_for("mode=optimized")
    assert line is not None and f"level={levels[hour + st.index]}" in line
    assert f"leds={'#' * levels[hour + st.index]}{'.' * (20 - levels[hour + st.index])}" in line


def test_push_refuses_a_workbook_that_was_not_optimized(tmp_path, vboard, capsys):
    book = tmp_path / "raw.xlsx"
    assert main(["new", str(book)]) == 0
    capsys.readouterr()
    rc, out, err = run_cli(capsys, "push", book, "--port", vboard.port, "--code", CODE)
    assert rc == 2
    assert "raw.xlsx" in err and "optimize" in err
    with BoardClient(vboard.port) as board:
        assert board.status().count == 0  # nothing was sent


def test_wrong_code_is_refused_and_reported(vboard, capsys):
    rc, out, err = run_cli(capsys, "push", "--levels", "5,6,7", "--port", vboard.port, "--code", 1111)
    assert rc == WrongCodeError.exit_code
    assert err.strip() == (f"alm-sheet: error: board on {vboard.port} refused login: "
                           "wrong activation code or pairing key")
    rc, out, err = run_cli(capsys, "board", "mode", "optimized", "--port", vboard.port, "--code", 1111)
    assert rc != 0
    rc, out, err = run_cli(capsys, "board", "status", "--port", vboard.port)
    assert rc == 0 and "mode: default (why: power-on)" in out and "schedule: 0 h" in out


def test_mode_switch_and_status(vboard, capsys):
    rc, out, err = run_cli(capsys, "push", "--levels", "9,9,9", "--port", vboard.port, "--code", CODE, "--no-activate")
    assert rc == 0, err
    rc, out, err = run_cli(capsys, "board", "status", "--port", vboard.port)
    assert "mode: default" in out
    rc, out, err = run_cli(capsys, "board", "mode", "optimized", "--port", vboard.port, "--code", CODE)
    assert rc == 0 and "now in optimized mode" in out
    rc, out, err = run_cli(capsys, "board", "status", "--port", vboard.port)
    assert "level: 9 scheduled, 9 output  [#########...........]" in out
    assert "relay: on" in out
    rc, out, err = run_cli(capsys, "board", "mode", "default", "--port", vboard.port, "--code", CODE)
    rc, out, err = run_cli(capsys, "board", "status", "--port", vboard.port)
    assert "mode: default (why: command)" in out and "9 scheduled, 0 output" in out


def test_set_code_persists_in_eeprom(tmp_path, capsys):
    eeprom = tmp_path / "eeprom.bin"
    with VirtualBoard(code=CODE, eeprom=eeprom) as vb:
        rc, out, err = run_cli(capsys, "board", "set-code", 2468, "--port", vb.port, "--code", CODE)
        assert rc == 0, err
    with VirtualBoard(eeprom=eeprom) as vb:  # power cycle, same EEPROM
        rc, out, err = run_cli(capsys, "push", "--levels", "4", "--port", vb.port, "--code", CODE)
        assert rc == WrongCodeError.exit_code
        rc, out, err = run_cli(capsys, "push", "--levels", "4", "--port", vb.port, "--code", 2468)
        assert rc == 0, err


def test_fail_safe_after_link_timeout_with_accelerated_clock():
    # 600x: one board minute every 0.1 s; a 1-minute link timeout.
    with VirtualBoard(code=CODE, speed=600) as vb:
        with BoardClient(vb.port) as board:
            board.login(CODE)
            board.set_link_timeout(1)
            now = dt.datetime(2024, 7, 1, 12, 0, 0)
            board.push_schedule([12] * 24, start_hour=12, code=CODE, now=now)
        assert vb.wait_for("mode=optimized", 5) is not None
        line = vb.wait_for("reason=link-timeout", 10)
        assert line is not None and "leds=...................." in line and "compressor=off" in line
        # the relay hands back once the compressor has rested its 5 minutes since the take-over
        assert vb.wait_for("reason=link-timeout", 10, also=["relay=off"]) is not None
        with BoardClient(vb.port) as board:
            st = board.status()
            assert st.mode == "default" and st.default_reason == "link-timeout"
            assert st.paired  # no session to lose: the next push needs no new pairing
            assert board.read_schedule() == (12, [12] * 24)  # last good schedule kept


def test_fail_safe_when_schedule_runs_out():
    with VirtualBoard(code=CODE, speed=3600) as vb:  # one board hour per second
        with BoardClient(vb.port) as board:
            board.login(CODE)
            board.set_link_timeout(255)
            board.push_schedule([3, 17], start_hour=6, code=CODE, now=dt.datetime(2024, 7, 1, 6, 59, 0))
        assert vb.wait_for("level=17", 10) is not None
        line = vb.wait_for("reason=schedule-end", 10)
        assert line is not None
        # after the compressor's minimum on or off time
        assert vb.wait_for("reason=schedule-end", 10, also=["relay=off"]) is not None


def test_reply_errors_are_clear(vboard, capsys):
    rc, out, err = run_cli(capsys, "board", "status", "--port", "/dev/no-such-tty")
    assert rc == 5 and "no such port: /dev/no-such-tty" in err
    rc, out, err = run_cli(capsys, "board", "status", "--port", "loop://", "--timeout", "0.05", "--retries", "1")
    assert rc == 5 and "no reply from the board on loop:// to status after 2 tries" in err
    held = serial.Serial(vboard.port, exclusive=True)
    try:
        rc, out, err = run_cli(capsys, "board", "status", "--port", vboard.port)
        assert rc == 5 and f"port {vboard.port} is busy" in err
    finally:
        held.close()
    with pytest.raises(PortError):
        BoardClient("/dev/no-such-tty")
    with pytest.raises(NoReplyError):
        BoardClient("loop://", timeout=0.05, retries=0).status()


def test_board_sim_command_prints_device_first(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "alm_sheet.cli", "board-sim", "--code", "77"],
                            stdout=subprocess.PIPE, text=True)
    try:
        port = proc.stdout.readline().strip()
        assert port.startswith("/dev/pts/")
        first = proc.stdout.readline()
        assert "mode=default reason=power-on" in first and "paired=yes" in first
        with BoardClient(port) as board:
            board.login(77)
            board.set_level(6)  # syncs the clock first, then level 6
        later = [proc.stdout.readline() for _ in range(3)]  # login (last SEQ), clock, level 6
        assert f"hour={dt.datetime.now().hour} " in later[1] and "mode=default" in later[1]
        assert "mode=optimized" in later[2] and "level=6 leds=######.............. relay=on" in later[2]
    finally:
        proc.terminate()
        proc.wait(5)
