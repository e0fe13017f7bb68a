"""`alm-sheet run` with prices from a local file, hours the service missed, and bad input."""

import csv
import datetime as dt
import shutil
import sqlite3
from pathlib import Path
from zoneinfo import ZoneInfo

import numpy as np
import openpyxl
import pytest

from alm_sheet.actuation import delivered_power_kw
from alm_sheet.board.sim import VirtualBoard
from alm_sheet.plan import solve_power
from alm_sheet.runlog import RunLog
from alm_sheet.thermal import next_temperature_f
from test_run_service import board_levels

ROOT = Path(__file__).resolve().parents[1]
BOOK = ROOT / "samples" / "ercot_houston_2023-08-15_hot.xlsx"
HOURLY = ROOT / "samples" / "prices" / "ercot_hubs_DA_RT_hourly_2020-2024_JunSep.csv"


@pytest.fixture
def tmp(tmp_path):
    shutil.copy(BOOK, tmp_path / "settings.xlsx")
    # Real HB_HOUSTON and HB_NORTH DA+RT (EIA, see samples/prices/PROVENANCE.md) as a local file: two
    # days of August, and the end of July around the hours KIAH's record lacks.
    days = ("2023-08-15", "2023-08-16", "2023-07-29", "2023-07-30", "2023-07-31")
    with open(HOURLY, newline="") as src, open(tmp_path / "prices.csv", "w", newline="") as dst:
        reader = csv.reader(src)
        w = csv.writer(dst)
        w.writerow(next(reader))
        for r in reader:
            if r[3] in ("HB_HOUSTON", "HB_NORTH") and r[0][:10] in days:
                w.writerow(r)
    return tmp_path


def args(tmp, port, *extra):
    return ["run", "--settings", tmp / "settings.xlsx", "--prices", tmp / "prices.csv", "--location", "HB_HOUSTON",
            "--port", port, "--code", "4321", "--clock", "sim", "--log", tmp / "run.sqlite", "--backoff", "0",
            *extra]


def step_rows(tmp):
    with sqlite3.connect(tmp / "run.sqlite") as conn:
        return conn.execute("SELECT hour_local, kind, level_sent, power_basis, price_used_per_mwh, price_source "
                            "FROM steps ORDER BY hour_utc").fetchall()


