"""The fleet cap's edges (QA round 4, items 1-4): a hard-comfort home whose zone cannot be kept,
a day that hits --max-iterations, the Coordination sheet's per-day costs against the total, and
what a cap no schedule can hold does (docs/fleet.md says it exactly).

Data: the first 10 homes of samples/fleet/fleet_200.csv on 2023-08-15 (QA 4's ``f10.csv``),
home H00002 given a settings workbook whose comfort zone is hard (its unit cannot keep it).
"""

import shutil
from pathlib import Path

import numpy as np
import openpyxl
import pytest
from fleet_data import SAMPLE, cut_data

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """The sample price and weather files cut to 2023-08-14..17 (the rows kept unchanged)."""
    return cut_data(tmp_path_factory.mktemp("data"), "2023-08-14", "2023-08-17")


@pytest.fixture(scope="module")
def fleets(tmp_path_factory):
    """(f10.csv, f10hard.csv): 10 sample homes; the same with H00002's comfort zone hard."""
    folder = tmp_path_factory.mktemp("fleets")
    book = folder / "hard.xlsx"
    shutil.copy(ROOT / "samples" / "ercot_houston_2023-08-15_hot.xlsx", book)
    wb = openpyxl.load_workbook(book)
    sheet, cell = wb.defined_names["comfort_mode"].attr_text.replace("$", "").split("!")
    wb[sheet][cell] = "hard"
    wb.save(book)
    lines = SAMPLE.read_text().splitlines()[:11]
    plain = folder / "f10.csv"
    plain.write_text("\n".join(lines) + "\n")
    hard = folder / "f10hard.csv"
    hard.write_text("\n".join([lines[0] + ",settings_workbook"]
                              + [ln + (",hard.xlsx" if ln.startswith("H00002,") else ",") for ln in lines[1:]]) + "\n")
    return plain, hard


def run(run_cli, data, fleet, out, *extra, days=1):
    prices, weather = data
    return run_cli("fleet", fleet, "--prices", prices, "--weather", weather, "--start", "2023-08-15", "--days",
                   str(days), "--workers", "0", "--no-progress", "-o", out, *extra)


def homes_rows(path):
    import csv

    with open(path, newline="") as fh:
        return {r["home_id"]: r for r in csv.DictReader(fh)}


def names(path):
    wb = openpyxl.load_workbook(path)

    def value(n):
        sheet, cell = list(wb.defined_names[n].destinations)[0]
        return wb[sheet][cell].value

    return wb, value


def test_a_hard_home_that_cannot_keep_its_zone_takes_the_soft_fallback_under_a_cap(data, fleets, tmp_path, run_cli):
    """QA 4 #1: the uncapped run plans that day soft; a cap (binding or not) must do the same, name
    the home, and a cap that never binds gives exactly the uncapped program."""
    _, hard = fleets
    code, out, err = run(run_cli, data, hard, tmp_path / "u.xlsx")
    assert code == 0, err
    code, out, err = run(run_cli, data, hard, tmp_path / "c.xlsx", "--fleet-peak-kw", "1000")
    assert code == 0, err
    assert "H00002" in err and "soft" in err, err
    uncapped, capped = homes_rows(tmp_path / "u_homes.csv"), homes_rows(tmp_path / "c_homes.csv")
    assert set(uncapped) == set(capped)
    for home, row in uncapped.items():
        assert capped[home]["status"] == "ok"
        for key in ("cost_program_usd", "energy_program_kwh", "peak_program_kw", "discomfort_program_f_h"):
            assert float(capped[home][key]) == pytest.approx(float(row[key]), rel=1e-9, abs=1e-9), (home, key)
    # A cap that binds: coordinated, H00002 named, the cap held.
    code, out, err = run(run_cli, data, hard, tmp_path / "b.xlsx", "--fleet-peak-kw", "44")
    assert code == 0, err
    assert "H00002" in err and "soft" in err, err
    _, value = names(tmp_path / "b.xlsx")
    assert value("fleet_peak_program_kw") <= 44 * (1 + 1e-9)


