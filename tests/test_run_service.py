"""`alm-sheet run`: a simulated day against the virtual board (host firmware build on a real
pty) and ERCOT-format prices from a real HTTP server on 127.0.0.1; then the same day with the
price server failing for three hours, the board unplugged for two (its pty gone), and the
service killed (SIGKILL) and restarted mid-day."""

import csv
import datetime as dt
import io
import os
import re
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import openpyxl
import pytest

from alm_sheet.actuation import delivered_power_kw
from alm_sheet.board.sim import VirtualBoard
from fixtures.prices.server import FIXTURES, Response

ROOT = Path(__file__).resolve().parents[1]
BOOK = ROOT / "samples" / "ercot_houston_2023-08-15_hot.xlsx"  # Pmax 20 kW, KIAH temperatures of the day
CODE = "4321"
START = "2023-08-15T01:00"  # the first step needs the RT of 00:00-01:00, the first hour in the fixtures
P_MAX_KW = 20.0
RT_LIST = "/ercot/misapp/servlets/IceDocListJsonWS"


def fixture_rt_hourly():
    """HB_HOUSTON RT of 2023-08-15 read straight from the fixture zips: {hour: mean $/MWh}."""
    quarters = {}
    for path in (FIXTURES / "ercot" / "docs").glob("9294*.zip"):
        with zipfile.ZipFile(path) as zf:
            for name in zf.namelist():
                for r in csv.DictReader(io.StringIO(zf.read(name).decode())):
                    if r["SettlementPointName"] == "HB_HOUSTON" and r["DeliveryDate"] == "08/15/2023":
                        key = (int(r["DeliveryHour"]) - 1, int(r["DeliveryInterval"]))
                        quarters[key] = float(r["SettlementPointPrice"])
    hours = {}
    for (h, _), p in quarters.items():
        hours.setdefault(h, []).append(p)
    assert all(len(v) == 4 for v in hours.values()) and len(hours) == 24
    return {h: sum(v) / 4 for h, v in hours.items()}


@pytest.fixture
def env(tmp_path, monkeypatch, price_server):
    """The shared price server (conftest), one HTTP attempt per download: the failure hours
    below make the server answer 500, and a retry would only slow the test."""
    monkeypatch.setenv("ALM_SHEET_HTTP_RETRIES", "1")
    shutil.copy(BOOK, tmp_path / "settings.xlsx")
    return tmp_path, price_server


def run_args(tmp, port, *extra):
    return ["run", "--settings", tmp / "settings.xlsx", "--iso", "ercot", "--location", "HB_HOUSTON",
            "--port", port, "--code", CODE, "--clock", "sim", "--start", START, "--log", tmp / "run.sqlite",
            "--backoff", "0,0", "--board-timeout", "0.2", "--board-retries", "1", *extra]


def rows(tmp):
    with sqlite3.connect(tmp / "run.sqlite") as conn:
        conn.row_factory = sqlite3.Row
        return [dict(r) for r in conn.execute("SELECT * FROM steps ORDER BY hour_utc")]


def events(tmp):
    with sqlite3.connect(tmp / "run.sqlite") as conn:
        conn.row_factory = sqlite3.Row
        return [dict(r) for r in conn.execute("SELECT * FROM events ORDER BY id")]


def board_levels(lines):
    """{board clock hour: level it output last in that hour} from the virtual board's state lines."""
    out = {}
    for line in lines:
        m = re.search(r"mode=(\w+) .*hour=(\d+) .*level=(\d+)", line)
        if m:
            out[int(m.group(2))] = int(m.group(3)) if m.group(1) == "optimized" else None
    return out


def local_hour(row):
    return dt.datetime.fromisoformat(row["hour_local"]).hour


def expected_hours():
    first = dt.datetime.fromisoformat(START + ":00-05:00")
    return [(first + dt.timedelta(hours=k)).isoformat() for k in range(24)]


def check_accounting(log_rows, rt):
    """Realised cost == Σ price × energy the board delivers for the level actually sent (min on/off
    included, issue #11: at most the level's level/20·Pmax), and for an hour whose push was not
    acknowledged what the board ran on its own (its last plan's level, else the thermostat's
    estimate: never $0, issue #14 item 10); prices are what was published. Once settled, the
    hour's cost at RT is kept beside it."""
    total = 0.0
    for r in log_rows:
        if r["level_sent"] is not None:
            assert 0 <= r["energy_board_kwh"] <= r["level_sent"] * P_MAX_KW / 20 + 1e-12
            total += r["price_used_per_mwh"] * r["energy_board_kwh"] / 1000
        elif r["kind"] == "step":
            energy = r["energy_board_kwh"] if r["energy_board_kwh"] is not None else r["power_est_kw"]
            assert r["power_sent_kw"] is None and r["cost_hour_usd"] == pytest.approx(
                r["price_used_per_mwh"] * energy / 1000)
            total += r["price_used_per_mwh"] * energy / 1000
        assert r["cost_so_far_usd"] == pytest.approx(total, abs=1e-9)
        if r["kind"] == "step" and r["rt_settled_per_mwh"] is not None:
            energy = r["energy_board_kwh"] if r["energy_board_kwh"] is not None else r["power_est_kw"]
            assert r["cost_settled_usd"] == pytest.approx(r["rt_settled_per_mwh"] * energy / 1000)
        h = local_hour(r)
        if r["kind"] == "step" and r["price_source"] == "RT just cleared":
            # the RT price of the hour that ended just before (never a later one)
            assert r["price_used_per_mwh"] == pytest.approx(rt[(h - 1) % 24])
        if r["rt_settled_per_mwh"] is not None and dt.datetime.fromisoformat(r["hour_local"]).day == 15:
            assert r["rt_settled_per_mwh"] == pytest.approx(rt[h])
    return total