def test_local_file_once_and_missed_hours(tmp, run_cli):
    with VirtualBoard(code=4321) as vb:
        for n in (1, 2):
            code, out, err = run_cli(*args(tmp, vb.port, "--start", "2023-08-15T06:00", "--once"))
            assert code == 0, err
            assert f"over {n} hour{'s' if n > 1 else ''} run;" in out  # QA2 D6: "1 hour", not "1 hours"
        # Restarted three hours later: 08:00..10:00 were not run; they are logged as missed, not lost.
        code, out, err = run_cli(*args(tmp, vb.port, "--start", "2023-08-15T11:00", "--once"))
        assert code == 0, err
    got = step_rows(tmp)
    assert [(h[11:16], kind) for h, kind, *_ in got] == [
        ("06:00", "step"), ("07:00", "step"), ("08:00", "missed"), ("09:00", "missed"), ("10:00", "missed"),
        ("11:00", "step")]
    # 08:00: the board still runs the plan pushed at 07:00; from 09:00 its link timeout (90 min) has fired.
    assert got[2][3].startswith("board on its last plan") and got[3][3].startswith("thermostat")
    assert all(r[2] is None for r in got[2:5]) and got[5][2] is not None
    assert "MISSED (service not running)" in out
    # the RT of 05:00-06:00 of the file is the price of the first hour
    assert got[0][5] == "RT just cleared" and got[0][4] == pytest.approx(25.745)  # file: 2023-08-15T05:00 RT
    with RunLog.open(tmp / "run.sqlite", lock=False) as log:
        assert [e["kind"] for e in log.events()].count("missed") == 3
        logged = log.rows()
    # What the AC drew while nobody ran the service is unknown: NULL, never $0 nor 0 °F·h.
    assert all(r["cost_hour_usd"] is None and r["discomfort_hour_f_h"] is None for r in logged[2:5])
    run_cost = sum(r["cost_hour_usd"] for r in logged if r["kind"] == "step")
    assert run_cost > 0 and logged[-1]["cost_so_far_usd"] == pytest.approx(run_cost)
    # The headline (issue #14 item 10): settled at RT where the RT price is known (06:00 and 07:00,
    # settled by the 11:00 step), the hour just run labelled as an estimate at the price used.
    steps = [r for r in logged if r["kind"] == "step"]
    settled = sum(r["rt_settled_per_mwh"] * r["power_sent_kw"] / 1000 for r in steps[:2])
    assert [r["cost_settled_usd"] is not None for r in steps] == [True, True, False]
    assert settled == pytest.approx(sum(r["cost_settled_usd"] for r in steps[:2]))
    estimate = steps[2]["cost_hour_usd"]
    parts = f"${settled:.4f} settled at RT (2 h) + ${estimate:.4f} estimated at the price used (1 h not settled yet)"
    headline = (f"cost settled + estimated ${settled + estimate:.4f} over 3 hours run: {parts}; cost at the price "
                f"used ${run_cost:.4f}; 3 hours missed (cost unknown)")
    # QA2 D6: the console line leads with the total that never drops (the price used), then the
    # settled + estimated total by that name
    # and names the hours settled since the line before, with how far RT came out from the estimate
    # (06:00 settled by the second run, 07:00 now)
    delta = steps[1]["cost_settled_usd"] - steps[1]["cost_hour_usd"]
    assert (f"cost at the price used ${run_cost:.4f} over 3 hours run; cost settled + estimated "
            f"${settled + estimate:.4f} ({parts}); 1 hour just settled at RT ${abs(delta):.4f} "
            f"{'below' if delta < 0 else 'above'} the estimate; 3 hours missed (cost unknown)") in out
    code, out, err = run_cli("run-report", tmp / "run.sqlite", "-o", tmp / "report.xlsx")
    assert code == 0, err
    assert out.strip().endswith(headline)
    ws = openpyxl.load_workbook(tmp / "report.xlsx")["Run"]
    summary = {ws.cell(i, 1).value: ws.cell(i, 2).value for i in range(3, 28) if ws.cell(i, 1).value}
    assert summary["Hours missed (service not running; cost and discomfort unknown)"] == 3
    assert summary["Cost at the price used, hours run (Σ price used × energy the board delivers for its level, "
                   "else the thermostat's estimate)"] == pytest.approx(run_cost)
    assert summary["Cost settled + estimated, hours run (settled at RT + estimate at the price used)"] == \
        pytest.approx(settled + estimate)
    assert summary["Cost at settled RT prices, hours settled"] == pytest.approx(settled)
    assert summary["In short"] == headline
    header = next(i for i in range(1, 40) if ws.cell(i, 1).value == "Hour start (UTC)")
    cost_col = next(j for j in range(1, 40) if ws.cell(header, j).value == "Cost of the hour ($)")
    assert [ws.cell(header + 1 + k, cost_col).value is None for k in range(6)] == [False, False, True, True, True,
                                                                                    False]


def test_bad_input_is_one_line_with_exit_2(tmp, run_cli):
    code, _, err = run_cli(*args(tmp, "/dev/null"))
    assert code == 2 and "alm-sheet: error: --start: the sim clock needs --start" in err
    code, _, err = run_cli(*args(tmp, "/dev/null", "--start", "2023-08-15T06:30"))
    assert code == 2 and "is not at the start of an hour" in err
    (tmp / "bad.csv").write_text("timestamp,interval_min,market,location,price_per_mwh,source\n"
                                 "2023-08-15T00:00:00-05:00,60,DA,HB_HOUSTON,abc,x\n")
    a = args(tmp, "/dev/null", "--start", "2023-08-15T06:00")
    a[a.index(tmp / "prices.csv")] = tmp / "bad.csv"
    code, _, err = run_cli(*a)
    assert code == 2 and "bad.csv, line 2" in err and err.count("\n") == 1
    assert not (tmp / "run.sqlite").exists() or not step_rows(tmp)


def test_log_belongs_to_one_location_and_one_service(tmp, run_cli):
    with VirtualBoard(code=4321) as vb:
        code, _, err = run_cli(*args(tmp, vb.port, "--start", "2023-08-15T06:00", "--once"))
        assert code == 0, err
    a = args(tmp, "/dev/null", "--start", "2023-08-15T07:00", "--once")
    a[a.index("HB_HOUSTON")] = "HB_NORTH"
    code, _, err = run_cli(*a)
    assert code == 2 and "this log was written for file HB_HOUSTON, not file HB_NORTH" in err
    with RunLog.open(tmp / "run.sqlite"):  # another service holds the log
        code, _, err = run_cli(*args(tmp, "/dev/null", "--start", "2023-08-15T07:00", "--once"))
    assert code == 7 and "in use by another 'alm-sheet run'" in err
    assert len(step_rows(tmp)) == 1



