"""push: windows of long plans, MPC levels, stale plans, option checks, a closed pipe; board-sim's
EEPROM file (real pty, real workbooks, the real host build)."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from clock_helpers import at_one_hour

from alm_sheet.board import BoardClient
from alm_sheet.board.sim import VirtualBoard
from alm_sheet.workbook import read_named_values

SAMPLES = Path(__file__).resolve().parents[1] / "samples"
CODE = 4321


@pytest.fixture(scope="module")
def week_books(tmp_path_factory):
    """The 168-h sample week optimized, and the same week with only MPC results."""
    from alm_sheet.cli import main

    folder = tmp_path_factory.mktemp("books")
    week = folder / "week.xlsx"
    shutil.copy(SAMPLES / "ercot_houston_2023-08-10_week_da_rt.xlsx", week)
    week.chmod(0o644)
    assert main(["optimize", str(week)]) == 0
    week_mpc = folder / "week_mpc.xlsx"
    shutil.copy(SAMPLES / "ercot_houston_2023-08-10_week_da_rt.xlsx", week_mpc)
    week_mpc.chmod(0o644)
    assert main(["mpc", str(week_mpc)]) == 0
    return week, week_mpc


def test_long_plan_pushes_a_window_and_names_it(week_books, vboard, run_cli):
    week, _ = week_books
    levels = read_named_values(week, "level_elastic")
    hour, (code, out, err) = at_one_hour(lambda: run_cli("push", week, "--port", vboard.port, "--code", CODE,
                                                          "--from-hour", 24, "--hours", 12, "--no-activate"))
    assert code == 0, err
    # Row 24 is 2023-08-11 00:00: it keeps its hour of day (rows before now's hour are over today).
    skip = hour if hour < 12 else 0
    assert f"pushed {12 - skip} h from {skip:02d}:00 ({week}, hours {24 + skip}..35 of 168 = 2023-08-11 {skip:02d}:00 on)" \
        in out
    with BoardClient(vboard.port) as board:
        assert board.read_schedule() == (skip, levels[24 + skip:36])
    # Default: the plan does not cover now, so 48 hours from its first row at now's hour of day.
    hour, (code, out, err) = at_one_hour(lambda: run_cli("push", week, "--port", vboard.port, "--code", CODE))
    assert code == 0, err
    assert f"pushed 48 h from {hour:02d}:00 ({week}, hours {hour}..{hour + 47} of 168" in out
    with BoardClient(vboard.port) as board:
        assert board.read_schedule()[1] == levels[hour:hour + 48]


def test_a_day_planned_in_advance_keeps_its_hours_of_day(tmp_path, vboard, run_cli):
    book = tmp_path / "hot.xlsx"
    shutil.copy(SAMPLES / "ercot_houston_2023-08-15_hot.xlsx", book)
    book.chmod(0o644)
    assert run_cli("optimize", book)[0] == 0
    levels = read_named_values(book, "level_elastic")
    hour, (code, out, err) = at_one_hour(lambda: run_cli("push", book, "--port", vboard.port, "--code", CODE))
    assert code == 0, err
    assert f"pushed {24 - hour} h from {hour:02d}:00" in out.splitlines()[0]
    assert err == (f"alm-sheet: note: the plan is for 2023-08-15 and does not cover now: row {hour} "
                   f"(2023-08-15 {hour:02d}:00) starts at {hour:02d}:00, so each level keeps its hour of day "
                   "(--from-hour picks another row)\n")
    with BoardClient(vboard.port) as board:
        assert board.read_schedule() == (hour, levels[hour:])
    # --start-hour says when the board starts: the row of that hour of day goes first.
    code, out, err = run_cli("push", book, "--port", vboard.port, "--code", CODE, "--start-hour", 19,
                             "--no-activate")
    assert code == 0, err
    assert "pushed 5 h from 19:00" in out and "row 19 (2023-08-15 19:00) starts at 19:00" in err
    with BoardClient(vboard.port) as board:
        assert board.read_schedule() == (19, levels[19:])
    # Given a row, no note: the user picked it.
    code, out, err = run_cli("push", book, "--port", vboard.port, "--code", CODE, "--from-hour", 0)
    assert code == 0 and err == ""


def test_a_plan_without_the_hour_of_day_is_refused(tmp_path, run_cli):
    import openpyxl

    book = tmp_path / "morning.xlsx"
    wb = openpyxl.load_workbook(SAMPLES / "ercot_houston_2023-08-15_hot.xlsx")
    for row in wb["Hourly"].iter_rows(min_row=4 + 6):  # keep 00:00..05:00
        for cell in row:
            cell.value = None
    wb.save(book)
    assert run_cli("optimize", book)[0] == 0
    code, out, err = run_cli("push", book, "--port", "loop://", "--start-hour", 12)
    assert code == 2 and err == (f"alm-sheet: error: {book}: the plan (2023-08-15 00:00 to 2023-08-15 05:00) has "
                                 "no row at 12:00, the hour the board starts: pick one with --from-hour\n")
    code, out, err = run_cli("push", book, "--port", "loop://", "--start-hour", 24)
    assert code == 2 and err == "alm-sheet: error: --start-hour: start hour 24 is outside 0..23\n"


@pytest.mark.parametrize("argv, message", [
    (["board", "set-code", "70000"], "NEW_CODE: activation code 70000 is outside 0..65535"),
    (["board", "set-code", "12a"], "NEW_CODE: activation code '12a' is not a number"),
    (["board", "set-code", "2468", "--code", "70000"], "--code: activation code 70000 is outside 0..65535"),
    (["board", "set-level", "21"], "LEVEL: level 21 is outside 0..20"),
    (["board", "set-level", "-1"], "LEVEL: level -1 is outside 0..20"),
    (["board", "mode", "default", "--code", "-5"], "--code: activation code -5 is outside 0..65535"),
])
def test_board_errors_name_the_argument_typed(run_cli, argv, message):
    # Checked before the port: the (missing) port is never opened.
    code, out, err = run_cli(*argv, "--port", "/dev/no-such-tty")
    assert code == 2 and out == "" and err == f"alm-sheet: error: {message}\n"


def test_code_from_the_environment_is_named_as_such(run_cli, monkeypatch):
    monkeypatch.setenv("ALM_SHEET_BOARD_CODE", "123456")
    code, out, err = run_cli("board", "set-level", "3", "--port", "/dev/no-such-tty")
    assert code == 2 and err == "alm-sheet: error: $ALM_SHEET_BOARD_CODE: activation code 123456 is outside 0..65535\n"


@pytest.mark.parametrize("args, message", [
    (["--from-hour", "200"], "{book}: --from-hour 200 is outside the plan's 168 hours (0..167)"),
    (["--from-hour", "160", "--hours", "12"], "{book}: --hours 12 from hour 160 runs past the plan's 168 hours"),
    (["--hours", "49"], "--hours: must be 1..48 (what the board holds), not 49"),
])
def test_bad_windows_are_refused_with_the_file_name(week_books, run_cli, args, message):
    week, _ = week_books
    code, out, err = run_cli("push", week, "--port", "loop://", *args)
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("alm-sheet: error: " + message.format(book=week))


def test_mpc_levels_are_pushed_on_request(week_books, vboard, run_cli):
    _, day_mpc = week_books
    code, out, err = run_cli("push", day_mpc, "--port", vboard.port, "--code", CODE)
    assert code == 2 and "--levels-name mpc_level" in err and str(day_mpc) in err
    code, out, err = run_cli("push", day_mpc, "--port", vboard.port, "--code", CODE, "--levels-name", "mpc_level",
                             "--from-hour", 100, "--hours", 5, "--no-activate")
    assert code == 0, err
    with BoardClient(vboard.port) as board:
        assert board.read_schedule()[1] == read_named_values(day_mpc, "mpc_level")[100:105]


def test_push_refuses_a_plan_whose_inputs_were_edited(week_books, tmp_path, run_cli):
    import openpyxl

    week, _ = week_books
    edited = tmp_path / "edited.xlsx"
    wb = openpyxl.load_workbook(week)
    wb["Hourly"]["B4"].value = 999.0  # a price changed by hand after optimize
    wb.save(edited)
    code, out, err = run_cli("push", edited, "--port", "loop://")
    # Refused as stale (the workbook's inputs stamp) or as a plan for other hours: one line naming the file.
    assert code == 2 and out == "" and err.count("\n") == 1
    assert err.startswith(f"alm-sheet: error: {edited}: ") and "run 'alm-sheet optimize'" in err


@pytest.mark.parametrize("option, value, message", [
    ("--timeout", "0", "--timeout: must be a number of seconds above 0 and at most 60, not 0"),
    ("--timeout", "-1", "--timeout: must be a number of seconds above 0 and at most 60, not -1"),
    ("--timeout", "nan", "--timeout: must be a number of seconds above 0"),
    ("--retries", "-1", "--retries: must be 0..100 resends, not -1"),
])
def test_link_options_are_checked_before_the_port(run_cli, option, value, message):
    for argv in (["push", "--levels", "3,4"], ["board", "status"]):
        code, out, err = run_cli(*argv, "--port", "/dev/no-such-tty", option, value)
        assert code == 2 and err.startswith("alm-sheet: error: " + message), err


def test_too_many_levels_name_the_option(run_cli):
    code, out, err = run_cli("push", "--levels", ",".join(["5"] * 50), "--port", "loop://")
    assert code == 2 and err.strip() == ("alm-sheet: error: --levels: 50 levels; the board takes 1..48 "
                                         "(pick some with --from-hour/--hours)")


def test_closed_pipe_after_a_push_is_not_a_traceback(vboard):
    proc = subprocess.Popen([sys.executable, "-m", "alm_sheet.cli", "push", "--levels", "5,6", "--port", vboard.port,
                             "--code", str(CODE)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # like '| head -0': the reader is gone before we print
    err = proc.stderr.read().decode()
    assert proc.wait(30) == 0
    assert "Traceback" not in err and "BrokenPipe" not in err and err == ""
    with BoardClient(vboard.port) as board:
        assert board.read_schedule()[1] == [5, 6]


def sim(*args):
    return subprocess.run([sys.executable, "-m", "alm_sheet.cli", "board-sim", *map(str, args)],
                          capture_output=True, text=True, timeout=30)


def test_board_sim_refuses_an_eeprom_it_cannot_keep_or_read(tmp_path):
    not_a_folder = tmp_path / "file.txt"
    not_a_folder.write_text("x")
    proc = sim("--eeprom", not_a_folder / "eeprom.bin", "--code", 1)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip() == (f"alm-sheet: error: board-sim: cannot read "
                                   f"{not_a_folder / 'eeprom.bin'}: Not a directory")
    garbage = tmp_path / "garbage.bin"
    garbage.write_bytes(b"not an eeprom\n" * 5)
    proc = sim("--eeprom", garbage)
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"alm-sheet: error: board-sim: {garbage} is not an EEPROM image (expected 256 bytes)"
    foreign = tmp_path / "foreign.bin"
    foreign.write_bytes(bytes(range(256)))
    proc = sim("--eeprom", foreign)
    assert proc.returncode == 2 and "has no valid pairing record" in proc.stderr
    assert garbage.read_bytes() == b"not an eeprom\n" * 5 and foreign.read_bytes() == bytes(range(256))
    with pytest.raises(Exception, match="virtual board did not start: board-sim: .* is not an EEPROM image"):
        VirtualBoard(eeprom=garbage).start()


def test_set_code_is_reported_only_when_the_eeprom_file_keeps_it(tmp_path, run_cli):
    eeprom = tmp_path / "ee" / "eeprom.bin"
    eeprom.parent.mkdir()
    with VirtualBoard(code=CODE, eeprom=eeprom) as vb:
        shutil.rmtree(eeprom.parent)  # the folder vanishes under the running board
        eeprom.parent.write_text("now a file")
        code, out, err = run_cli("board", "set-code", 2468, "--port", vb.port, "--code", CODE,
                                 "--timeout", "0.2", "--retries", "1")
        assert code == 5 and "changed" not in out
        assert vb.proc.wait(5) == 5
        assert "cannot save the EEPROM" in vb.proc.stderr.read()


@pytest.mark.parametrize("sheet,cell,value", [("Inputs", "B7", 5.0), ("Hourly", "D10", 99.0), ("Inputs", "B14", 77.0)])
def test_push_refuses_a_plan_made_from_other_inputs(tmp_path, capsys, sheet, cell, value):
    """Any input the plan depends on (Pmax, an outdoor temperature, the comfort zone) makes it stale."""
    import openpyxl

    from alm_sheet.cli import main
    from alm_sheet.workbook import optimize_workbook

    book = tmp_path / "edited.xlsx"
    optimize_workbook(Path(__file__).resolve().parents[1] / "samples" / "ercot_houston_2023-08-15_hot.xlsx", book)
    wb = openpyxl.load_workbook(book)
    wb[sheet][cell] = value
    wb.save(book)
    assert main(["push", str(book), "--port", "loop://"]) == 2
    err = capsys.readouterr().err
    assert "stale: the inputs changed since the plan was made" in err and str(book) in err