def test_the_uncapped_fleet_says_which_hard_homes_were_planned_soft(data, fleets, tmp_path, run_cli):
    """QA 5 #2: optimize refuses a hard zone it cannot keep (exit 3); the fleet plans that home's
    day soft as the cap does, and must say so, once per home-day, with or without a cap."""
    _, hard = fleets
    code, out, err = run(run_cli, data, hard, tmp_path / "u.xlsx")
    assert code == 0, err
    said = [ln for ln in err.splitlines() if "cannot keep the hard comfort zone" in ln]
    assert said == ["alm-sheet: warning: home H00002, 2023-08-15: the room cannot keep the hard comfort zone; that "
                    "day was planned with the soft zone"], err
    code, out, err = run(run_cli, data, hard, tmp_path / "c.xlsx", "--fleet-peak-kw", "1000")
    assert [ln for ln in err.splitlines() if "cannot keep the hard comfort zone" in ln] == said, err


def test_a_hard_home_planned_soft_weighs_its_discomfort_in_the_coordination_cost(data, fleets, tmp_path, run_cli):
    """QA 5 #1: the discomfort a soft-planned hard home gives up under the cap is paid at the
    soft plan's penalty (its LP weighed it so); today's code counted it at 0."""
    _, hard = fleets
    code, out, err = run(run_cli, data, hard, tmp_path / "u.xlsx", days=2)
    assert code == 0, err
    code, out, err = run(run_cli, data, hard, tmp_path / "b.xlsx", "--fleet-peak-kw", "37", days=2)
    assert code == 3, err  # held by leaving comfort
    _, value = names(tmp_path / "b.xlsx")
    uncapped, rows = homes_rows(tmp_path / "u_homes.csv"), homes_rows(tmp_path / "b_homes.csv")
    penalty = 1000.0  # the sample workbook's discomfort_penalty_per_f_h, as every sample home's
    added = value("fleet_coordination_discomfort_f_h")
    # H00002 (hard, planned soft) gave comfort up under the cap
    assert float(rows["H00002"]["discomfort_program_f_h"]) > float(uncapped["H00002"]["discomfort_program_f_h"]) + 0.1
    assert value("fleet_coordination_cost") == pytest.approx(
        value("fleet_coordination_energy_cost") + penalty * added, rel=1e-6, abs=1e-6)


def test_the_priced_home_step_falls_back_like_the_day_ahead_plan(data, fleets):
    from alm_sheet.fleet.coordinate import HomeDay, priced_step
    from alm_sheet.fleet.homes import read_fleet
    from alm_sheet.fleet.series import load_location
    from alm_sheet.fleet.simulate import comfort, driving_temperature
    from alm_sheet.mpc import day_ahead_plan

    prices, weather = data
    home = next(h for h in read_fleet(fleets[1]).homes if h.home_id == "H00002")
    s = load_location([prices], weather, home.location, None, "2023-08-15", 1)
    td = driving_temperature(home, s)
    cmin, cmax = comfort(home, 24)
    day = HomeDay(home.settings, s.price_da, td, cmin, cmax, home.settings.t_initial_f, None)
    power, _, soft = priced_step(day)
    assert soft
    planned, _ = day_ahead_plan(home.settings, home.settings, s.price_da, td, cmin, cmax, s.day, "highs")
    assert np.array_equal(power, planned)


def coordination_days(path):
    wb = openpyxl.load_workbook(path)
    sheet = wb["Coordination"]
    header = [c.value for c in sheet[1]]
    rows = [dict(zip(header, [c.value for c in r])) for r in sheet.iter_rows(min_row=2)]
    return [r for r in rows if r["iterations"] is not None]


@pytest.mark.parametrize("extra, converged", [(("--max-iterations", "3"), False), ((), True)])
def test_the_coordination_sheet_days_add_up_to_the_total(data, fleets, tmp_path, run_cli, extra, converged):
    """QA 4 #2, #3: 44 kW on 10 homes over 2 days. Unconverged: no 'held only by leaving the
    comfort zones' (a half-done combination is not a property of the cap); either way the sheet's
    per-day costs sum to the printed and defined-name total."""
    plain, _ = fleets
    code, out, err = run(run_cli, data, plain, tmp_path / "f.xlsx", "--fleet-peak-kw", "44", *extra, days=2)
    assert code == (0 if converged else 4), err
    assert "held only by leaving the comfort zones" not in err, err
    if not converged:
        assert "did not converge" in err
    days = coordination_days(tmp_path / "f.xlsx")
    assert len(days) == 2
    assert all(d["converged"] is converged for d in days)
    _, value = names(tmp_path / "f.xlsx")
    total = value("fleet_coordination_cost")
    assert sum(d["coordination_cost_usd"] for d in days) == pytest.approx(total, rel=1e-9, abs=1e-9)
    line = next(ln for ln in out.splitlines() if "coordination costs" in ln)
    assert f"coordination costs ${total:,.2f}" in line or f"coordination costs ${total:,.4f}" in line, line