def test_prices_lost_from_the_file_are_remembered_and_a_failed_solve_keeps_the_plan(tmp, run_cli):
    import datetime as dt
    import threading
    from zoneinfo import ZoneInfo

    from alm_sheet.service import FilePrices, Outdoor, RunConfig, SimClock, run
    from alm_sheet.settings import Settings

    full = (tmp / "prices.csv").read_text()
    header, *lines = full.splitlines()
    # Only 05:00-07:00 of the 15th: the window cannot be priced (no day to forecast from).
    short = "\n".join([header] + [l for l in lines if "HB_HOUSTON" in l and l[11:13] in ("05", "06", "07")
                                  and l.startswith("2023-08-15")]) + "\n"
    with VirtualBoard(code=4321) as vb:
        for text, expect in ((short, 5), (full, 0), (short, 0)):
            (tmp / "prices.csv").write_text(text)
            code, out, err = run_cli(*args(tmp, vb.port, "--start", "2023-08-15T06:00", "--once"))
            # 06:00 pushes nothing (no price for most of its window): a one-shot run says so
            assert code == expect, err
            if expect:
                assert err == ("alm-sheet: error: the last hour pushed no plan: no plan to push: no price "
                               "for some hour of the window\n")
        # 09:00 with a solver that fails: the 08:00 plan, shifted by one hour, is pushed again.
        tz = ZoneInfo("America/Chicago")
        cfg = RunConfig(settings=Settings(), prices=FilePrices(tmp / "prices.csv", "HB_HOUSTON", tz),
                        outdoor=Outdoor(tz, constant_f=95.0), port=vb.port, log_path=tmp / "run.sqlite", code=4321,
                        solver="no-such-solver", say=lambda line: None)
        summary = run(cfg, SimClock(dt.datetime(2023, 8, 15, 9, tzinfo=tz), tz), once=True,
                      stop=threading.Event())
        assert (summary.hours, summary.last_failure) == (1, None)
    with RunLog.open(tmp / "run.sqlite", lock=False) as log:
        r6, r7, r8, r9 = log.rows()
        kinds = [(e["hour_utc"], e["kind"]) for e in log.events() if e["kind"] in ("price", "plan", "solver")]
    assert r6["board_ack"] == "nothing to send" and r6["level_sent"] is None
    assert r7["plan_made_utc"] == r7["hour_utc"] and r7["board_ack"] == "ack"
    # 08:00: the file lost the prices, the log has them: a full window again, no failure
    # (only the 16th's hours are forecast: its DA is published at 14:00)
    assert r8["plan_made_utc"] == r8["hour_utc"] and (r7["window_forecast_h"], r8["window_forecast_h"]) == (7, 8)
    assert r9["plan_made_utc"] == r8["hour_utc"] and r9["plan_levels"] == r8["plan_levels"][1:]
    assert r9["level_sent"] == r8["plan_levels"][1] and r9["board_ack"] == "ack"
    assert "unknown solver 'no-such-solver'" in r9["events"]
    assert kinds == [(r6["hour_utc"], "price"), (r6["hour_utc"], "plan"), (r9["hour_utc"], "solver")]


# ---------------------------------------------------------------- outdoor temperature from a weather file

WEATHER = ROOT / "samples" / "weather" / "ercot_houston_dallas_temperature_hourly_2020-2024_JunSep_plus_winter_events.csv"
HOUR = dt.timedelta(hours=1)


def kiah():
    """{aware hour start: °F} of KIAH, read straight from the sample file."""
    with open(WEATHER, newline="") as fh:
        return {dt.datetime.fromisoformat(r["timestamp"]): float(r["temp_F"]) for r in csv.DictReader(fh)
                if r["station"] == "KIAH"}


def expected_t_out(temps, hour):
    """The documented rule: the file's value, else the same hour of the last day before it that the file has."""
    day = dt.timedelta(days=1)
    back = hour
    while back not in temps:
        back -= day
    return temps[back]


def log_rows(tmp):
    with RunLog.open(tmp / "run.sqlite", lock=False) as log:
        return log.rows(), log.events()


def book_settings(path):
    from alm_sheet.sheetio import read_settings
    from alm_sheet.workbook import _store

    return read_settings(_store(path))[0]


def resolve(settings, row, t_out, p_prev):
    """The window of a logged row solved again: (power kW) with these outdoor temperatures."""
    n = len(row["window_prices"])
    power, _ = solve_power(settings, np.array(row["window_prices"]), np.array(t_out), np.full(n, settings.comfort_min_f),
                           np.full(n, settings.comfort_max_f), "highs", row["temp_start_f"], p_prev)
    return power