def test_simulated_day_against_the_virtual_board(env, run_cli):
    tmp, server = env
    rt = fixture_rt_hourly()
    with VirtualBoard(code=int(CODE)) as vb:
        code, out, err = run_cli(*run_args(tmp, vb.port, "--steps", "24"))
        lines = list(vb.lines)
    assert code == 0, err
    log_rows = rows(tmp)
    assert [r["hour_local"] for r in log_rows] == expected_hours()
    assert all(r["kind"] == "step" and r["board_ack"] == "ack" and r["board_mode"] == "optimized"
               for r in log_rows)
    assert all(r["level_sent"] == r["level_planned"] == r["board_level"] for r in log_rows)
    seen = board_levels(lines)
    assert {local_hour(r): r["level_sent"] for r in log_rows} == seen  # what the board itself showed
    # the cost counts what the board delivers for the day's levels (its first hour waits 5 min)
    assert [r["energy_board_kwh"] for r in log_rows] == pytest.approx(
        delivered_power_kw([r["level_sent"] for r in log_rows], P_MAX_KW).tolist())
    total = check_accounting(log_rows, rt)
    assert total == pytest.approx(log_rows[-1]["cost_so_far_usd"]) and total > 1.0
    # DA for tomorrow is used only from 14:00: before that the late window hours are forecast
    by_hour = {local_hour(r): r for r in log_rows}
    assert by_hour[13]["window_forecast_h"] > 0 and by_hour[14]["window_forecast_h"] == 0
    assert [e["kind"] for e in events(tmp)] == ["start", "stop"]
    assert out.count("sent level") == 24 and "24 hour(s) logged" in out

    code, out, _ = run_cli("run-report", tmp / "run.sqlite", "-o", tmp / "report.xlsx")
    assert code == 0 and "24 hour(s)" in out
    wb = openpyxl.load_workbook(tmp / "report.xlsx")
    assert {"Run", "Events", "MPC", "MPC plans"} <= set(wb.sheetnames)
    assert len(wb["MPC"]._charts) == 1 and len(wb["MPC plans"]._charts) == 1
    levels = [c.value for c in wb["MPC"]["G"][18:42]]
    assert levels == [r["level_sent"] for r in log_rows]

    # Run again over the same day: every hour is logged, nothing is duplicated or re-sent.
    code, out, _ = run_cli(*run_args(tmp, "/dev/nonexistent-board", "--steps", "24"))
    assert code == 0 and len(rows(tmp)) == 24 and "0 hour(s) logged" in out


def _wait_rows(tmp, n, proc, timeout=60):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if (tmp / "run.sqlite").exists() and len(rows(tmp)) >= n:
                return
        except sqlite3.OperationalError:  # the service is creating the tables or writing a row
            pass
        assert proc.poll() is None, proc.stdout.read()
        time.sleep(0.02)
    raise AssertionError(f"fewer than {n} rows after {timeout} s")


