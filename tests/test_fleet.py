"""The fleet: FLEET.csv rows, the Dask engine on a real scheduler + workers on 127.0.0.1, a
worker killed mid-run, the cap on the CLI and the cluster, and the outputs' columns and names."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PRICES = ROOT / "samples" / "prices" / "ercot_hubs_DA_RT_hourly_2020-2024_JunSep.csv"
WEATHER = ROOT / "samples" / "weather" / "ercot_houston_dallas_temperature_hourly_2020-2024_JunSep_plus_winter_events.csv"
SAMPLE = ROOT / "samples" / "fleet" / "fleet_200.csv"
BIN = Path(sys.executable).parent


@pytest.fixture(scope="module", autouse=True)
def cut_data(tmp_path_factory):
    """The real sample files cut to 2023-08-13..17 (reading the whole 5-summer files costs ~1 s
    per location and run; the rows kept are unchanged)."""
    global PRICES, WEATHER
    folder = tmp_path_factory.mktemp("data")
    full = (PRICES, WEATHER)
    for name, source in (("PRICES", PRICES), ("WEATHER", WEATHER)):
        lines = source.read_text().splitlines()
        keep = [lines[0]] + [ln for ln in lines[1:] if ln[:10] in {f"2023-08-{d}" for d in range(13, 18)}]
        target = folder / source.name
        target.write_text("\n".join(keep) + "\n")
        globals()[name] = target
    yield
    PRICES, WEATHER = full


def small_fleet(path, n):
    """The first ``n`` homes of the sample fleet."""
    lines = SAMPLE.read_text().splitlines()
    path.write_text("\n".join(lines[: n + 1]) + "\n")
    return path


def homes_rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


# --------------------------------------------------------------------------- the core stays Dask-free

def test_core_does_not_import_dask():
    code = ("import sys, alm_sheet.fleet.run, alm_sheet.fleet.simulate, alm_sheet.fleet.coordinate, "
            "alm_sheet.fleet.outputs, alm_sheet.cli; alm_sheet.cli.build_parser(); "
            "print([m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)}, cwd=ROOT)
    assert out.stdout.strip() == "[]"


# --------------------------------------------------------------------------- bad rows

def test_bad_rows_are_named_and_reported_and_the_others_run(tmp_path, run_cli):
    fleet = small_fleet(tmp_path / "fleet.csv", 4)
    lines = fleet.read_text().splitlines()
    header = lines[0].split(",")
    bad = lines[2].split(",")
    bad[header.index("epsilon")] = "1.3"  # line 3: ε outside (0, 1)
    lines[2] = ",".join(bad)
    typo = lines[3].split(",")
    typo[header.index("p_max_kw")] = "4,5"  # line 4: one field too many
    lines[3] = ",".join(typo)
    lines.append(lines[1])  # line 6: the home of line 2 again
    lines.append("H09999,0.8,-6,1,0,4,70,75,72,NO_SUCH_HUB,,")  # line 7: no prices for it
    fleet.write_text("\n".join(lines) + "\n")
    before = fleet.read_bytes()
    code, out, err = run_cli("fleet", fleet, "--prices", PRICES, "--weather", WEATHER, "--start", "2023-08-15",
                             "--days", "1", "--workers", "0", "--no-progress", "-o", tmp_path / "f.xlsx")
    assert code == 2
    assert fleet.read_bytes() == before
    assert f"{fleet}, line 3" in err and "epsilon must be between 0 and 1" in err
    assert f"{fleet}, line 4" in err and "expected 12 fields, found 13" in err
    assert f"{fleet}, line 6" in err and "also on line 2" in err
    assert f"{fleet}, line 7" in err and "NO_SUCH_HUB" in err
    rows = homes_rows(tmp_path / "f_homes.csv")
    assert [r["line"] for r in rows] == ["2", "3", "4", "5", "6", "7"]  # every row, in file order
    assert [r["status"] == "ok" for r in rows] == [True, False, False, True, False, False]
    assert "2 homes" in out
    assert float(rows[0]["cost_baseline_usd"]) > 0


def test_a_file_without_a_required_column_is_exit_2(tmp_path, run_cli):
    fleet = tmp_path / "fleet.csv"
    fleet.write_text("home_id,epsilon,location\nA,0.8,HB_HOUSTON\n")
    code, _, err = run_cli("fleet", fleet, "--prices", PRICES, "--weather", WEATHER, "--start", "2023-08-15",
                           "--days", "1", "--workers", "0", "-o", tmp_path / "f.xlsx")
    assert code == 2 and f"{fleet}, line 1" in err and "gamma_f_per_kw" in err
    assert not (tmp_path / "f.xlsx").exists()


# --------------------------------------------------------------------------- outputs

def test_outputs_columns_names_and_the_model_with_beta_and_g(tmp_path, run_cli):
    import openpyxl

    from alm_sheet.fleet.homes import read_fleet
    from alm_sheet.fleet.outputs import read_hourly
    from alm_sheet.fleet.series import load_location
    from alm_sheet.fleet.simulate import run_home
    from alm_sheet.thermal import simulate_temperature_f

    fleet = small_fleet(tmp_path / "fleet.csv", 6)
    code, out, err = run_cli("fleet", fleet, "--prices", PRICES, "--weather", WEATHER, "--start", "2023-08-15",
                             "--days", "2", "--workers", "0", "--no-progress", "-o", tmp_path / "f.xlsx",
                             "--hourly", tmp_path / "h.csv")
    assert code == 0, err
    hourly = read_hourly(tmp_path / "h.csv")
    assert list(hourly) == ["hour_start", "price_per_mwh", "load_baseline_kw", "load_program_kw"]
    assert len(hourly["hour_start"]) == 48 and hourly["hour_start"][0] == "2023-08-15T00:00:00-05:00"
    rows = homes_rows(tmp_path / "f_homes.csv")
    assert len(rows) == 6
    total = [sum(float(r[f"energy_{s}_kwh"]) for r in rows) for s in ("baseline", "program")]
    assert total == pytest.approx([sum(hourly["load_baseline_kw"]), sum(hourly["load_program_kw"])], rel=1e-12)
    wb = openpyxl.load_workbook(tmp_path / "f.xlsx")
    for name in ("fleet_homes", "fleet_cost_baseline", "fleet_cost_program", "fleet_peak_baseline_kw",
                 "fleet_peak_program_kw", "fleet_discomfort_f_h", "fleet_peak_program_hour", "fleet_load_program_kw"):
        assert name in wb.defined_names, name
    sheet, cell = list(wb.defined_names["fleet_homes"].destinations)[0]
    assert wb[sheet][cell].value == 6
    sheet, cell = list(wb.defined_names["fleet_cost_program"].destinations)[0]
    assert wb[sheet][cell].value == pytest.approx(sum(float(r["cost_program_usd"]) for r in rows))
    assert len(wb["Hourly"]._charts) == 1 and len(wb["Savings"]._charts) == 1 and len(wb["Summary"]._charts) == 1

    # β and g: the home's temperatures follow T(k+1) = ε·T + (1−ε)·(β·Tout + γ·P + g), applied once.
    home = read_fleet(fleet).homes[0]
    assert home.outdoor_coupling != 1.0 and home.heat_gain_f != 0.0
    series = load_location([PRICES], WEATHER, home.location, None, "2023-08-15", 2)
    row, p_base, p_prog, _ = run_home(home, series)
    s = home.settings
    temp = simulate_temperature_f(s.t_initial_f, series.t_out_f, p_base, s.epsilon, s.gamma_f_per_kw,
                                  outdoor_coupling=home.outdoor_coupling, heat_gain_f=home.heat_gain_f)
    # The thermostat holds the set point wherever the unit can: only with β and g applied right.
    held = (p_base > 1e-9) & (p_base < s.p_max_kw - 1e-9)
    assert held.sum() > 10 and np.allclose(temp[held], s.t_set_f)


# --------------------------------------------------------------------------- the cap

# The cap against the joint LP (cost, shadow prices, too-tight caps): tests/test_fleet_coordination.py.


def test_cap_through_the_cli_keeps_the_aggregate_under_it(tmp_path, run_cli):
    from alm_sheet.fleet.outputs import read_hourly

    fleet = small_fleet(tmp_path / "fleet.csv", 12)
    args = ("fleet", fleet, "--prices", PRICES, "--weather", WEATHER, "--start", "2023-08-15", "--days", "1",
            "--workers", "0", "--no-progress")
    code, out, err = run_cli(*args, "-o", tmp_path / "free.xlsx")
    free = read_hourly(tmp_path / "free_hourly.parquet")
    cap = round(0.85 * max(free["load_program_kw"]), 1)
    code, out, err = run_cli(*args, "-o", tmp_path / "cap.xlsx", "--fleet-peak-kw", cap)
    assert code == 0, err
    capped = read_hourly(tmp_path / "cap_hourly.parquet")
    assert list(capped) == ["hour_start", "price_per_mwh", "load_baseline_kw", "load_program_kw", "cap_price_per_mwh"]
    assert max(capped["load_program_kw"]) <= cap * 1.001
    assert capped["load_baseline_kw"] == free["load_baseline_kw"]
    assert max(capped["cap_price_per_mwh"]) > 0
    assert "price rounds" in out and "coordination costs" in out
    rows = homes_rows(tmp_path / "cap_homes.csv")
    assert sum(float(r["cost_program_usd"]) for r in rows) >= sum(float(r["cost_uncoordinated_usd"]) for r in rows)


# --------------------------------------------------------------------------- a real cluster

@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A `dask scheduler` and two `dask worker` processes on 127.0.0.1 (random ports)."""
    folder = tmp_path_factory.mktemp("cluster")
    sched_file = folder / "scheduler.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = []

    def start(args, log):
        p = subprocess.Popen([str(BIN / "dask"), *args], stdout=open(folder / log, "w"), stderr=subprocess.STDOUT,
                             env=env, cwd=folder, start_new_session=True)
        procs.append(p)
        return p

    start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file)],
          "scheduler.log")
    deadline = time.time() + 60
    while not sched_file.exists() and time.time() < deadline:
        time.sleep(0.2)
    address = json.loads(sched_file.read_text())["address"]
    workers = [start(["worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--no-dashboard", "--name", f"w{i}"],
                     f"worker{i}.log") for i in range(2)]
    from distributed import Client

    with Client(address, timeout=30) as client:
        client.wait_for_workers(2, timeout=60)
    info = {"address": address, "workers": workers, "folder": folder}
    yield info
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