def test_a_cap_impossible_on_day_2_only_keeps_the_run(data, fleets, tmp_path, run_cli):
    """QA 4 #4: 10 homes with a hard zone they can keep (comfort_max + 6 °F), 2023-08-14..15, 26 kW:
    the 14th holds it, the 15th's afternoon cannot. The run is not thrown away: outputs written,
    the day named with its hour and kW, exit 4; the Coordination sheet says which day held it."""
    plain, hard = fleets
    book = hard.parent / "hard.xlsx"
    lines = plain.read_text().splitlines()
    header = lines[0].split(",")
    i = header.index("comfort_max_f")
    rows = []
    for ln in lines[1:]:
        cells = ln.split(",")
        cells[i] = f"{float(cells[i]) + 6:.2f}"
        rows.append(",".join(cells) + f",{book}")
    fleet = tmp_path / "allhard.csv"
    fleet.write_text("\n".join([lines[0] + ",settings_workbook"] + rows) + "\n")
    prices, weather = data
    code, out, err = run_cli("fleet", fleet, "--prices", prices, "--weather", weather, "--start", "2023-08-14",
                             "--days", "2", "--workers", "0", "--no-progress", "-o", tmp_path / "f.xlsx",
                             "--fleet-peak-kw", "26")
    assert code == 4, err
    line = next(ln for ln in err.splitlines() if "no schedule of the homes holds the cap 26 kW" in ln)
    assert line.startswith("alm-sheet: day 2023-08-15: 2023-08-15 ") and "kW over it" in line, err
    assert "did not converge" not in err and "held only by leaving" not in err, err
    days = coordination_days(tmp_path / "f.xlsx")
    assert [d["cap_held"] for d in days] == [True, False]
    assert days[0]["peak_kw"] <= 26 * (1 + 1e-9) < days[1]["peak_kw"]
    _, value = names(tmp_path / "f.xlsx")
    assert sum(d["coordination_cost_usd"] for d in days) == pytest.approx(value("fleet_coordination_cost"), rel=1e-9)


def test_a_part_load_home_keeps_its_plan_inside_the_cap(data, fleets, tmp_path, run_cli):
    """QA 4 #10: H00003 with the sample's part-load workbook (a MILP) at 44 kW: it is not dropped
    from the fleet; its uncoordinated plan stays, and the cap holds the whole fleet, it included."""
    plain, _ = fleets
    lines = plain.read_text().splitlines()
    part = ROOT / "samples" / "ercot_houston_2023-08-15_partload.xlsx"
    fleet = tmp_path / "f10part.csv"
    fleet.write_text("\n".join([lines[0] + ",settings_workbook"]
                               + [ln + (f",{part}" if ln.startswith("H00003,") else ",") for ln in lines[1:]]) + "\n")
    code, out, err = run(run_cli, data, fleet, tmp_path / "u.xlsx")
    assert code == 0, err
    code, out, err = run(run_cli, data, fleet, tmp_path / "c.xlsx", "--fleet-peak-kw", "44")
    assert code == 0, err
    assert out.startswith("10 homes"), out
    uncapped, capped = homes_rows(tmp_path / "u_homes.csv"), homes_rows(tmp_path / "c_homes.csv")
    assert capped["H00003"]["status"] == "ok"
    for key in ("cost_program_usd", "energy_program_kwh", "peak_program_kw"):
        assert float(capped["H00003"][key]) == float(uncapped["H00003"][key]), key
    import pandas as pd

    hourly = pd.read_parquet(tmp_path / "c_hourly.parquet")
    assert hourly["load_program_kw"].max() <= 44 * (1 + 1e-9)
    _, value = names(tmp_path / "c.xlsx")
    assert value("fleet_peak_program_kw") <= 44 * (1 + 1e-9)
    total = sum(float(r["energy_program_kwh"]) for r in capped.values())
    assert hourly["load_program_kw"].sum() == pytest.approx(total, rel=1e-9)