def check_state_estimate(settings, rows):
    """Each hour's room temperature follows Eq. 1 from the last, with the logged Tout and power."""
    for prev, r in zip(rows, rows[1:]):
        assert r["temp_start_f"] == pytest.approx(prev["temp_end_f"])
    for r in rows:
        assert r["temp_end_f"] == pytest.approx(next_temperature_f(
            r["temp_start_f"], r["t_out_f"], r["power_est_kw"], settings.epsilon, settings.gamma_f_per_kw))


def test_weather_file_gives_the_window_outdoor_temperature_and_fills_missing_hours(tmp, run_cli):
    temps = kiah()
    tz = ZoneInfo("America/Chicago")
    first = dt.datetime(2023, 7, 30, 15, tzinfo=tz)
    hours = [first + k * HOUR for k in range(5)]
    # KIAH's real record has no 17:00 and 18:00 on 2023-07-30: those repeat 2023-07-29's.
    assert [h in temps for h in hours] == [True, True, False, False, True]
    with VirtualBoard(code=4321) as vb:
        code, out, err = run_cli(*args(tmp, vb.port, "--start", "2023-07-30T15:00", "--steps", "5",
                                       "--weather", WEATHER, "--station", "KIAH"))
    assert code == 0, err
    rows, _ = log_rows(tmp)
    assert [r["t_out_f"] for r in rows] == [100.0, 98.1, 93.9, 93.0, 93.9]
    assert [r["t_out_f"] for r in rows] == [expected_t_out(temps, h) for h in hours]
    # Not the settings workbook's column (2023-08-15 by hour of day: 102.9, 102.9, 104, 102, 98.1).
    settings = book_settings(tmp / "settings.xlsx")
    check_state_estimate(settings, rows)
    # Every plan is the optimum of its window with the file's temperatures for all 24 hours.
    p_prev = settings.p_initial_kw
    for r in rows:
        assert r["plan_made_utc"] == r["hour_utc"] and r["board_ack"] == "ack"
        start = dt.datetime.fromisoformat(r["hour_utc"])
        window_t_out = [expected_t_out(temps, start + k * HOUR) for k in range(24)]
        assert r["plan_power_kw"] == pytest.approx(list(resolve(settings, r, window_t_out, p_prev)), abs=1e-6)
        p_prev = r["power_est_kw"]


def test_weather_hour_before_the_file_starts_uses_its_first_day():
    from alm_sheet.service import Outdoor
    from alm_sheet.weather import read_weather

    tz = ZoneInfo("America/Chicago")
    outdoor = Outdoor(tz, weather=read_weather(WEATHER, "KIAH"))
    temps = kiah()
    first_day = dt.datetime(2020, 6, 1, 17, tzinfo=tz)
    assert outdoor.at(dt.datetime(2020, 5, 30, 17, tzinfo=tz)) == temps[first_day]
    # After the summer ends: the same hour of the last day it has (2020-09-30).
    assert outdoor.at(dt.datetime(2020, 10, 20, 17, tzinfo=tz)) == temps[dt.datetime(2020, 9, 30, 17, tzinfo=tz)]


def test_weather_station_not_in_the_file_is_one_line_with_exit_2(tmp, run_cli):
    base = args(tmp, "/dev/null", "--start", "2023-07-30T15:00", "--once")
    code, _, err = run_cli(*base, "--weather", WEATHER, "--station", "KHOU")
    assert code == 2
    assert err == f"alm-sheet: error: {WEATHER}: has no rows for station 'KHOU'\n"
    code, _, err = run_cli(*base, "--weather", WEATHER)
    assert code == 2 and "holds several stations (KDFW, KIAH); choose one (--station)" in err
    code, _, err = run_cli(*base, "--weather", WEATHER, "--station", "KIAH", "--t-out", "90")
    assert code == 2 and err == "alm-sheet: error: --t-out: give either --t-out or --weather, not both\n"
    code, _, err = run_cli(*base, "--station", "KIAH")
    assert code == 2 and err == "alm-sheet: error: --station: --station names a station of --weather FILE.csv; " \
                                "give --weather too\n"
    assert not (tmp / "run.sqlite").exists()  # nothing written for a bad input


# ---------------------------------------------------------------- solver fallbacks through the CLI