def _run(fleet, engine, spool, **kw):
    from alm_sheet.fleet.run import FleetOptions, run_fleet

    options = FleetOptions(chunk_size=kw.pop("chunk_size", 3), fleet_peak_kw=kw.pop("cap", None))
    return run_fleet(fleet, [PRICES], WEATHER, "2023-08-15", kw.pop("days", 1), options, engine, spool,
                     progress=False, **kw)


def test_default_chunking_depends_on_the_fleet_and_days_only():
    from alm_sheet.fleet.run import auto_chunk_size

    # ~100 home-days per task, at least 32 tasks when the fleet allows it.
    assert auto_chunk_size(10_000, 1) == auto_chunk_size(5_000, 1) == 100
    assert auto_chunk_size(10_000, 30) == 4
    assert auto_chunk_size(1_000, 1) == 32
    assert auto_chunk_size(20, 1) == 1
    assert auto_chunk_size(10_000, 365) == 1


def _numbers(result):
    return ([tuple(sorted(r.items())) for r in result.rows()], result.load_baseline_kw.tolist(),
            result.load_program_kw.tolist(), result.price_per_mwh.tolist())


def test_cluster_gives_the_local_numbers_and_survives_a_killed_worker(tmp_path, cluster, run_cli):
    from alm_sheet.fleet.engine import DaskEngine, SerialEngine

    fleet = small_fleet(tmp_path / "fleet.csv", 30)
    local = _run(fleet, SerialEngine(), tmp_path / "s0")
    local_auto = _run(fleet, SerialEngine(), tmp_path / "s0a", chunk_size=None)  # the default chunking
    with DaskEngine(workers=2) as engine:  # the default engine: a LocalCluster of worker processes
        local_cluster = _run(fleet, engine, tmp_path / "s1")
        local_cluster_auto = _run(fleet, engine, tmp_path / "s1a", chunk_size=None)
    assert _numbers(local_cluster) == _numbers(local)
    assert _numbers(local_cluster_auto) == _numbers(local_auto)
    with DaskEngine(scheduler=cluster["address"]) as engine:
        remote = _run(fleet, engine, tmp_path / "s2")
    assert _numbers(remote) == _numbers(local)  # bit for bit

    # Kill one worker (SIGKILL, its whole process group) when the first chunk is back, while it
    # holds tasks: 30 one-home chunks of 3 days, 4 per worker in flight.
    serial = _run(fleet, SerialEngine(), tmp_path / "s3", days=3, chunk_size=1)
    victim = cluster["workers"][1]
    seen, held = [], []
    with DaskEngine(scheduler=cluster["address"]) as engine:
        names = {a: w["name"] for a, w in engine.client.scheduler_info()["workers"].items()}

        def kill_at_first(index):
            seen.append(index)
            if len(seen) == 1:
                processing = engine.client.processing()
                held.extend(k for a, keys in processing.items() if names.get(a) == "w1" for k in keys)
                os.killpg(victim.pid, signal.SIGKILL)

        survived = _run(fleet, engine, tmp_path / "s4", days=3, chunk_size=1, on_chunk=kill_at_first)
    victim.wait(timeout=10)
    assert held, "the killed worker held no task"
    assert sorted(seen) == list(range(30))  # each chunk once
    rows = list(survived.rows())
    assert len(rows) == 30 and len({r["home_id"] for r in rows}) == 30
    assert all(r["status"] == "ok" for r in rows)
    assert _numbers(survived) == _numbers(serial)


