"""State feedback and online adaptation in `alm-sheet run` on the virtual board (host firmware
build on a real pty): the board's room sensor of the closed-loop twin (`board-sim --room`),
stale and missing readings, `--room-temp FILE|CMD`, and `run --adapt` learning the true γ."""

import datetime as dt
import sys
from zoneinfo import ZoneInfo

import pytest

from alm_sheet.board.client import BoardClient
from alm_sheet.board.room import RoomModel, RoomParams
from alm_sheet.board.sim import VirtualBoard
from alm_sheet.runlog import RunLog
from alm_sheet.service.inputs import Outdoor
from alm_sheet.thermal import next_temperature_f
from alm_sheet.weather import read_weather
from test_run_inputs import ROOT, args, tmp  # noqa: F401 - the tmp fixture: settings and a price file

TZ = ZoneInfo("America/Chicago")
WEATHER = ROOT / "samples" / "weather" / "ercot_houston_dallas_temperature_hourly_2020-2024_JunSep_plus_winter_events.csv"
P_MAX_KW = 20.0


def kiah():
    return Outdoor(TZ, weather=read_weather(WEATHER, "KIAH"))


def twin_room(gamma=-1.1, start="2023-08-15T06:00", t_initial=74.0):
    outdoor = kiah()
    return RoomModel(RoomParams(0.8, gamma, p_max_kw=P_MAX_KW), outdoor.at,
                     dt.datetime.fromisoformat(start).replace(tzinfo=TZ), t_initial)


def wait_line(proc, prefix, timeout_s=15.0):
    """The first line board-sim prints that starts with ``prefix`` (None after ``timeout_s``):
    a line that never comes fails the test instead of hanging it. Lines are read by a thread
    (the text stream buffers ahead, so select() on it could miss a line already read)."""
    import queue
    import threading
    import time

    lines = queue.Queue()

    def pump():
        for text in proc.stdout:
            lines.put(text)
        lines.put(None)

    threading.Thread(target=pump, daemon=True).start()
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            line = lines.get(timeout=max(0.01, deadline - time.monotonic()))
        except queue.Empty:
            return None
        if line is None:
            return None
        if line.startswith(prefix):
            return line
        if time.monotonic() > deadline:
            return None


def log_rows(tmp):
    with RunLog.open(tmp / "run.sqlite", lock=False) as log:
        return log.rows(), log.events(), log.adaptations()


def test_status_reply_carries_the_room_of_the_twin_and_old_boards_none():
    with VirtualBoard(code=4321) as vb, BoardClient(vb.port) as board:
        assert board.status().room_temp_f is None  # the firmware has no sensor: 20 bytes, as before
    room = twin_room()
    with VirtualBoard(code=4321, room=room, room_tz=TZ) as vb, BoardClient(vb.port) as board:
        assert board.status().room_temp_f == pytest.approx(74.0)
        board.push_schedule([10] * 24, code=4321, now=dt.datetime(2023, 8, 15, 6, 0, 0))
        st = board.read_room(4321, dt.datetime(2023, 8, 15, 7, 0, 0))
        # One hour at level 10 (10 kW) on the true plant (γ −1.1), KIAH's 06:00 temperature.
        want = next_temperature_f(74.0, kiah().at(dt.datetime(2023, 8, 15, 6, tzinfo=TZ)), 10.0, 0.8, -1.1)
        assert st.room_temp_f == pytest.approx(want, abs=0.006) and st.room_age_min == 0
        assert f"room: {st.room_temp_f:.2f} °F (0 min old)" in st.lines()


