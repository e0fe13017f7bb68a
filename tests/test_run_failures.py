"""`alm-sheet run` / `run-report` refusing what cannot work: a report over its own log, a
one-shot run whose plan never reached the board (exit code of the failure), a wrong activation
code (stops the service), a location the ISO does not have, a price file from another year; and
the season file parsed once, not every hour."""

import csv
import datetime as dt
import subprocess
import sys
import threading
from pathlib import Path
from zoneinfo import ZoneInfo

import openpyxl
import pytest

from alm_sheet.board.sim import VirtualBoard
from alm_sheet.runlog import RunLog
from test_run_inputs import args, step_rows, tmp  # noqa: F401  (tmp: the fixture)

ROOT = Path(__file__).resolve().parents[1]
TZ = ZoneInfo("America/Chicago")


def log_rows(tmp):
    with RunLog.open(tmp / "run.sqlite", lock=False) as log:
        return log.rows(), log.events()


# ---------------------------------------------------------------- run-report output (QA 1)

def test_run_report_never_replaces_the_log(tmp, run_cli):
    with VirtualBoard(code=4321) as vb:
        code, _, err = run_cli(*args(tmp, vb.port, "--start", "2023-08-15T06:00", "--once"))
    assert code == 0, err
    log = tmp / "run.sqlite"
    before = log.read_bytes()
    code, out, err = run_cli("run-report", log, "-o", log)
    assert code == 2 and out == ""
    assert err == f"alm-sheet: error: {log}: the report workbook would overwrite the input {log}\n"
    code, _, err = run_cli("run-report", log, "-o", tmp / "report.csv")
    assert code == 2 and err == f"alm-sheet: error: {tmp / 'report.csv'}: the report workbook must end in .xlsx\n"
    code, _, err = run_cli("run-report", log, "-o", tmp)
    assert code == 2 and "must be a file name, not a folder" in err
    assert log.read_bytes() == before and len(step_rows(tmp)) == 1  # the history is intact
    assert sorted(p.name for p in tmp.iterdir()) == ["prices.csv", "run.sqlite", "settings.xlsx"]  # no .lock left
    code, out, err = run_cli("run-report", log, "-o", tmp / "report.xlsx")
    assert code == 0, err
    assert openpyxl.load_workbook(tmp / "report.xlsx").sheetnames[:2] == ["Run", "Events"]


# ---------------------------------------------------------------- exit codes of one-shot runs (QA 6)

def test_wrong_activation_code_once_exits_6_and_says_so(tmp, run_cli):
    with VirtualBoard(code=4321) as vb:
        a = args(tmp, vb.port, "--start", "2023-08-15T06:00", "--once")
        a[a.index("4321")] = "1111"
        code, out, err = run_cli(*a)
    assert code == 6
    assert err.startswith("alm-sheet: error: stopped: wrong activation code (") and err.count("\n") == 1
    assert "check --code or $ALM_SHEET_BOARD_CODE" in err
    assert "board unreachable" not in out + err and "wrong activation code" in out
    (row,), events = log_rows(tmp)
    assert row["level_sent"] is None and row["board_ack"] == "no ack"
    board = [e["message"] for e in events if e["kind"] == "board"]
    assert len(board) == 1 and board[0].startswith("wrong activation code (")
    assert [e["message"] for e in events if e["kind"] == "stop"] == [
        "service stopped (wrong activation code) after 1 hour(s)"]


def test_wrong_activation_code_on_the_first_step_stops_the_endless_service(tmp):
    with VirtualBoard(code=4321) as vb:
        a = [str(v) for v in args(tmp, vb.port, "--start", "2023-08-15T06:00")]
        a[a.index("4321")] = "1111"
        # No --once, no --steps: without the stop this would run the season through (time limit).
        proc = subprocess.run([sys.executable, "-m", "alm_sheet.cli", *a], cwd=ROOT, capture_output=True,
                              text=True, timeout=60)
    assert proc.returncode == 6, proc.stderr
    assert "alm-sheet run: stopped (wrong activation code); 1 hour(s) logged" in proc.stdout
    assert len(step_rows(tmp)) == 1


def test_steps_that_cannot_reach_the_board_exit_5(tmp, run_cli):
    code, out, err = run_cli(*args(tmp, tmp / "no-such-port", "--start", "2023-08-15T06:00", "--steps", "2"))
    assert code == 5
    assert err.startswith("alm-sheet: error: the last hour pushed no plan: board unreachable after 2 attempt(s): ")
    assert str(tmp / "no-such-port") in err and err.count("\n") == 1
    assert [r[1] for r in step_rows(tmp)] == ["step", "step"]  # both hours logged, the service did not stop


def test_offline_with_an_empty_cache_exits_5(tmp, run_cli, monkeypatch):
    monkeypatch.setenv("ALM_SHEET_CACHE_DIR", str(tmp / "cache"))
    monkeypatch.setenv("ALM_SHEET_CONFIG", str(tmp / "none.ini"))
    a = args(tmp, "/dev/null", "--start", "2023-08-15T06:00", "--once", "--offline")
    a[a.index("--prices"):a.index("--prices") + 2] = ["--iso", "ercot"]
    code, out, err = run_cli(*a)
    assert code == 5
    assert err.startswith("alm-sheet: error: the last hour pushed no plan: no plan to push: ERCOT DA HB_HOUSTON "
                          "2023-08-15: not in the cache")
    (row,), events = log_rows(tmp)
    assert row["board_ack"] == "nothing to send"
    failures = [(e["kind"], e["message"]) for e in events if e["kind"] not in ("start", "stop")]
    assert [k for k, _ in failures] == ["price", "price", "plan"]
    assert failures[0][1].startswith("price download failed: ERCOT DA HB_HOUSTON 2023-08-15: not in the cache")


