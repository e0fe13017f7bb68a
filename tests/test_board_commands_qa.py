"""The board commands as a user meets them (QA round 3): the board clock in the workbook's time
zone, a start hour that has passed, the hand-back limit in `board actuation`, option checks before
the port is opened, `board status` after a reset and after the schedule's end, the lockout's
seconds, a push cut off after its LOAD, `--levels` and `board-sim --key` messages, and board.md's
"Without hardware" block run as written. Real pty, real host build of the firmware, real workbooks.
"""

import datetime as dt
import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path
from zoneinfo import ZoneInfo

import pytest

from alm_sheet.board import BoardClient
from alm_sheet.board.sim import VirtualBoard

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "samples"
CODE = 4321
CHICAGO = ZoneInfo("America/Chicago")


def _seconds_apart(st, wall):
    board = st.hour * 3600 + st.minute * 60 + st.second
    now = wall.hour * 3600 + wall.minute * 60 + wall.second
    d = (now - board) % 86400
    return min(d, 86400 - d)


# ------------------------------------------------------------------ QA 6: the board clock's zone

def test_push_sets_the_board_clock_in_the_workbooks_timezone(utc_machine, chicago_book, vboard, run_cli):
    assert time.strftime("%Z") == "UTC"
    code, out, err = run_cli("push", chicago_book, "--port", vboard.port, "--code", CODE)
    assert code == 0, err
    with BoardClient(vboard.port) as board:
        st = board.status()
    # Chicago is 5 or 6 h behind UTC: the board's clock is Chicago's, not the PC's.
    assert _seconds_apart(st, dt.datetime.now(CHICAGO)) <= 2
    assert "board clock set to" in out and "America/Chicago (the workbook's timezone)" in out
    # The plan's row for Chicago's hour of day went first (the template's day keeps its hours).
    assert st.start_hour in (dt.datetime.now(CHICAGO).hour, (dt.datetime.now(CHICAGO).hour + 1) % 24)


def test_the_push_button_sets_the_board_clock_in_the_workbooks_timezone(utc_machine, chicago_book, vboard,
                                                                       monkeypatch):
    from alm_sheet import xl
    from alm_sheet.workbook import OpenpyxlStore, open_workbook

    monkeypatch.setenv("ALM_SHEET_BOARD_CODE", str(CODE))
    store = OpenpyxlStore(open_workbook(chicago_book), chicago_book.name, chicago_book)
    ok, message = xl.press("push_to_board", store, port=vboard.port)
    assert ok, message
    assert "America/Chicago" in message
    with BoardClient(vboard.port) as board:
        assert _seconds_apart(board.status(), dt.datetime.now(CHICAGO)) <= 2


def test_board_mode_keeps_a_clock_that_push_set(utc_machine, chicago_book, vboard, run_cli):
    """`board mode optimized` and `set-level` must not move a Chicago board clock to the PC's UTC."""
    code, out, err = run_cli("push", chicago_book, "--port", vboard.port, "--code", CODE, "--no-activate")
    assert code == 0, err
    code, out, err = run_cli("board", "mode", "optimized", "--port", vboard.port, "--code", CODE)
    assert code == 0, err
    assert "clock kept" in out
    code, out, err = run_cli("board", "set-level", "4", "--port", vboard.port, "--code", CODE)
    assert code == 0, err
    with BoardClient(vboard.port) as board:
        assert _seconds_apart(board.status(), dt.datetime.now(CHICAGO)) <= 2
    # --tz sets it on purpose: a plan for Tokyo's hours, kept across a reset (which unsets the clock).
    code, out, err = run_cli("push", "--levels", "5,6,7", "--port", vboard.port, "--code", CODE, "--tz", "Asia/Tokyo",
                             "--no-activate")
    assert code == 0, err
    vboard.reset()
    assert vboard.wait_for("reset", 5) is not None
    code, out, err = run_cli("board", "mode", "optimized", "--port", vboard.port, "--code", CODE,
                             "--tz", "Asia/Tokyo")
    assert code == 0, err
    assert "board clock set to" in out and "Asia/Tokyo (--tz)" in out
    with BoardClient(vboard.port) as board:
        assert _seconds_apart(board.status(), dt.datetime.now(ZoneInfo("Asia/Tokyo"))) <= 2