def test_closed_loop_twin_run_starts_each_hour_from_the_measured_room(tmp, run_cli):
    with VirtualBoard(code=4321, room=twin_room(), room_tz=TZ) as vb:
        code, out, err = run_cli(*args(tmp, vb.port, "--start", "2023-08-15T06:00", "--steps", "5",
                                       "--weather", WEATHER, "--station", "KIAH"))
    assert code == 0, err
    rows, events, _ = log_rows(tmp)
    assert [r["room_temp_source"] for r in rows] == ["board"] * 5
    assert all(r["temp_start_f"] == r["room_temp_measured_f"] for r in rows)
    for before, after in zip(rows, rows[1:]):
        p = before["level_sent"] * P_MAX_KW / 20
        # The room really ran the level the board acknowledged, on the true plant (γ −1.1) ...
        assert after["room_temp_measured_f"] == pytest.approx(
            next_temperature_f(before["room_temp_measured_f"], before["t_out_f"], p, 0.8, -1.1), abs=0.006)
        # ... while the workbook's model (γ −1.5) predicted more cooling: both are kept side by side.
        assert after["room_temp_predicted_f"] == pytest.approx(before["temp_end_f"])
        assert after["room_temp_predicted_f"] == pytest.approx(
            next_temperature_f(before["room_temp_measured_f"], before["t_out_f"], p, 0.8, -1.5))
        if p > 0:
            assert after["room_temp_predicted_f"] < after["room_temp_measured_f"] - 0.1
    assert "measured (board)" in out
    assert not [e for e in events if e["kind"] == "room"]


def test_a_stale_board_reading_falls_back_to_the_model_and_says_so(tmp, run_cli):
    with VirtualBoard(code=4321, room=twin_room(), room_tz=TZ, room_sensor_age_min=45) as vb:
        code, out, err = run_cli(*args(tmp, vb.port, "--start", "2023-08-15T06:00", "--steps", "2", "--t-out", "90"))
    assert code == 0, err
    rows, events, _ = log_rows(tmp)
    assert [r["room_temp_source"] for r in rows] == ["model", "model"]
    assert all(r["room_temp_measured_f"] is None for r in rows)
    assert rows[1]["temp_start_f"] == pytest.approx(rows[0]["temp_end_f"])  # the prediction carried on
    room = [e["message"] for e in events if e["kind"] == "room"]
    assert len(room) == 2 and room[0].startswith("stale board reading 74.00 °F (45 min old, limit 30 min)")


def test_room_temp_file_fresh_missing_stale_implausible_on_the_virtual_board(tmp, run_cli):
    readings = tmp / "room.csv"
    readings.write_text("timestamp,temp_f\n"
                        "2023-08-15T06:10:00-05:00,73.10\n"  # after 06:00: nothing yet at the first step
                        "2023-08-15T06:55:00-05:00,73.40\n"  # fresh at 07:00
                        "2023-08-15T08:58:00-05:00,150.0\n"  # 08:00: 06:55 is stale; 09:00: implausible
                        "2023-08-15T09:50:00-05:00,74.60\n"
                        "2023-08-15T09:55:00-05:00,not-a-number\n"  # a line half-written by the logger
                        "2023-08-15T09:59:00-05:00,\n")  # a dropout: no reading
    with VirtualBoard(code=4321) as vb:
        code, out, err = run_cli(*args(tmp, vb.port, "--start", "2023-08-15T06:00", "--steps", "5", "--t-out", "90",
                                       "--room-temp", readings))
        assert code == 0, err
        readings.unlink()  # the logger's file is gone
        code, out2, err = run_cli(*args(tmp, vb.port, "--start", "2023-08-15T11:00", "--once", "--t-out", "90",
                                        "--room-temp", readings))
        assert code == 0, err
    rows, events, _ = log_rows(tmp)
    got = [(r["hour_local"][11:16], r["room_temp_source"], r["room_temp_measured_f"]) for r in rows]
    assert got == [("06:00", "model", None), ("07:00", "file", 73.4), ("08:00", "model", None),
                   ("09:00", "model", None), ("10:00", "file", 74.6), ("11:00", "model", None)]
    by_hour = {r["hour_local"][11:16]: r for r in rows}
    assert by_hour["07:00"]["temp_start_f"] == 73.4 and by_hour["10:00"]["temp_start_f"] == 74.6
    # The plan at 07:00 was solved from the measured room, not from the prediction.
    assert by_hour["07:00"]["room_temp_predicted_f"] == pytest.approx(by_hour["06:00"]["temp_end_f"])
    assert by_hour["07:00"]["room_temp_predicted_f"] != pytest.approx(73.4, abs=0.01)
    room = {e["hour_utc"]: e["message"] for e in events if e["kind"] == "room"}
    messages = [room[by_hour[h]["hour_utc"]] for h in ("06:00", "08:00", "09:00", "11:00")]
    assert messages[0].startswith("no reading (") and "no reading at or before 2023-08-15 11:00 UTC" in messages[0]
    assert messages[1].startswith("stale file reading 73.40 °F (65 min old, limit 30 min)")
    assert messages[2].startswith("implausible file reading 150 °F (outside 40..110)")
    assert messages[3].startswith("no reading (") and "room.csv" in messages[3]
    assert all(m.endswith("the model's prediction is used") for m in messages)
    assert len(room) == 4