# ---------------------------------------------------------------- location of the ISO (QA 7)

def test_location_the_iso_does_not_have_is_refused_up_front(tmp, run_cli):
    a = args(tmp, "/dev/null", "--start", "2023-08-15T06:00", "--once")
    a[a.index("--prices"):a.index("--prices") + 2] = ["--iso", "isone"]
    code, out, err = run_cli(*a)
    assert code == 2
    assert err == ("alm-sheet: error: --location: 'HB_HOUSTON' is not one of the ISO-NE locations; e.g. .H.INTERNAL_HUB, "
                   ".Z.MAINE, .Z.NEWHAMPSHIRE, .Z.VERMONT (all: 'alm-sheet locations --iso isone')\n")
    a[a.index("isone")] = "ercot"
    a[a.index("HB_HOUSTON")] = "hb_houston"
    code, _, err = run_cli(*a)
    assert code == 2 and "'hb_houston' is not one of the ERCOT locations; did you mean HB_HOUSTON?" in err
    assert not (tmp / "run.sqlite").exists()


# ---------------------------------------------------------------- a price file from another year (QA 8)

def test_price_file_without_the_current_days_is_refused(tmp, run_cli):
    a = args(tmp, "/dev/null", "--once")
    a[a.index("sim")] = "real"  # the file is of 2023: today is not in it
    code, _, err = run_cli(*a)
    assert code == 2 and err.count("\n") == 1
    today = dt.datetime.now(TZ).date()
    assert err.startswith(f"alm-sheet: error: {tmp / 'prices.csv'}: no HB_HOUSTON price for ")
    assert str(today) in err and "it has 2023-07-29 to 2023-08-16" in err
    assert err.endswith("replay it with --clock sim --start 2023-07-29T01:00\n")
    # the simulated clock too, when its start is after the file
    code, _, err = run_cli(*args(tmp, "/dev/null", "--start", "2024-01-10T06:00", "--once"))
    assert code == 2 and "no HB_HOUSTON price for 2024-01-10..2024-01-11 (America/Chicago)" in err
    assert not (tmp / "run.sqlite").exists()


def test_service_running_past_the_end_of_the_file_says_so_every_hour(tmp, run_cli):
    with VirtualBoard(code=4321) as vb:
        code, out, err = run_cli(*args(tmp, vb.port, "--start", "2023-08-16T23:00", "--steps", "3"))
    assert code == 0, err  # the plans still reach the board, forecast from the last day of the file
    rows, events = log_rows(tmp)
    assert [r["hour_local"][:16] for r in rows] == ["2023-08-16T23:00", "2023-08-17T00:00", "2023-08-17T01:00"]
    assert all(r["board_ack"] == "ack" for r in rows)
    price_events = [(e["hour_utc"], e["message"]) for e in events if e["kind"] == "price"]
    assert [h for h, _ in price_events] == [rows[2]["hour_utc"]]
    assert price_events[0][1].startswith(f"price file unusable: {tmp / 'prices.csv'}: no HB_HOUSTON price for "
                                         "2023-08-17..2023-08-18")
    assert rows[2]["price_source"].endswith("(cached)") and "price file unusable" in out


# ---------------------------------------------------------------- the file read once (QA 24)

def test_price_file_is_parsed_again_only_when_it_changes(tmp):
    from alm_sheet.service import FilePrices, HOUR, Outdoor, RunConfig, SimClock, run
    from alm_sheet.settings import Settings

    prices = FilePrices(tmp / "prices.csv", "HB_HOUSTON", TZ)
    start = dt.datetime(2023, 8, 15, 6, tzinfo=TZ)

    def hours(first, n, board):
        cfg = RunConfig(settings=Settings(), prices=prices, outdoor=Outdoor(TZ, constant_f=95.0), port=board.port,
                        log_path=tmp / "run.sqlite", code=4321, backoff_s=(0.0,), say=lambda line: None)
        return run(cfg, SimClock(first, TZ), until=first + n * HOUR, stop=threading.Event())

    with VirtualBoard(code=4321) as vb:
        assert hours(start, 3, vb).hours == 3
        assert prices.reads == 1  # three hourly steps, one parse
        # A corrected RT price of 08:00 arrives in the file: the 09:00 step must see it.
        with open(tmp / "prices.csv", newline="") as fh:
            table = list(csv.reader(fh))
        for r in table:
            if r[0] == "2023-08-15T08:00:00-05:00" and r[2] == "RT" and r[3] == "HB_HOUSTON":
                r[4] = "999.5"
        with open(tmp / "prices.csv", "w", newline="") as fh:
            csv.writer(fh).writerows(table)
        assert hours(start + 3 * HOUR, 2, vb).hours == 2
        assert prices.reads == 2
    rows, _ = log_rows(tmp)
    assert len(rows) == 5 and all(r["board_ack"] == "ack" for r in rows)
    assert (rows[3]["price_source"], rows[3]["price_used_per_mwh"]) == ("RT just cleared", pytest.approx(999.5))
    assert rows[2]["rt_settled_per_mwh"] == pytest.approx(999.5)  # the 08:00 row settles at the corrected price


def test_log_that_is_one_of_the_inputs_is_refused(tmp, run_cli):
    for victim in ("prices.csv", "settings.xlsx"):
        before = (tmp / victim).read_bytes()
        a = args(tmp, "/dev/null", "--start", "2023-08-15T06:00", "--once")
        a[a.index(tmp / "run.sqlite")] = tmp / victim
        code, _, err = run_cli(*a)
        assert code == 2
        assert err == f"alm-sheet: error: {tmp / victim}: the run log would overwrite the input {tmp / victim}\n"
        assert (tmp / victim).read_bytes() == before