def test_push_levels_says_the_pcs_zone_and_takes_tz(utc_machine, vboard, run_cli):
    code, out, err = run_cli("push", "--levels", "5,6", "--port", vboard.port, "--code", CODE)
    assert code == 0, err
    assert re.search(r"board clock set to \d\d:\d\d UTC \(the PC's local zone", out), out
    code, out, err = run_cli("push", "--levels", "5,6", "--port", vboard.port, "--code", CODE,
                             "--tz", "America/Chicago")
    assert code == 0, err
    assert "America/Chicago (--tz)" in out
    with BoardClient(vboard.port) as board:
        assert _seconds_apart(board.status(), dt.datetime.now(CHICAGO)) <= 2
    code, out, err = run_cli("push", "--levels", "5", "--port", vboard.port, "--code", CODE, "--tz", "Mars/Base")
    assert code == 2 and "--tz: unknown time zone 'Mars/Base'" in err


# ------------------------------------------------------------------ QA 7: a start hour already passed

def test_a_start_hour_that_has_passed_says_tomorrow_and_warns_of_the_link_timeout(vboard, run_cli):
    now = dt.datetime.now()
    past = (now.hour - 2) % 24
    code, out, err = run_cli("push", "--levels", "5,6,7", "--port", vboard.port, "--code", CODE,
                             "--start-hour", past)
    assert code == 0, err
    later = dt.datetime.now()
    if later.hour != now.hour:
        pytest.skip("the hour turned during the push")
    wait = (now.replace(minute=0, second=0, microsecond=0) + dt.timedelta(hours=22)) - later
    h, m = divmod(int(wait.total_seconds() // 60), 60)
    if now.hour >= 2:
        assert f"starts tomorrow at {past:02d}:00 (in {h} h {m:02d} min)" in out \
            or f"starts tomorrow at {past:02d}:00 (in {h} h {m + 1:02d} min)" in out, out
    assert "link timeout (90 min)" in err and "push again" in err and "thermostat" in err
    # Within the link timeout: no warning, and no "tomorrow".
    code, out, err = run_cli("push", "--levels", "5,6,7", "--port", vboard.port, "--code", CODE,
                             "--start-hour", now.hour)
    assert code == 0 and "tomorrow" not in out and "link timeout" not in err


# ------------------------------------------------------------------ QA 8 and 9: board actuation

def test_actuation_keeps_the_boards_hand_back_limit_unless_told_and_warns_when_it_is_off(vboard, run_cli):
    """QA 8 (safety): a limit set at installation survives a later `board actuation` that leaves
    --hand-back-f out (today's code switched it off silently); `--hand-back-f off` switches it off,
    and the confirmation always says the state."""
    code, out, err = run_cli("board", "actuation", "relay", "--min-on", 7, "--hand-back-f", 82,
                             "--port", vboard.port, "--code", CODE)
    assert code == 0, err
    assert "minimum on 7 min" in out and "room hand-back above 81." in out and "warning" not in err
    code, out, err = run_cli("board", "actuation", "pwm", "--port", vboard.port, "--code", CODE)
    assert code == 0, err
    # the limit and the minimum on time the board had are kept; the output mode is what was given
    assert "output pwm, compressor minimum on 7 min, off 5 min, room hand-back above 81." in out
    assert "warning" not in err
    code, out, err = run_cli("board", "status", "--port", vboard.port)
    assert "room hand-back above 81." in out
    code, out, err = run_cli("board", "actuation", "relay", "--hand-back-f", "off", "--port", vboard.port,
                             "--code", CODE)
    assert code == 0, err
    assert "room hand-back off" in out
    assert len(err.strip().splitlines()) == 1 and "warning" in err and "--hand-back-f" in err


class _WarmRoom:
    """A room sensor reading a steady 78 °F (the board is real, only its sensor input is fixed)."""

    def advance(self, seconds, power_fraction):
        pass

    def read_f(self):
        return 78.0


def test_push_warns_when_the_board_has_a_room_sensor_but_no_hand_back_limit(chicago_book, run_cli):
    """The issue's high-temperature override: a board with a sensor and no limit would keep the
    thermostat out however warm the room gets; push says so with the command that sets one (the
    workbook's comfort top + 4 °F) and is quiet once a limit is set."""
    with VirtualBoard(code=CODE, room=_WarmRoom()) as vb:
        for _ in range(50):  # until the board has averaged the sensor's first readings
            if "no sensor" not in run_cli("board", "status", "--port", vb.port)[1]:
                break
            time.sleep(0.1)
        code, out, err = run_cli("push", chicago_book, "--port", vb.port, "--code", CODE)
        assert code == 0, err
        assert re.search(r"the board has a room sensor \(7[78]\.\d °F\) but no hand-back limit", err), err
        command = err.split("set one with '")[1].split("'")[0]
        assert command == f"alm-sheet board actuation relay --hand-back-f 79 --port {vb.port} --code CODE"
        assert run_cli(*shlex.split(command)[1:], "--code", CODE)[0] == 0
        code, out, err = run_cli("push", chicago_book, "--port", vb.port, "--code", CODE)
        assert code == 0 and "hand-back" not in err, err
    with VirtualBoard(code=CODE) as vb:  # no sensor: nothing to set
        code, out, err = run_cli("push", chicago_book, "--port", vb.port, "--code", CODE)
        assert code == 0 and "hand-back" not in err, err


@pytest.mark.parametrize("option, value, message", [
    ("--min-on", "0", "--min-on: 0 min is outside 1..15"),
    ("--min-off", "16", "--min-off: 16 min is outside 1..15"),
    ("--hand-back-f", "140", "--hand-back-f: 140 °F is outside 50..120"),
    ("--hand-back-f", "nan", "--hand-back-f: nan °F is outside 50..120"),
])
def test_actuation_ranges_are_checked_before_the_port_is_opened(option, value, message, run_cli):
    code, out, err = run_cli("board", "actuation", "relay", option, value, "--port", "/dev/nonexistent",
                             "--code", CODE)
    assert code == 2 and message in err, err


# ------------------------------------------------------------------ QA 17: board status

def test_status_after_a_reset_says_the_clock_is_not_set(vboard, run_cli):
    code, out, err = run_cli("push", "--levels", "5,6,7", "--port", vboard.port, "--code", CODE)
    assert code == 0, err
    vboard.reset()
    assert vboard.wait_for("reset", 5) is not None
    code, out, err = run_cli("board", "status", "--port", vboard.port)
    assert code == 0, err
    clock = next(line for line in out.splitlines() if line.startswith("clock:"))
    assert "(not set: the board plays nothing until the next push)" in clock
    schedule = next(line for line in out.splitlines() if line.startswith("schedule:"))
    assert schedule.startswith("schedule: 3 h from ") and "kept" in schedule and "0 h left" not in schedule


def test_status_after_the_schedule_ended_gives_no_index_past_its_end(run_cli):
    with VirtualBoard(code=CODE, speed=3600) as vb:
        with BoardClient(vb.port) as board:
            board.push_schedule([5], code=CODE)
        assert vb.wait_for("reason=schedule-end", 10) is not None
        time.sleep(1.5)  # more board hours pass
        code, out, err = run_cli("board", "status", "--port", vb.port)
    schedule = next(line for line in out.splitlines() if line.startswith("schedule:"))
    assert "index" not in schedule and "over" in schedule and "ended at" in schedule, schedule


# ------------------------------------------------------------------ QA 18: the lockout

def test_the_lockout_message_carries_the_seconds_left(vboard, run_cli):
    for _ in range(3):
        run_cli("push", "--levels", "5", "--port", vboard.port, "--code", 1111)
    code, out, err = run_cli("push", "--levels", "5", "--port", vboard.port, "--code", CODE)
    assert code == 5, err
    assert re.search(r"locked out .*try again in \d+ s", err), err
    assert "see 'board status'" not in err
    code, out, err = run_cli("board", "status", "--port", vboard.port)
    assert "see 'board status'" not in out


# ------------------------------------------------------------------ QA 21: a push cut off after its LOAD

class _CutAfterLoad:
    """The real pty of a virtual board, cut once the LOAD frame has gone out and been answered:
    ``kill``: the board is killed (SIGKILL) just before (``"write"``) or just after (``"read"``)
    the read-back's READ frame goes out, so the write or the read finds the port gone;
    ``"silent"``: every later frame is lost on the line (the board never answers again)."""

    def __init__(self, ser, vb, how):
        self.ser, self.vb, self.how, self.loaded = ser, vb, how, False
        self.name = ser.name

    def _kill(self):
        self.vb.proc.kill()
        self.vb.proc.wait()
        time.sleep(0.1)

    def write(self, data):
        read = len(data) > 5 and data[5] == 0x06
        if self.loaded and self.how == "silent":
            return len(data)
        if read and self.loaded and self.how == "write":
            self._kill()
        self.loaded = self.loaded or (len(data) > 5 and data[5] == 0x05)
        self.pending = read and self.loaded and self.how == "read"
        return self.ser.write(data)

    def flush(self):
        self.ser.flush()
        if getattr(self, "pending", False):  # the READ is on the wire: the reply never comes
            self.pending = False
            self._kill()

    def __getattr__(self, name):
        return getattr(self.ser, name)


@pytest.mark.parametrize("how", ["write", "read", "silent"])
def test_a_push_cut_off_after_the_load_says_the_board_may_hold_the_plan(how, monkeypatch, run_cli):
    import alm_sheet.board.client as client

    real_open = client._open_port
    with VirtualBoard(code=CODE) as vb:
        monkeypatch.setattr(client, "_open_port", lambda url, timeout: _CutAfterLoad(real_open(url, timeout), vb, how))
        code, out, err = run_cli("push", "--levels", ",".join(["17"] * 48), "--port", vb.port, "--code", CODE,
                                 "--timeout", "0.05", "--retries", "0")
    assert code == 5
    assert err.strip().endswith("the board may already hold the new plan; push again to be sure"), err
    assert ("no reply" if how == "silent" else "lost the port") in err
    assert "readiness to read" not in err and "returned no data" not in err and "Errno" not in err
    assert len(err.strip().splitlines()) == 1


# ------------------------------------------------------------------ QA 20, 22: messages

@pytest.mark.parametrize("levels, message", [
    ("1,2,3,21", "alm-sheet: error: --levels: level 21 at hour 3 is outside 0..20"),
    ("1,x", "alm-sheet: error: --levels: '1,x': expected comma-separated whole numbers 0..20"),
    (",", "alm-sheet: error: --levels: no levels given"),
])
def test_levels_messages_name_the_option_once(levels, message, run_cli):
    code, out, err = run_cli("push", "--levels", levels, "--port", "/dev/nonexistent", "--code", CODE)
    assert code == 2 and err.strip() == message


@pytest.mark.parametrize("key, env, message", [
    ("12", None, "alm-sheet: error: --key: the pairing key must be 32 hex digits (128 bits)"),
    ("zz" * 16, None, "alm-sheet: error: --key: the pairing key must be 32 hex digits (128 bits)"),
    (None, "12", "alm-sheet: error: $ALM_SHEET_BOARD_KEY: the pairing key must be 32 hex digits (128 bits)"),
])
def test_board_sim_says_a_malformed_key_is_malformed(key, env, message, monkeypatch, run_cli):
    monkeypatch.setenv("ALM_SHEET_BOARD_KEY", env) if env else monkeypatch.delenv("ALM_SHEET_BOARD_KEY")
    code, out, err = run_cli("board-sim", "--code", "1", *(("--key", key) if key else ()))
    assert code == 2 and err.strip() == message


# ------------------------------------------------------------------ QA 10: board.md's block, as written

def _doc_block(path, heading):
    text = path.read_text(encoding="utf-8")
    section = text.split(heading, 1)[1]
    return section.split("```", 2)[1].strip("\n").splitlines()


def test_board_md_without_hardware_block_runs_as_written(tmp_path):
    """Every command of the block, in a fresh folder: board-sim in the background (its own
    terminal in the docs), the others in order with its device in place of /dev/pts/3."""
    lines = _doc_block(ROOT / "docs" / "board.md", "## Without hardware: the virtual board")
    cli = f"{shlex.quote(sys.executable)} -m alm_sheet.cli"
    env = {k: v for k, v in os.environ.items() if k != "ALM_SHEET_BOARD_KEY"}  # the block must export it
    env["PYTHONPATH"] = str(ROOT)
    script, sim = [], None
    for line in lines:
        command = line.split("#", 1)[0].strip()
        if not command:
            continue
        assert command.startswith(("alm-sheet ", "export ")), command
        if command.startswith("alm-sheet board-sim"):
            sim = command
        else:
            script.append(command)
    assert sim is not None
    exports = "\n".join(c for c in script if c.startswith("export "))
    proc = subprocess.Popen(["bash", "-c", f"{exports}\nexec {sim.replace('alm-sheet', cli, 1)}"], cwd=tmp_path,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = proc.stdout.readline().strip()
        assert port.startswith("/dev/"), proc.stderr.read() if proc.poll() is not None else port
        body = "\n".join(c.replace("alm-sheet ", cli + " ").replace("/dev/pts/3", port) for c in script)
        done = subprocess.run(["bash", "-e", "-c", body], cwd=tmp_path, env=env, capture_output=True, text=True,
                              timeout=300)
        assert done.returncode == 0, done.stderr
        assert "read back and verified" in done.stdout and "mode: optimized" in done.stdout
    finally:
        proc.terminate()
        proc.wait(10)


# ------------------------------------------------------------------ QA 19: docs/run.md's example lines

def test_run_md_example_lines_are_what_run_and_run_report_print(tmp_path, vboard, run_cli):
    """The sample day's 15:00..17:00 on the simulated clock (the command docs/run.md names)."""
    import shutil

    text = (ROOT / "docs" / "run.md").read_text(encoding="utf-8")
    text = re.sub(r"\n\s*", " ", text)  # wrapped lines joined
    book = tmp_path / "hot.xlsx"
    shutil.copy(SAMPLES / "ercot_houston_2023-08-15_hot.xlsx", book)
    book.chmod(0o644)
    code, out, err = run_cli("run", "--settings", book, "--prices",
                             SAMPLES / "prices" / "ercot_hubs_DA_RT_hourly_2020-2024_JunSep.csv",
                             "--location", "HB_HOUSTON", "--port", vboard.port, "--code", CODE, "--clock", "sim",
                             "--start", "2023-08-15T15:00", "--steps", 3, "--log", tmp_path / "r.sqlite")
    assert code == 0, err
    hour_16 = next(line for line in out.splitlines() if line.startswith("2023-08-15 16:00-05:00"))
    assert f"`{hour_16}`" in text
    code, out, err = run_cli("run-report", tmp_path / "r.sqlite", "-o", tmp_path / "run.xlsx")
    assert code == 0, err
    wrote = out.strip().splitlines()[-1].replace(str(tmp_path / "run.xlsx"), "run.xlsx")
    assert f"`{wrote}`" in text
    headline = wrote.split(", ", 2)[2]  # 'cost settled + estimated ...'
    assert f"`{headline}`" in text


def test_push_refuses_a_workbook_whose_timezone_is_unknown(tmp_path, chicago_book, run_cli):
    import shutil

    import openpyxl

    book = tmp_path / "central.xlsx"
    shutil.copy(chicago_book, book)
    wb = openpyxl.load_workbook(book)
    sheet, cell = next(iter(wb.defined_names["timezone"].destinations))
    wb[sheet][cell.replace("$", "")] = "Central"
    wb.save(book)
    code, out, err = run_cli("push", book, "--port", "/dev/nonexistent", "--code", CODE)
    assert code == 2, err
    assert "Inputs!B" in err and "(timezone): " in err and "'Central'" in err and "America/Chicago" in err