def test_room_temp_command(tmp, run_cli):
    with VirtualBoard(code=4321) as vb:
        code, out, err = run_cli(*args(tmp, vb.port, "--start", "2023-08-15T06:00", "--once", "--t-out", "90",
                                       "--room-temp", f"{sys.executable} -c 'print(76.25)'"))
        assert code == 0, err
        code, out, err = run_cli(*args(tmp, vb.port, "--start", "2023-08-15T07:00", "--once", "--t-out", "90",
                                       "--room-temp", f"{sys.executable} -c 'import sys; sys.exit(3)'"))
        assert code == 0, err
    rows, events, _ = log_rows(tmp)
    assert [(r["room_temp_source"], r["room_temp_measured_f"]) for r in rows] == [("command", 76.25), ("model", None)]
    # QA2 D9: a model hour's line shows start -> end as a measured one does, not the end alone
    assert f"room {rows[1]['temp_start_f']:.2f} °F predicted (model) -> {rows[1]['temp_end_f']:.2f} °F" in out
    assert [e["message"] for e in events if e["kind"] == "room"] == [
        f"no reading ({sys.executable} exited with 3); the model's prediction is used"]


def test_run_adapt_learns_the_true_gamma_on_the_twin(tmp, run_cli):
    """The workbook says γ = −1.5; the twin's room has −1.1. After 12 measured hours the adapter
    proposes models, accepts those that predict the recent hours better, and plans with them."""
    with VirtualBoard(code=4321, room=twin_room(), room_tz=TZ) as vb:
        code, out, err = run_cli(*args(tmp, vb.port, "--start", "2023-08-15T06:00", "--steps", "30",
                                       "--weather", WEATHER, "--station", "KIAH", "--adapt", "--adapt-min-hours", "12"))
    assert code == 0, err
    rows, events, checks = log_rows(tmp)
    assert checks and len(checks) == 30 - 1 - 12 + 1
    accepted = [c for c in checks if c["accepted"]]
    assert accepted, [c["reason"] for c in checks]
    last = accepted[-1]
    assert last["gamma_f_per_kw"] == pytest.approx(-1.1, abs=0.05) and last["epsilon"] == pytest.approx(0.8, abs=0.02)
    assert last["rmse_candidate_f"] < last["rmse_current_f"]
    assert any(e["kind"] == "adapt" and e["message"].startswith("new model ε") for e in events)
    # After the update the prediction follows the room: the last hours are predicted within 0.05 °F.
    tail = rows[-4:]
    assert all(abs(r["room_temp_predicted_f"] - r["room_temp_measured_f"]) < 0.05 for r in tail)
    first = [r for r in rows[1:8]]
    assert max(abs(r["room_temp_predicted_f"] - r["room_temp_measured_f"]) for r in first) > 0.3
    # QA2 D8: the report's discomfort and room column come from the measured room where measured,
    # and the comparisons run on the adapted model, which the plant label names.
    import openpyxl
    import numpy as np

    from alm_sheet.thermal import discomfort_f_h

    code, out, err = run_cli("run-report", tmp / "run.sqlite", "-o", tmp / "report.xlsx")
    assert code == 0, err
    wb = openpyxl.load_workbook(tmp / "report.xlsx")
    ws = wb["Run"]
    summary = {ws.cell(i, 1).value: ws.cell(i, 2).value for i in range(3, 30) if ws.cell(i, 1).value}
    ends = np.array([r["room_temp_measured_f"] for r in rows[1:]])  # each hour's end = the next one's start
    want = float(discomfort_f_h(ends, 70.0, 75.0).sum())
    key = "Discomfort so far, measured (29 h end at a measured room temperature)"
    assert summary[key] == pytest.approx(want, abs=1e-6)
    assert len(ws._charts) == 1 and len(ws._charts[0].series) == 2  # measured against predicted
    mpc = wb["MPC"]
    ref = wb.defined_names["mpc_temp_f"].attr_text.split("!")[1].replace("$", "").split(":")[0]
    col, first_row = ref.rstrip("0123456789"), int(ref.lstrip("ABCDEFGHIJKLMNOPQRSTUVWXYZ"))
    shown = [mpc[f"{col}{first_row + k}"].value for k in range(29)]
    assert shown == pytest.approx(list(ends), abs=1e-9)
    plant = mpc[wb.defined_names["mpc_plant"].attr_text.split("!")[1].replace("$", "")].value
    adapted, model = plant.split(" (model: ")
    assert f"γ {last['cand_gamma_f_per_kw']:g}".replace("-", "−") in adapted and model.startswith("ε 0.8, γ −1.5")