def test_optimize_batch_on_the_cluster(tmp_path, cluster, run_cli):
    import shutil

    names = ["ercot_houston_2023-06-06_mild.xlsx", "ercot_houston_2023-08-15_hot.xlsx"]
    for n in names:
        shutil.copy(ROOT / "samples" / n, tmp_path / n)
    code, out_local, err = run_cli("optimize", *[tmp_path / n for n in names], "--out-dir", tmp_path / "local",
                                   "--jobs", "1", "--summary-csv", tmp_path / "local.csv")
    assert code == 0, err
    code, out, err = run_cli("optimize", *[tmp_path / n for n in names], "--out-dir", tmp_path / "remote",
                             "--scheduler", cluster["address"], "--summary-csv", tmp_path / "remote.csv")
    assert code == 0, err
    assert out == out_local  # the same table
    for n in names:
        assert (tmp_path / "remote" / n).exists()
    local_rows, remote_rows = homes_rows(tmp_path / "local.csv"), homes_rows(tmp_path / "remote.csv")
    assert [(r["cost_elastic"], r["status"]) for r in remote_rows] == [(r["cost_elastic"], r["status"])
                                                                      for r in local_rows]


# --------------------------------------------------------------------------- strategies and workbook homes

def test_mpc_strategy_settles_at_real_time_prices(tmp_path, run_cli):
    from alm_sheet.fleet.outputs import read_hourly
    from alm_sheet.fleet.series import load_location

    fleet = small_fleet(tmp_path / "fleet.csv", 3)
    common = ("fleet", fleet, "--prices", PRICES, "--weather", WEATHER, "--start", "2023-08-15", "--days", "1",
              "--workers", "0", "--no-progress")
    code, _, err = run_cli(*common, "--strategy", "mpc", "-o", tmp_path / "m.xlsx", "--hourly", tmp_path / "m.csv")
    assert code == 0, err
    code, _, err = run_cli(*common, "-o", tmp_path / "d.xlsx", "--hourly", tmp_path / "d.csv")
    assert code == 0, err
    mpc, da = read_hourly(tmp_path / "m.csv"), read_hourly(tmp_path / "d.csv")
    assert mpc["load_baseline_kw"] == da["load_baseline_kw"]  # the same thermostat
    assert mpc["load_program_kw"] != da["load_program_kw"]
    locs = [r["location"] for r in homes_rows(tmp_path / "m_homes.csv")]
    rt = np.mean([load_location([PRICES], WEATHER, loc, None, "2023-08-15", 1).price_rt for loc in locs], axis=0)
    assert np.allclose(mpc["price_per_mwh"], rt)


