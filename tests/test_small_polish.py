"""The small items of issue #14 beyond what tests/test_polish_small.py covers: the time zone of an
imported price file across DST, location suggestions for every ISO (fetch and run), every option's
help and default, one solver list, a comfort value in the wrong column, an Excel date serial among
date-times, °C-looking indoor temperatures (command line and button), the board's lockout,
board-sim's supervision of its board process and `run`'s lock file."""

import argparse
import datetime as dt
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import openpyxl
import pytest

from alm_sheet.cli import build_parser
from alm_sheet.workbook import read_named_values

ROOT = Path(__file__).resolve().parents[1]


def new_book(run_cli, path):
    code, _, err = run_cli("new", path)
    assert code == 0, err
    return path


# ---------------------------------------------------------------- fetch --file: the data's time zone

def write_tidy(path, first, offset, location, n=24, price=30.0):
    lines = ["timestamp,interval_min,market,location,price_per_mwh,source"]
    for k in range(n):
        t = first + dt.timedelta(hours=k)
        lines.append(f"{t:%Y-%m-%dT%H:%M:%S}{offset},60,DA,{location},{price + k:.2f},test")
    path.write_text("\n".join(lines) + "\n")
    return path


def test_fetch_file_in_the_workbooks_zone_keeps_it_quietly(tmp_path, run_cli):
    book = new_book(run_cli, tmp_path / "tx.xlsx")
    csv = write_tidy(tmp_path / "hou.csv", dt.datetime(2023, 8, 15), "-05:00", "HB_HOUSTON")
    code, _, err = run_cli("fetch", "--file", csv, "--into", book, "--market", "da")
    assert code == 0, err
    assert read_named_values(book, "timezone") == ["America/Chicago"]
    assert "timezone" not in err


def test_fetch_file_across_dst_uses_the_found_zone(tmp_path, run_cli):
    # 2023-11-05 in California: 25 hours, -07:00 then -08:00; the hour column must read back.
    book = new_book(run_cli, tmp_path / "fall.xlsx")
    lines = ["timestamp,interval_min,market,location,price_per_mwh,source"]
    start = dt.datetime(2023, 11, 5, 7, 0, tzinfo=dt.timezone.utc)  # 00:00 PDT
    from zoneinfo import ZoneInfo

    for k in range(25):
        t = (start + dt.timedelta(hours=k)).astimezone(ZoneInfo("America/Los_Angeles"))
        lines.append(f"{t.isoformat()},60,DA,TH_NP15_GEN-APND,{20 + k},test")
    (tmp_path / "np15.csv").write_text("\n".join(lines) + "\n")
    code, _, err = run_cli("fetch", "--file", tmp_path / "np15.csv", "--into", book, "--market", "da")
    assert code == 0, err
    assert read_named_values(book, "timezone") == ["America/Los_Angeles"]
    hours = [h for h in read_named_values(book, "hour_start") if h is not None]
    assert len(hours) == 25 and hours[1] == hours[2] == dt.datetime(2023, 11, 5, 1, 0)


# ---------------------------------------------------------------- location suggestions

@pytest.mark.parametrize("iso, typed, meant", [
    ("caiso", "SP15", "TH_SP15_GEN-APND"),
    ("caiso", "np15", "TH_NP15_GEN-APND"),
    ("ercot", "HOUSTON", "HB_HOUSTON"),
    ("isone", "NEMASSBOST", ".Z.NEMASSBOST"),
    ("nyiso", "NYC", "N.Y.C."),
    ("nyiso", "HUDSON VALLEY", "HUD VL"),
    ("ercot", "HOU", "HB_HOUSTON"),
    ("ercot", "north", "HB_NORTH"),
    ("isone", "BOSTON", ".Z.NEMASSBOST"),
    ("isone", "MAINE", ".Z.MAINE"),
    ("nyiso", "CAPITAL", "CAPITL"),
    ("nyiso", "Long Island", "LONGIL"),
])
def test_unknown_location_suggests_close_names(iso, typed, meant, run_cli, tmp_path):
    code, _, err = run_cli("fetch", "--iso", iso, "--location", typed, "--date", "2023-08-15", "-o",
                           tmp_path / "p.csv")
    assert code == 2 and err.count("\n") == 1
    assert "did you mean" in err and meant in err.split("did you mean", 1)[1]


def test_run_suggests_the_same_close_names(run_cli, tmp_path):
    code, _, err = run_cli("run", "--settings", ROOT / "samples" / "ercot_houston_2023-08-15_hot.xlsx", "--iso",
                           "caiso", "--location", "SP15", "--port", "loop://", "--offline", "--once",
                           "--log", tmp_path / "run.sqlite")
    assert code == 2 and "did you mean" in err and "TH_SP15_GEN-APND" in err
    assert not (tmp_path / "run.sqlite").exists()