def test_failures_price_server_board_unplugged_and_kill_restart(env, run_cli):
    tmp, server = env
    rt = fixture_rt_hourly()
    link = tmp / "ttyALM0"  # a stable name, as udev gives /dev/serial/by-id/...
    eeprom = tmp / "eeprom.bin"
    good_list = server.routes[RT_LIST]
    boards = []

    def plug():
        vb = VirtualBoard(code=int(CODE), eeprom=eeprom).start()
        boards.append(vb)
        if link.is_symlink():
            link.unlink()
        link.symlink_to(vb.port)
        return vb

    vb = plug()
    price_down = {3, 4, 5}  # hours (local) the price server answers 500
    unplugged = {8, 9}
    try:
        # Hours 01..11 one at a time (as a systemd timer would run `--once`).
        for hour in range(1, 12):
            server.routes[RT_LIST] = Response(500, b"down") if hour in price_down else good_list
            if hour == min(unplugged):
                vb.stop()
                link.unlink()
            if hour == max(unplugged) + 1:
                vb = plug()
            code, _, err = run_cli(*run_args(tmp, str(link), "--once"))
            # An hour whose plan did not reach the board fails the one-shot run (a timer sees it);
            # the price server being down does not: the cached prices still gave a plan.
            assert code == (5 if hour in unplugged else 0), err
            if hour in unplugged:
                assert err.startswith("alm-sheet: error: the last hour pushed no plan: board unreachable "
                                      "after 3 attempt(s): no such port: ") and str(link) in err
            assert len(rows(tmp)) == hour
        # Then continuously from 12:00, killed with SIGKILL mid-day, and restarted.
        cmd = [sys.executable, "-m", "alm_sheet.cli"] + [str(a) for a in run_args(tmp, str(link), "--steps", "24",
                                                                                  "--speed", "36000")]
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                env=os.environ.copy())
        _wait_rows(tmp, 14, proc)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        killed_at = len(rows(tmp))
        assert killed_at < 24
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stderr
        assert f"{24 - killed_at} hour(s) logged" in proc.stdout
        lines = [line for b in boards for line in b.lines]
    finally:
        for b in boards:
            b.stop()

    log_rows = rows(tmp)
    assert [r["hour_local"] for r in log_rows] == expected_hours()  # 24 rows, no duplicate, none lost
    by_hour = {local_hour(r): r for r in log_rows}
    ev = events(tmp)
    price_events = {local_hour(by_hour_row) for e in ev if e["kind"] == "price"
                    for by_hour_row in log_rows if by_hour_row["hour_utc"] == e["hour_utc"]}
    board_events = {local_hour(r) for e in ev if e["kind"] == "board" for r in log_rows
                    if r["hour_utc"] == e["hour_utc"]}
    assert price_events == price_down and board_events == unplugged
    for h in price_down:
        assert "price download failed" in by_hour[h]["events"] and "HTTP 500" in by_hour[h]["events"]
        assert by_hour[h]["price_source"].endswith("(cached)")
        assert by_hour[h]["board_ack"] == "ack"  # the plan still reached the board
    for h in unplugged:
        assert by_hour[h]["level_sent"] is None and by_hour[h]["board_ack"] == "no ack"
        assert "no such port" in by_hour[h]["events"]
    # The board's fail-safe: the last plan for the first hour, then (link timeout 90 min) the thermostat.
    assert by_hour[8]["power_basis"].startswith("board on its last plan")
    assert by_hour[9]["power_basis"].startswith("thermostat")
    assert by_hour[10]["board_ack"] == "ack" and by_hour[10]["board_mode"] == "optimized"
    assert [e["kind"] for e in ev].count("start") == 11 + 2
    sent = {local_hour(r): r["level_sent"] for r in log_rows if r["level_sent"] is not None}
    seen = board_levels(lines)
    assert all(seen[h] == lvl for h, lvl in sent.items())
    assert len(sent) == 22
    total = check_accounting(log_rows, rt)
    assert log_rows[-1]["cost_so_far_usd"] == pytest.approx(total)
    # RT of the failure hours settled once the server was back
    assert all(by_hour[h]["rt_settled_per_mwh"] == pytest.approx(rt[h]) for h in price_down)


def test_sigterm_stops_cleanly_between_steps(env):
    tmp, _ = env
    with VirtualBoard(code=int(CODE)) as vb:
        cmd = [sys.executable, "-m", "alm_sheet.cli"] + [str(a) for a in run_args(tmp, vb.port, "--speed", "18000")]
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=os.environ.copy())
        _wait_rows(tmp, 2, proc)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "SIGTERM received; stopping after this step" in err
    n = len(rows(tmp))
    assert n >= 2 and f"stopped (stop requested); {n} hour(s) logged" in out
    assert events(tmp)[-1]["kind"] == "stop"
    assert all(r["board_ack"] == "ack" for r in rows(tmp))


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_before_the_last_of_steps_fails_the_run(env, sig, code):
    # `--steps 24` stopped after a few hours did not do what was asked: a script must see it.
    tmp, _ = env
    with VirtualBoard(code=int(CODE)) as vb:
        cmd = [sys.executable, "-m", "alm_sheet.cli"] + [str(a) for a in run_args(tmp, vb.port, "--steps", "24",
                                                                                  "--speed", "18000")]
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=os.environ.copy())
        _wait_rows(tmp, 3, proc)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=30)
    n = len(rows(tmp))
    assert proc.returncode == code, err
    assert 3 <= n < 24 and f"stopped (stop requested); {n} hour(s) logged" in out
    last = err.strip().splitlines()[-1]
    assert last == (f"alm-sheet: error: interrupted by {sig.name} after {n} step(s), {24 - n} hour(s) left "
                    "(the same command resumes after the last logged hour)")
    assert all(r["board_ack"] == "ack" for r in rows(tmp))
