"""The fleet peak cap against the joint LP, on the coordination cost itself (cents, not the
~$135k penalty-dominated objective), the cap's shadow price per hour, and the two ways a cap can
be too tight: held only by leaving the comfort zones, or below the homes' lowest possible load.

``fixtures/fleet/qa3_good20.csv`` is the first 20 homes of the sample fleet QA round 3 used
(the sample as it was before it was redrawn), kept so its cases stay the same numbers.
"""

import shutil
from pathlib import Path

import numpy as np
import pytest
from fleet_data import SAMPLE, cut_data

ROOT = Path(__file__).resolve().parents[1]
QA20 = ROOT / "tests" / "fixtures" / "fleet" / "qa3_good20.csv"


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """The sample price and weather files cut to 2023-08-14..17 (the rows kept unchanged)."""
    return cut_data(tmp_path_factory.mktemp("data"), "2023-08-14", "2023-08-17")


def home_days(data, fleet, n=20, start="2023-08-15"):
    from alm_sheet.fleet.coordinate import HomeDay
    from alm_sheet.fleet.homes import read_fleet
    from alm_sheet.fleet.series import load_location
    from alm_sheet.fleet.simulate import comfort, driving_temperature

    prices, weather = data
    homes = read_fleet(fleet).homes[:n]
    series = {loc: load_location([prices], weather, loc, None, start, 1) for loc in {h.location for h in homes}}
    days = []
    for h in homes:
        s = series[h.location]
        cmin, cmax = comfort(h, 24)
        days.append(HomeDay(h.settings, s.price_da, driving_temperature(h, s), cmin, cmax, h.settings.t_initial_f,
                            None))
    return days


def joint_value(days, cap_kw):
    """The joint LP's optimal value with a per-hour cap (array): the reference."""
    from alm_sheet.fleet.coordinate import joint_day_lp

    return joint_day_lp(days, cap_kw)[1]


def unique_dual_hours(days, cap, base_value, delta_kw=1e-3):
    """Hours whose cap dual is the same in every optimal dual solution of the joint LP: the
    value V(cap) has equal one-sided slopes there (∂V is the set of optimal duals, and the
    one-sided slopes along hour k are its max and min k-th component)."""
    hours = []
    for k in range(24):
        up, down = np.full(24, cap, dtype=float), np.full(24, cap, dtype=float)
        up[k] += delta_kw
        down[k] -= delta_kw
        right = (base_value - joint_value(days, up)) / delta_kw
        left = (joint_value(days, down) - base_value) / delta_kw
        if abs(left - right) <= 1e-6 * max(1.0, abs(left)):
            hours.append((k, 1000.0 * left))  # $/MWh
    return hours


@pytest.mark.parametrize("fleet, cap", [(QA20, 55.0), (QA20, 50.0), (SAMPLE, None)])
def test_coordination_cost_and_shadow_prices_equal_the_joint_lp(data, fleet, cap):
    from alm_sheet.fleet.coordinate import coordinate_day, joint_day_lp, priced_chunk

    days = home_days(data, fleet)
    plain, plain_cost, _ = priced_chunk(days, None)
    if cap is None:
        cap = 0.8 * plain.sum(axis=0).max()  # binds in the afternoon
    assert plain.sum(axis=0).max() > cap
    out = coordinate_day(lambda lam: priced_chunk(days, lam), len(days), 24, cap)
    joint_power, joint_objective, joint_price = joint_day_lp(days, cap)
    assert out.converged and 0 < out.iterations <= 60

    # The coordination cost (the objective the cap adds to the uncoordinated plans, $) equals the
    # joint LP's within the stated tolerance: tol × |cost| + ABS_TOL_USD per home.
    from alm_sheet.fleet.coordinate import ABS_TOL_USD, DEFAULT_TOL

    joint_cost = joint_objective - float(plain_cost.sum())
    assert joint_cost > 0
    assert abs(out.coordination_cost_usd - joint_cost) <= DEFAULT_TOL * joint_cost + ABS_TOL_USD * len(days)
    assert out.gap_usd <= DEFAULT_TOL * joint_cost + ABS_TOL_USD * len(days)

    # The aggregate: under the cap, and hour by hour the joint LP's (within 0.1 % of the cap: the
    # gap the tolerance leaves, and non-binding hours may tie).
    agg = out.power_kw.sum(axis=0)
    assert agg.max() <= cap * (1 + 1e-9)
    assert np.abs(agg - joint_power.sum(axis=0)).max() <= 1e-3 * cap
    binding = np.flatnonzero(joint_power.sum(axis=0) >= cap * (1 - 1e-9))
    assert set(np.flatnonzero(out.cap_price_per_mwh > 1e-6)) <= set(binding)

    # The shadow price per hour, where the joint LP's dual is unique: the same $/MWh.
    hours = unique_dual_hours(days, cap, joint_objective)
    assert len(hours) >= 20
    for k, price in hours:
        assert out.cap_price_per_mwh[k] == pytest.approx(price, rel=1e-4, abs=1e-3), k
        assert joint_price[k] == pytest.approx(price, rel=1e-4, abs=1e-3), k
    priced = [k for k, p in hours if p > 1e-3]
    assert priced  # the cap has a price where it binds
    if fleet == QA20 and cap == 55.0:
        assert priced == [12] and out.cap_price_per_mwh[12] == pytest.approx(1.033, abs=1e-3)  # QA 3 #1