def test_adapt_state_survives_run_once_from_a_timer(tmp, run_cli):
    """`run --once` every hour (cron, systemd timer): the adapter's state lives in the log, so the
    14th measured hour is its 13th observation, and re-running a logged hour feeds nothing twice."""
    with VirtualBoard(code=4321, room=twin_room(), room_tz=TZ) as vb:
        for k in range(16):
            hour = dt.datetime(2023, 8, 15, 6) + dt.timedelta(hours=k)
            code, out, err = run_cli(*args(tmp, vb.port, "--start", hour.isoformat(timespec="minutes"), "--once",
                                           "--weather", WEATHER, "--station", "KIAH", "--adapt",
                                           "--adapt-min-hours", "12"))
            assert code == 0, err
    rows, events, checks = log_rows(tmp)
    assert len(rows) == 16 and [c["hours"] for c in checks] == [12, 13, 14, 15]
    assert any(c["accepted"] for c in checks)
    # The step of an hour re-run after a crash (its row never written) does not feed it twice.
    from alm_sheet.identification.online import ThermalModel
    from alm_sheet.service.config import RunConfig
    from alm_sheet.service.feedback import adapt_step, load_adapter

    with RunLog.open(tmp / "run.sqlite") as log:
        cfg = RunConfig(settings=log.settings(), prices=None, outdoor=None, port="", log_path=tmp / "run.sqlite",
                        adapt=True, adapt_min_hours=12)
        adapter = load_adapter(cfg, log)
        assert adapter.n == 15
        last, hour = rows[-1], dt.datetime.fromisoformat(rows[-1]["hour_utc"]) + dt.timedelta(hours=1)
        initial = ThermalModel.from_settings(cfg.settings)
        for _ in range(2):
            adapt_step(adapter, log, last, hour, 75.0, [], initial)
        assert adapter.n == 16 and load_adapter(cfg, log).n == 16


def test_a_log_of_the_previous_version_gets_the_new_columns(tmp_path):
    import sqlite3

    from alm_sheet.runlog import ADDED_COLUMNS, STEP_COLUMNS

    path = tmp_path / "old.sqlite"
    old = [c for c in STEP_COLUMNS if c[0] not in ADDED_COLUMNS]
    with sqlite3.connect(path) as conn:
        conn.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
        conn.execute("INSERT INTO meta VALUES ('schema', '1')")
        conn.execute("CREATE TABLE steps (" + ", ".join(f"{n} {k}" for n, k, _, _ in old) + ")")
        conn.execute("INSERT INTO steps (hour_utc, hour_local, kind, logged_at, cost_hour_usd) VALUES "
                     "('2023-08-15T11:00:00+00:00', '2023-08-15T06:00:00-05:00', 'step', 'x', 0.5)")
    with RunLog.open(path) as log:
        row = log.last_row()
        assert row["cost_hour_usd"] == 0.5 and row["room_temp_source"] is None
        assert log.cost_summary()["estimate"] == 0.5 and log.adaptations() == []