def test_hard_comfort_zone_that_cannot_be_kept_is_planned_soft(tmp, run_cli):
    from alm_sheet.errors import InfeasibleError
    from alm_sheet.workbook import write_template

    # A 15 kW unit cannot hold 75 °F through a 104 °F afternoon (steady state 104 - 1.5·15 = 81.5 °F).
    write_template(tmp / "hard.xlsx", settings_overrides={
        "comfort_mode": "hard", "p_max_kw": 15.0, "t_initial_f": 74.0, "timezone": "America/Chicago",
        "location": "HB_HOUSTON"})
    a = args(tmp, "/dev/null", "--start", "2023-08-15T12:00", "--steps", "3", "--weather", WEATHER,
             "--station", "KIAH")
    a[a.index(tmp / "settings.xlsx")] = tmp / "hard.xlsx"
    with VirtualBoard(code=4321) as vb:
        a[a.index("/dev/null")] = vb.port
        code, out, err = run_cli(*a)
    assert code == 0, err
    assert out.count("planned with the soft zone instead") == 3
    settings = book_settings(tmp / "hard.xlsx")
    assert settings.comfort_mode == "hard"
    rows, events = log_rows(tmp)
    temps = kiah()
    for r in rows:
        assert r["plan_made_utc"] == r["hour_utc"] and r["board_ack"] == "ack"
        assert r["level_sent"] == r["plan_levels"][0]
        start = dt.datetime.fromisoformat(r["hour_utc"])
        window_t_out = [temps[start + k * HOUR] for k in range(24)]
        with pytest.raises(InfeasibleError):
            resolve(settings, r, window_t_out, None)
        soft = resolve(settings.with_values(comfort_mode="soft"), r, window_t_out, None)
        assert r["plan_power_kw"] == pytest.approx(list(soft), abs=1e-6)
    solver_events = [e for e in events if e["kind"] == "solver"]
    assert [e["hour_utc"] for e in solver_events] == [r["hour_utc"] for r in rows]
    assert solver_events[0]["message"] == ("the comfort zone cannot be kept from 74.00 °F (comfort_mode 'hard'); "
                                           "planned with the soft zone instead")
    check_state_estimate(settings, rows)


def test_solver_failure_through_the_cli_keeps_the_previous_plan_shifted(tmp, run_cli, monkeypatch):
    from alm_sheet import solvers

    real_highs = solvers.new_highs

    def out_of_time(time_limit_s=None):
        return real_highs(0.0)  # HiGHS itself stops: "Time limit reached"

    with VirtualBoard(code=4321) as vb:
        for hour in range(6, 11):
            with monkeypatch.context() as m:
                if hour in (8, 9):
                    m.setattr(solvers, "new_highs", out_of_time)
                code, out, err = run_cli(*args(tmp, vb.port, "--start", f"2023-08-15T{hour:02d}:00", "--once"))
            assert code == 0, err
            if hour in (8, 9):
                assert ("[solver: solver failed (SolverError: solver highs ended with status Time limit reached); "
                        "keeping the previous plan]") in out
        seen = board_levels(vb.lines)
    rows, events = log_rows(tmp)
    r6, r7, r8, r9, r10 = rows
    assert r7["plan_made_utc"] == r7["hour_utc"]
    # 08:00 and 09:00 run the 07:00 plan from its second and third hour; 10:00 solves again.
    assert (r8["plan_made_utc"], r9["plan_made_utc"]) == (r7["hour_utc"], r7["hour_utc"])
    assert r8["plan_levels"] == r7["plan_levels"][1:] and r9["plan_levels"] == r7["plan_levels"][2:]
    assert r9["window_prices"] == r7["window_prices"][2:]
    assert (r8["level_sent"], r9["level_sent"]) == (r7["plan_levels"][1], r7["plan_levels"][2])
    assert r8["objective_usd"] is None and r10["plan_made_utc"] == r10["hour_utc"]
    assert (seen[8], seen[9]) == (r8["level_sent"], r9["level_sent"])  # what the board itself showed
    assert [e["hour_utc"] for e in events if e["kind"] == "solver"] == [r8["hour_utc"], r9["hour_utc"]]
    # A kept hour is priced as any other (the RT price just cleared), for the level the board acknowledged.
    assert r9["price_source"] == "RT just cleared" and r9["price_used_per_mwh"] != r9["window_prices"][0]
    # (the energy the board delivers for it, after the levels of the hours before: min on/off included)
    delivered = delivered_power_kw([r["level_sent"] for r in rows], 20.0)
    assert r9["energy_board_kwh"] == pytest.approx(delivered[3])
    assert r9["cost_hour_usd"] == pytest.approx(r9["price_used_per_mwh"] * delivered[3] / 1000)