def test_cap_held_only_by_leaving_the_comfort_zones_is_reported(data, tmp_path, run_cli):
    """QA 3 #3: 5 kW for 20 homes (a 52 kW baseline peak)."""
    prices, weather = data
    code, out, err = run_cli("fleet", QA20, "--prices", prices, "--weather", weather, "--start", "2023-08-15",
                             "--days", "1", "--workers", "0", "--no-progress", "-o", tmp_path / "f.xlsx",
                             "--fleet-peak-kw", "5")
    assert code == 3, err
    warning = [ln for ln in err.splitlines() if "comfort" in ln]
    assert len(warning) == 1 and "+" in warning[0] and "°F·h" in warning[0], err
    line = next(ln for ln in out.splitlines() if "coordination" in ln)
    assert "costs $-" not in line and "saved" not in line
    assert "discomfort +" in line  # the added °F·h are part of what coordination costs
    import openpyxl

    wb = openpyxl.load_workbook(tmp_path / "f.xlsx")

    def name(n):
        sheet, cell = list(wb.defined_names[n].destinations)[0]
        return wb[sheet][cell].value

    assert name("fleet_coordination_discomfort_f_h") > 1000
    assert name("fleet_coordination_cost") > 0  # energy change + penalty × added °F·h: never a saving
    assert name("fleet_coordination_energy_cost") < 0


def test_cap_below_the_homes_lowest_load_says_so_before_iterating(data, tmp_path, run_cli):
    """QA 3 #4: 10 homes with p_min_kw 2 (at least 20 kW in every hour) under a 15 kW cap."""
    import openpyxl

    prices, weather = data
    book = tmp_path / "pmin.xlsx"
    shutil.copy(ROOT / "samples" / "ercot_houston_2023-08-15_hot.xlsx", book)
    wb = openpyxl.load_workbook(book)
    sheet, cell = wb.defined_names["p_min_kw"].attr_text.replace("$", "").split("!")
    wb[sheet][cell] = 2
    wb.save(book)
    lines = QA20.read_text().splitlines()
    fleet = tmp_path / "pmin.csv"
    fleet.write_text("\n".join([lines[0] + ",settings_workbook"] + [ln + ",pmin.xlsx" for ln in lines[1:11]]) + "\n")
    code, out, err = run_cli("fleet", fleet, "--prices", prices, "--weather", weather, "--start", "2023-08-15",
                             "--days", "1", "--workers", "0", "--no-progress", "-o", tmp_path / "f.xlsx",
                             "--fleet-peak-kw", "15", "--max-iterations", "60")
    assert code == 4
    assert "the homes' lowest possible load is 20 kW > cap 15 kW" in err, err
    assert "2023-08-15 00:00" in err and len(err.strip().splitlines()) == 1
    assert "iteration" not in err
    assert not (tmp_path / "f.xlsx").exists()


def test_a_cap_only_hard_comfort_zones_make_impossible_names_the_hour_and_the_kw(data):
    """No p_min here (lowest load 0): homes whose comfort zone is hard must cool in the afternoon
    whatever the price; the overflow left at the price ceiling is the answer, not a hang."""
    import dataclasses

    from alm_sheet.fleet.coordinate import CapInfeasibleError, coordinate_day, lowest_load_kw, price_ceiling_per_mwh
    from alm_sheet.fleet.coordinate import priced_chunk

    days = []
    for d in home_days(data, QA20):
        hard = dataclasses.replace(d, settings=d.settings.with_values(comfort_mode="hard",
                                                                      comfort_max_f=d.settings.comfort_max_f + 6))
        try:
            priced_chunk([hard], soft_fallback=False)  # keep the homes whose hard zone their unit can hold at all
        except Exception:  # noqa: BLE001 - InfeasibleError: too small a unit for the day
            continue
        days.append(hard)
    assert len(days) >= 10
    lowest = np.sum([lowest_load_kw(d) for d in days], axis=0)
    assert lowest.max() == 0
    with pytest.raises(CapInfeasibleError, match=r"hour \d+: no schedule of the homes holds the cap 2 kW: the load "
                                                 r"stays [\d.]+ kW over it at a price of"):
        coordinate_day(lambda lam: priced_chunk(days, lam), len(days), 24, 2.0, lowest_kw=lowest,
                       ceiling_per_mwh=price_ceiling_per_mwh(days))