# ---------------------------------------------------------------- help texts

def _subparsers(parser, prefix=()):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            for name, sub in action.choices.items():
                yield prefix + (name,), sub, helps.get(name)
                yield from _subparsers(sub, prefix + (name,))


def _default_texts(default):
    if isinstance(default, bool):
        return []
    if isinstance(default, (int, float)):
        return [f"{default:g}", str(default)]
    if isinstance(default, (tuple, list)):
        return [",".join(f"{v:g}" for v in default)]
    if str(default).startswith(str(ROOT)):  # a file of the checkout, shown relative to it
        return [str(Path(default).relative_to(ROOT))]
    return [str(default)]


def test_every_option_of_every_command_has_help_and_shows_its_default():
    problems = []
    for path, sub, sub_help in _subparsers(build_parser()):
        cmd = " ".join(path)
        if not sub_help:
            problems.append(f"{cmd}: no help line")
        for action in sub._actions:
            if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            name = "/".join(action.option_strings) or action.dest
            if not action.help or action.help == argparse.SUPPRESS:
                problems.append(f"{cmd} {name}: no help text")
                continue
            texts = _default_texts(action.default)
            if action.default is None or not texts or not action.option_strings:
                continue
            shown = sub._get_formatter()._expand_help(action)
            if "default" not in shown or not any(t in shown for t in texts):
                problems.append(f"{cmd} {name}: default {action.default!r} not shown in {shown!r}")
    assert not problems, "\n".join(problems)


def test_solver_choices_are_one_list():
    parser = build_parser()
    choices = {}
    for path, sub, _ in _subparsers(parser):
        for action in sub._actions:
            if "--solver" in action.option_strings:
                choices[" ".join(path)] = tuple(action.choices)
    assert {"optimize", "report", "mpc", "backtest", "run"} <= set(choices)
    assert len(set(choices.values())) == 1, choices
    assert set(next(iter(choices.values()))) == {"auto", "cbc", "highs"}


# ---------------------------------------------------------------- messages naming cells

def test_comfort_max_typed_in_the_min_column_names_that_cell(tmp_path, run_cli):
    # A maximum typed one column too far left: Hourly E9 (comfort_min_hourly_f) holds 78, above the
    # Inputs maximum of 75. The cell holding the typed value is the one to name.
    book = new_book(run_cli, tmp_path / "c.xlsx")
    wb = openpyxl.load_workbook(book)
    wb["Hourly"]["E9"] = 78
    wb.save(book)
    code, _, err = run_cli("optimize", book)
    assert code == 2 and "Hourly!E9" in err and "78" in err


def test_an_excel_date_serial_among_date_times_gets_a_hint(tmp_path, run_cli):
    book = new_book(run_cli, tmp_path / "serial.xlsx")
    wb = openpyxl.load_workbook(book)
    cell = wb["Hourly"]["A10"]
    cell.value, cell.number_format = 45153.25, "General"  # 2023-08-15 06:00 typed over a date
    wb.save(book)
    code, _, err = run_cli("optimize", book)
    assert code == 2 and err.count("\n") == 1
    assert "Hourly!A10" in err and "Excel date serial" in err and "2023-08-15 06:00" in err
    assert "yyyy-mm-dd hh:mm" in err


# ---------------------------------------------------------------- °C-looking temperatures

def test_comfort_limits_in_celsius_are_warned_about(tmp_path, run_cli):
    book = new_book(run_cli, tmp_path / "c.xlsx")
    wb = openpyxl.load_workbook(book)
    ws = wb["Inputs"]
    ws["B13"], ws["B14"] = 21, 24  # comfort_min_f, comfort_max_f as °C
    wb["Hourly"]["F9"] = 25  # and one per-hour maximum
    wb.save(book)
    code, out, err = run_cli("optimize", book)
    assert code == 0, err
    line = next(x for x in err.splitlines() if x.startswith("alm-sheet: warning:") and "indoor" in x)
    assert "Inputs!B13 (comfort_min_f) = 21" in line and "Inputs!B14 (comfort_max_f) = 24" in line
    assert "°C" in line and "69.8 °F" in line


def test_a_button_shows_the_warning_in_its_status(tmp_path, run_cli):
    from alm_sheet import xl
    from alm_sheet.workbook import OpenpyxlStore, open_workbook

    book = new_book(run_cli, tmp_path / "b.xlsx")
    wb = openpyxl.load_workbook(book)
    wb["Inputs"]["B12"] = 22  # t_set_f as °C
    wb.save(book)
    ok, message = xl.press("optimize", OpenpyxlStore(open_workbook(book), book.name, book))
    assert ok and message.startswith("optimized 24 h") and "warning:" in message and "t_set_f" in message