def test_run_and_board_sim_room_as_two_processes(tmp, run_cli):
    """The documented twin: `alm-sheet board-sim --room` in its own process, `run` on its pty."""
    import signal
    import subprocess

    cmd = [sys.executable, "-m", "alm_sheet.cli", "board-sim", "--code", "4321", "--room", "--room-gamma", "-1.1",
           "--room-weather", str(WEATHER), "--room-station", "KIAH", "--room-start", "2023-08-15T06:00"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=ROOT)
    try:
        port = proc.stdout.readline().strip()
        code, out, err = run_cli(*args(tmp, port, "--start", "2023-08-15T06:00", "--steps", "3", "--weather", WEATHER,
                                       "--station", "KIAH"))
        assert code == 0, err
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(10) == 0
    rows, _, _ = log_rows(tmp)
    assert [r["room_temp_source"] for r in rows] == ["board"] * 3
    p = rows[0]["level_sent"] * P_MAX_KW / 20
    assert rows[1]["room_temp_measured_f"] == pytest.approx(
        next_temperature_f(rows[0]["room_temp_measured_f"], rows[0]["t_out_f"], p, 0.8, -1.1), abs=0.006)


def test_board_sim_room_command_on_a_pty():
    import signal
    import subprocess

    cmd = [sys.executable, "-m", "alm_sheet.cli", "board-sim", "--code", "4321", "--room", "--room-t-out", "95",
           "--room-t-initial", "76", "--room-start", "2023-08-15T06:00"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        port = proc.stdout.readline().strip()
        assert port.startswith("/dev/"), proc.stderr.read()
        with BoardClient(port) as board:
            assert board.status().room_temp_f == pytest.approx(76.0)
            board.push_schedule([20] * 24, code=4321, now=dt.datetime(2023, 8, 15, 6, 0, 0))
            st = board.read_room(4321, dt.datetime(2023, 8, 15, 7, 0, 0))
        assert st.room_temp_f == pytest.approx(next_temperature_f(76.0, 95.0, 20.0, 0.8, -1.5), abs=0.006)
        line = wait_line(proc, "room 2023-08-15 07:00:00")  # printed beside the board's state lines
        assert line is not None and f"{st.room_temp_f:.2f} °F; board level 20 relay on" in line
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(10) == 0
    bad = subprocess.run(cmd[:6] + ["--room", "--room-gamma", "0.5"], capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and "room gamma must be < 0" in bad.stderr


def test_board_sim_room_without_start_starts_at_the_first_clock_the_pc_sets():
    """QA2 D1: without --room-start the room began at the wall clock's hour, so a PC setting the
    board's clock to an earlier hour (run --clock sim) left it frozen while it read "0 min old"."""
    import signal
    import subprocess

    cmd = [sys.executable, "-m", "alm_sheet.cli", "board-sim", "--code", "4321", "--room", "--room-t-out", "95",
           "--room-t-initial", "76"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    # Four hours before the wall clock: a step back the old twin ignored.
    first = (dt.datetime.now(TZ) - dt.timedelta(hours=4)).replace(minute=0, second=0, microsecond=0, tzinfo=None)
    try:
        port = proc.stdout.readline().strip()
        assert port.startswith("/dev/"), proc.stderr.read()
        with BoardClient(port) as board:
            board.push_schedule([20] * 24, code=4321, now=first)
            st1 = board.read_room(4321, first + dt.timedelta(hours=1))
            st2 = board.read_room(4321, first + dt.timedelta(hours=2))
        t1 = next_temperature_f(76.0, 95.0, 20.0, 0.8, -1.5)
        assert st1.room_temp_f == pytest.approx(t1, abs=0.006)
        assert st2.room_temp_f == pytest.approx(next_temperature_f(t1, 95.0, 20.0, 0.8, -1.5), abs=0.006)
        line = wait_line(proc, "room starts")  # the twin says where the room started
        assert line is not None and f"{first:%Y-%m-%d %H:%M:%S} 76.00 °F" in line
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(10) == 0


def test_a_clock_set_back_moves_the_room_time_and_keeps_its_temperature():
    """A clock set back (a second run from an earlier hour) no longer freezes the room."""
    from alm_sheet.board.twin import RoomTwin

    room = twin_room(start="2023-08-15T12:00", t_initial=76.0)
    said = []
    twin = RoomTwin("/dev/null", room, TZ, say=said.append)
    twin.observe(12, 0, 0, 20, True)
    twin.clock_set(6, 0, 0)
    assert room.now == dt.datetime(2023, 8, 15, 6, tzinfo=TZ) and room.read_f() == 76.0
    assert "clock set back from 2023-08-15 12:00:00" in said[-1]
    twin.clock_set(7, 0, 0)  # time passes again at once: one hour at level 20
    want = next_temperature_f(76.0, kiah().at(dt.datetime(2023, 8, 15, 6, tzinfo=TZ)), 20.0, 0.8, -1.1)
    assert room.read_f() == pytest.approx(want, abs=1e-9)


def test_an_executable_script_is_a_command_and_a_source_that_can_never_work_is_refused(tmp, run_cli):
    """QA2 D4/D5: `--room-temp ./read_temp.sh` runs the script (it was read as a CSV and never
    measured); a CSV with a wrong header or a command that does not exist is exit 2 at start."""
    script = tmp / "read_temp.sh"
    script.write_text("#!/bin/sh\necho '73.4 F'\n")
    script.chmod(0o755)
    wrong = tmp / "wrongcols.csv"
    wrong.write_text("time,temperature\n2023-08-15T05:55:00-05:00,74.0\n")
    with VirtualBoard(code=4321) as vb:
        code, out, err = run_cli(*args(tmp, vb.port, "--start", "2023-08-15T06:00", "--once", "--t-out", "90",
                                       "--room-temp", script))
        assert code == 0, err
        rows, _, _ = log_rows(tmp)
        assert [(r["room_temp_source"], r["room_temp_measured_f"]) for r in rows] == [("command", 73.4)]
        for bad, words in ((wrong, f"{wrong}: line 1: needs the columns timestamp and temp_f"),
                           ("nonexistent_cmd_xyz --now", "--room-temp: the command 'nonexistent_cmd_xyz' is not found")):
            code, out, err = run_cli(*args(tmp, vb.port, "--start", "2023-08-15T07:00", "--once", "--t-out", "90",
                                           "--room-temp", bad))
            assert code == 2 and words in err and len(err.strip().splitlines()) == 1, err
        # a file not there yet (the logger has not started) stays an hourly fallback
        code, out, err = run_cli(*args(tmp, vb.port, "--start", "2023-08-15T07:00", "--once", "--t-out", "90",
                                       "--room-temp", tmp / "later.csv"))
        assert code == 0, err
    rows, _, _ = log_rows(tmp)
    assert [r["room_temp_source"] for r in rows] == ["command", "model"]


def test_a_timed_out_command_is_killed_with_its_children(tmp):
    """QA2 D16: the whole process group goes on a timeout, not only the shell."""
    import os
    import time

    from alm_sheet.service.inputs import CommandRoomTemp, RoomReadError

    pid_file = tmp / "child.pid"
    source = CommandRoomTemp(f"sh -c 'sleep 30 & echo $! > {pid_file}; wait'")
    source.TIMEOUT_S = 1.0
    with pytest.raises(RoomReadError, match="did not answer within 1 s"):
        source.read(dt.datetime.now(dt.timezone.utc))
    pid = int(pid_file.read_text())
    for _ in range(50):  # the kill is immediate; the zombie is reaped by init
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            break
        with open(f"/proc/{pid}/stat") as fh:
            if fh.read().split()[2] == "Z":
                break
        time.sleep(0.05)
    else:
        os.kill(pid, 9)
        pytest.fail("the command's child was left running")


def test_a_stale_implausible_reading_says_both():
    """QA2 D10: an implausible reading that is also old names both."""
    from alm_sheet.service.inputs import RoomReading, check_reading

    now = dt.datetime(2023, 8, 15, 14, tzinfo=dt.timezone.utc)
    old = RoomReading(250.0, now - dt.timedelta(minutes=65), "file")
    assert check_reading(old, now, 1800).startswith("stale (65 min old) and implausible file reading 250 °F")
    fresh = RoomReading(250.0, now - dt.timedelta(minutes=5), "file")
    assert check_reading(fresh, now, 1800).startswith("implausible file reading 250 °F")