def test_a_home_described_by_a_workbook(tmp_path):
    import shutil

    from alm_sheet.fleet.homes import read_fleet
    from alm_sheet.workbook import read_workbook

    shutil.copy(ROOT / "samples" / "ercot_houston_2023-08-15_hot.xlsx", tmp_path / "home.xlsx")
    (tmp_path / "fleet.csv").write_text(
        "home_id,location,p_max_kw,settings_workbook\n"
        "W1,HB_HOUSTON,,home.xlsx\n"
        "W2,HB_HOUSTON,7.5,home.xlsx\n"
        "W3,HB_HOUSTON,,missing.xlsx\n")
    fleet = read_fleet(tmp_path / "fleet.csv")
    book = read_workbook(tmp_path / "home.xlsx")[0]
    w1, w2 = fleet.homes
    assert (w1.settings.epsilon, w1.settings.gamma_f_per_kw, w1.settings.p_max_kw) == (
        book.epsilon, book.gamma_f_per_kw, book.p_max_kw)
    assert w2.settings.p_max_kw == 7.5 and w2.settings.epsilon == book.epsilon  # a filled cell overrides
    assert w1.settings.t_initial_f == book.t_initial_f
    [bad] = fleet.bad
    assert bad.line == 4 and "missing.xlsx" in str(bad) and f"{tmp_path / 'fleet.csv'}, line 4" in str(bad)


def test_coordination_on_the_cluster_gives_the_local_numbers(tmp_path, cluster):
    from alm_sheet.fleet.engine import DaskEngine, SerialEngine

    fleet = small_fleet(tmp_path / "fleet.csv", 12)
    free = _run(fleet, SerialEngine(), tmp_path / "free")
    cap = 0.85 * free.load_program_kw.max()
    local = _run(fleet, SerialEngine(), tmp_path / "s0", cap=cap)
    with DaskEngine(scheduler=cluster["address"]) as engine:
        remote = _run(fleet, engine, tmp_path / "s1", cap=cap)
    assert local.totals["coordination_iterations"] > 0
    assert _numbers(remote) == _numbers(local)
    assert remote.cap_price_per_mwh.tolist() == local.cap_price_per_mwh.tolist()
    assert remote.coordination == local.coordination