def test_a_plain_fahrenheit_day_has_no_warning(tmp_path, run_cli):
    book = new_book(run_cli, tmp_path / "f.xlsx")
    code, out, err = run_cli("optimize", book)
    assert code == 0 and "warning" not in err


# ---------------------------------------------------------------- the board

def test_the_third_wrong_code_says_locked_out(run_cli):
    from alm_sheet.board.sim import VirtualBoard

    with VirtualBoard(code=4321) as vb:
        errs = []
        for _ in range(3):
            code, _, err = run_cli("push", "--levels", "5", "--port", vb.port, "--code", 1111)
            assert code == 6
            errs.append(err)
    assert all("wrong activation code" in e for e in errs)
    assert "locked out" not in errs[0] + errs[1]
    assert "locked out" in errs[2] and "30 s" in errs[2]


def _board_sim(code):
    proc = subprocess.Popen([sys.executable, "-m", "alm_sheet.cli", "board-sim", "--code", str(code)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    port = proc.stdout.readline().strip()
    assert port.startswith("/dev/"), port
    deadline = time.monotonic() + 5
    children = []
    while not children and time.monotonic() < deadline:
        text = Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()
        children = [int(p) for p in text]
        time.sleep(0.05)
    assert len(children) == 1
    return proc, children[0]


def _gone(pid, timeout=5.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except FileNotFoundError:
            return True
        if state == "Z":
            return True
        time.sleep(0.05)
    return False


def test_board_sim_stops_when_its_board_process_dies():
    proc, board = _board_sim(78)
    try:
        os.kill(board, signal.SIGKILL)
        rc = proc.wait(10)
        err = proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert rc == 5
    assert err.startswith("alm-sheet: error: ") and "virtual board" in err and "SIGKILL" in err


def test_the_board_process_dies_with_board_sim():
    proc, board = _board_sim(79)
    try:
        proc.kill()  # SIGKILL: no handler of ours runs
        proc.wait(5)
        assert _gone(board), "the virtual board outlived board-sim"
    finally:
        if not _gone(board, 0):
            os.kill(board, signal.SIGKILL)


# ---------------------------------------------------------------- run's lock file

def test_run_removes_its_lock_file_after_a_clean_stop(tmp_path, run_cli):
    import shutil

    from test_run_inputs import args, tmp as _tmp  # noqa: F401
    from alm_sheet.board.sim import VirtualBoard

    shutil.copy(ROOT / "samples" / "ercot_houston_2023-08-15_hot.xlsx", tmp_path / "settings.xlsx")
    lines = ["timestamp,interval_min,market,location,price_per_mwh,source"]
    for k in range(48):
        t = dt.datetime(2023, 8, 15) + dt.timedelta(hours=k)
        for market in ("DA", "RT"):
            lines.append(f"{t:%Y-%m-%dT%H:%M:%S}-05:00,60,{market},HB_HOUSTON,{30 + k % 24},test")
    (tmp_path / "prices.csv").write_text("\n".join(lines) + "\n")
    with VirtualBoard(code=4321) as vb:
        code, out, err = run_cli(*args(tmp_path, vb.port, "--start", "2023-08-15T06:00", "--steps", "2"))
    assert code == 0, err
    assert (tmp_path / "run.sqlite").is_file()
    assert not (tmp_path / "run.sqlite.lock").exists()


def test_the_log_lock_still_excludes_a_second_writer(tmp_path):
    from alm_sheet.runlog import LogBusyError, RunLog

    path = tmp_path / "run.sqlite"
    with RunLog.open(path):
        assert (tmp_path / "run.sqlite.lock").exists()
        with pytest.raises(LogBusyError):
            RunLog.open(path)
    assert not (tmp_path / "run.sqlite.lock").exists()
    with RunLog.open(path):  # free again after the first closed
        with pytest.raises(LogBusyError):
            RunLog.open(path)


def test_removing_the_lock_file_never_lets_two_writers_in(tmp_path):
    # Threads contend for the lock (flock is per open file, so threads exclude each other like
    # processes): the file removed on release must never leave two holders.
    import threading

    from alm_sheet.runlog import LogBusyError, _lock, _unlock

    path = tmp_path / "run.sqlite"
    state = {"holders": 0, "max": 0, "taken": 0}
    guard = threading.Lock()

    def contend():
        for _ in range(500):
            try:
                lock = _lock(path)
            except LogBusyError:
                continue
            with guard:
                state["holders"] += 1
                state["taken"] += 1
                state["max"] = max(state["max"], state["holders"])
            time.sleep(0.0002)
            with guard:
                state["holders"] -= 1
            _unlock(lock)

    threads = [threading.Thread(target=contend) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert state["taken"] > 0 and state["max"] == 1
    assert not (tmp_path / "run.sqlite.lock").exists()
