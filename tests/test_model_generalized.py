"""The generalized model T(k+1) = ε·T(k) + (1−ε)·(β·Tout(k) + γ·P(k) + g(k)) in every path, with
β ≠ 1 and g ≠ 0: the LP against an independent scipy formulation, plan temperatures against
thermal.simulate_temperature_f, the baseline holding the set point, the explanations, the
workbook contract (new Inputs rows, the optional Hourly column, old workbooks, bad cells), the
warm MPC path against the rebuilt one, mpc with a plant that differs from the model, the
backtest and run with a heat gain profile, and the Calc button on LibreOffice."""

import datetime as dt
import shutil
import sqlite3
from pathlib import Path

import numpy as np
import openpyxl
import pytest
from scipy.optimize import linprog

from alm_sheet import contract as C
from alm_sheet.mpc import MpcOptions, run_mpc
from alm_sheet.plan import make_plan
from alm_sheet.settings import HourlyInputs, Settings
from alm_sheet.thermal import next_temperature_f, simulate_temperature_f
from alm_sheet.workbook import read_workbook

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "samples"
HOT = SAMPLES / "ercot_houston_2023-08-15_hot.xlsx"
WEEK = SAMPLES / "ercot_houston_2023-08-10_week_da_rt.xlsx"
OLD_HOT = ROOT / "tests" / "fixtures" / "model" / "old_format_hot.xlsx"  # saved before the new inputs existed
# A well-insulated home (issue #10's fit of a real one): the room relaxes toward ~73 °F, not outdoor air.
BETA, G = 0.06, 68.0


def independent_lp(settings: Settings, hourly: HourlyInputs, gain):
    """The day as scipy's linprog sees it, written from the equation, not from formulation.py:
    x = [P(0..N−1), T(1..N), over, under]; returns the optimal objective ($)."""
    s = settings
    n = hourly.n_hours
    price = np.asarray(hourly.price_da, dtype=float) * s.price_factor
    td = s.outdoor_coupling * np.asarray(hourly.t_out_f) + np.broadcast_to(gain, (n,))
    cost = np.concatenate([price / 1000.0, np.zeros(n), np.full(2 * n, s.discomfort_penalty_per_f_h)])
    a_eq = np.zeros((n, 4 * n))
    b_eq = (1 - s.epsilon) * td
    for k in range(n):
        a_eq[k, n + k] = 1.0
        a_eq[k, k] = -(1 - s.epsilon) * s.gamma_f_per_kw
        if k:
            a_eq[k, n + k - 1] = -s.epsilon
    b_eq[0] += s.epsilon * s.t_initial_f
    a_ub = np.zeros((2 * n, 4 * n))
    b_ub = np.concatenate([hourly.comfort_max_f, -np.asarray(hourly.comfort_min_f)])
    for k in range(n):
        a_ub[k, n + k], a_ub[k, 2 * n + k] = 1.0, -1.0  # T − over ≤ cmax
        a_ub[n + k, n + k], a_ub[n + k, 3 * n + k] = -1.0, -1.0  # −T − under ≤ −cmin
    bounds = [(s.p_min_kw, s.p_max_kw)] * n + [(None, None)] * n + [(0, None)] * (2 * n)
    res = linprog(cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq, bounds=bounds, method="highs")
    assert res.status == 0, res.message
    return res.fun


def hot_day(beta=BETA, g=G, hourly_gain=None):
    settings, hourly, _ = read_workbook(HOT)
    settings = settings.with_values(outdoor_coupling=beta, heat_gain_f=g)
    if hourly_gain is not None:
        hourly = HourlyInputs(hourly.hour_start, hourly.price_da, hourly.t_out_f, hourly.comfort_min_f,
                              hourly.comfort_max_f, hourly.price_rt, heat_gain_f=np.asarray(hourly_gain, float))
    return settings, hourly


# A day of sun: more heat gain in the afternoon (°F), as a fitted per-hour g would show.
AFTERNOON_GAIN = G + 6.0 * np.clip(np.sin((np.arange(24) - 8) / 12 * np.pi), 0, None)


@pytest.mark.parametrize("solver", ["cbc", "highs"])
@pytest.mark.parametrize("beta,g,per_hour", [(BETA, G, False), (0.5, 30.0, True), (1.0, 8.0, False)])
def test_lp_optimum_equals_an_independent_linprog(solver, beta, g, per_hour):
    settings, hourly = hot_day(beta, g, AFTERNOON_GAIN - G + g if per_hour else None)
    plan = make_plan(settings, hourly, solver)
    gain = hourly.heat_gain_f if per_hour else g
    assert plan.objective == pytest.approx(independent_lp(settings, hourly, gain), rel=1e-7, abs=1e-6)
    # The plan's temperatures are the model's: the thermal module with the same β, g.
    np.testing.assert_allclose(plan.temp_elastic_f, simulate_temperature_f(
        settings.t_initial_f, hourly.t_out_f, plan.power_elastic_kw, settings.epsilon, settings.gamma_f_per_kw,
        beta, gain), atol=1e-9)
    # ... and not those of the paper's model: β and g did change the plan.
    paper = make_plan(settings.with_values(outdoor_coupling=1.0, heat_gain_f=0.0),
                      HourlyInputs(hourly.hour_start, hourly.price_da, hourly.t_out_f, hourly.comfort_min_f,
                                   hourly.comfort_max_f), solver)
    assert np.abs(paper.power_elastic_kw - plan.power_elastic_kw).max() > 0.5


def test_baseline_holds_the_set_point_of_the_generalized_room():
    settings, hourly = hot_day(0.2, 60.0)
    plan = make_plan(settings, hourly)
    np.testing.assert_allclose(plan.temp_inelastic_f, settings.t_set_f, atol=1e-9)
    # It runs what this room needs (Td = 0.2·Tout + 60 °F), far less than in the paper's room.
    td = 0.2 * hourly.t_out_f + 60.0
    want = ((settings.t_set_f - settings.epsilon * settings.t_set_f) / (1 - settings.epsilon) - td) / \
        settings.gamma_f_per_kw
    np.testing.assert_allclose(plan.power_inelastic_kw[1:], want[1:], atol=1e-9)
    assert plan.power_inelastic_kw.sum() < 0.5 * make_plan(*read_workbook(HOT)[:2]).power_inelastic_kw.sum()


def _day(t_out, price=30.0):
    n = len(t_out)
    return HourlyInputs(list(range(n)), np.full(n, price), np.asarray(t_out, float), np.full(n, 70.0),
                        np.full(n, 75.0))


def test_explanations_name_the_balance_temperature():
    # The AC off, and the room still falls below 70 °F: its balance 0.06·80 + 60 = 64.8 °F is cold.
    cold = make_plan(Settings(outdoor_coupling=0.06, heat_gain_f=60.0, t_initial_f=71.0), _day([80.0] * 4))
    note = cold.notes[-1]
    assert note == ("hour 3: too cold with the AC off (the balance temperature 64.8 °F (0.06·Tout 80 °F + 60 °F)), "
                    "an AC cannot heat to stay above 70 °F")
    # A gain of 120 °F with no outdoor coupling needs more than Pmax to stay below 75 °F.
    hot = make_plan(Settings(outdoor_coupling=0.0, heat_gain_f=120.0), _day([90.0] * 3))
    assert hot.notes[0] == ("hour 0: the balance temperature 120.0 °F (0·Tout 90 °F + 120 °F) needs more than "
                            "Pmax 20 kW to stay below 75 °F")
    # A negative g reads as a minus sign; the paper's model keeps its words exactly.
    neg = make_plan(Settings(outdoor_coupling=0.5, heat_gain_f=-10.0, t_initial_f=70.5), _day([60.0] * 2))
    assert "(0.5·Tout 60 °F − 10 °F)" in neg.notes[-1]
    paper = make_plan(Settings(t_initial_f=70.5), _day([62.0] * 2))
    assert paper.notes[-1] == "hour 1: too cold outside (Tout 62 °F), an AC cannot heat to stay above 70 °F"


# ---------------------------------------------------------------- the workbook contract

def set_inputs(src, dst, hourly_gain=None, **values):
    wb = openpyxl.load_workbook(src)
    for name, value in values.items():
        sheet, cell = wb.defined_names[name].attr_text.replace("$", "").split("!")
        wb[sheet][cell] = value
    if hourly_gain is not None:
        sheet, cells = wb.defined_names["heat_gain_hourly_f"].attr_text.replace("$", "").split("!")
        first = int(cells.split(":")[0][1:])
        for k, v in enumerate(hourly_gain):
            wb[sheet][f"G{first + k}"] = v
    wb.save(dst)
    return dst


def test_template_has_the_new_inputs_with_names_units_and_help(tmp_path, run_cli):
    code, _, err = run_cli("new", tmp_path / "t.xlsx")
    assert code == 0, err
    wb = openpyxl.load_workbook(tmp_path / "t.xlsx")
    ws = wb["Inputs"]
    for name, label, unit, default in (("outdoor_coupling", "Outdoor coupling β", "0..1", 1),
                                       ("heat_gain_f", "Heat gain g", "°F", 0)):
        ref = wb.defined_names[name].attr_text
        row = int(ref.split("$")[-1])
        assert ref == C.scalar_ref(name)
        assert (ws[f"A{row}"].value, ws[f"B{row}"].value, ws[f"C{row}"].value, ws[f"E{row}"].value) == \
            (label, default, unit, name)
        assert "T(k+1)" in ws[f"D{row}"].value or "β·Tout + g" in ws[f"D{row}"].value
    # The older inputs keep their cells (messages and scripts name them).
    assert C.scalar_ref("epsilon") == "Inputs!$B$4" and C.scalar_ref("location") == "Inputs!$B$19"
    assert wb.defined_names["heat_gain_hourly_f"].attr_text == "Hourly!$G$4:$G$8787"
    assert wb["Hourly"]["G3"].value == "Heat gain g (°F, optional)"
    settings, hourly, _ = read_workbook(tmp_path / "t.xlsx")
    assert settings.is_paper_model and hourly.heat_gain_f is None


def test_cli_optimize_with_beta_g_and_a_per_hour_column(tmp_path, run_cli):
    gain = [None if k % 3 else float(AFTERNOON_GAIN[k]) for k in range(24)]  # empty cells: the constant
    book = set_inputs(HOT, tmp_path / "g.xlsx", hourly_gain=gain, outdoor_coupling=BETA, heat_gain_f=G)
    code, out, err = run_cli("optimize", book, "-o", tmp_path / "out.xlsx")
    assert code == 0, err
    settings, hourly, _ = read_workbook(tmp_path / "out.xlsx")
    assert (settings.outdoor_coupling, settings.heat_gain_f) == (BETA, G)
    expected_gain = np.array([G if v is None else v for v in gain])
    np.testing.assert_array_equal(hourly.heat_gain_f, expected_gain)
    wb = openpyxl.load_workbook(tmp_path / "out.xlsx")
    rs = wb["Results"]
    first = C.RESULTS_FIRST_ROW
    power = np.array([rs[f"C{first + k}"].value for k in range(24)])
    temp = np.array([rs[f"D{first + k}"].value for k in range(24)])
    base_temp = np.array([rs[f"H{first + k}"].value for k in range(24)])
    np.testing.assert_allclose(temp, simulate_temperature_f(settings.t_initial_f, hourly.t_out_f, power,
                                                            settings.epsilon, settings.gamma_f_per_kw, BETA,
                                                            expected_gain), atol=1e-9)
    np.testing.assert_allclose(base_temp[1:], settings.t_set_f, atol=1e-9)
    plan = make_plan(settings, hourly)
    assert plan.objective == pytest.approx(independent_lp(settings, hourly, expected_gain), rel=1e-7)
    # Re-running on its own output gives the same plan; the digest sees the heat gain column.
    from alm_sheet.sheetio import inputs_digest
    assert inputs_digest(settings, hourly) != inputs_digest(settings, HourlyInputs(
        hourly.hour_start, hourly.price_da, hourly.t_out_f, hourly.comfort_min_f, hourly.comfort_max_f))


def test_old_workbook_without_the_new_names_works(tmp_path, run_cli):
    wb = openpyxl.load_workbook(OLD_HOT)
    assert "outdoor_coupling" not in wb.defined_names and "heat_gain_hourly_f" not in wb.defined_names
    shutil.copy(OLD_HOT, tmp_path / "old.xlsx")
    before = (tmp_path / "old.xlsx").read_bytes()
    code, out, err = run_cli("optimize", tmp_path / "old.xlsx", "-o", tmp_path / "old_out.xlsx")
    assert code == 0, err
    assert (tmp_path / "old.xlsx").read_bytes() == before
    settings, hourly, _ = read_workbook(tmp_path / "old_out.xlsx")
    assert settings.is_paper_model and hourly.heat_gain_f is None
    new = make_plan(*read_workbook(HOT)[:2])
    rs = openpyxl.load_workbook(tmp_path / "old_out.xlsx")["Results"]
    got = [rs[f"C{C.RESULTS_FIRST_ROW + k}"].value for k in range(24)]
    np.testing.assert_allclose(got, new.power_elastic_kw, atol=1e-9)
    code, out, err = run_cli("mpc", tmp_path / "old_out.xlsx", "-o", tmp_path / "old_mpc.xlsx", "--horizon", "6")
    assert code == 0, err


@pytest.mark.parametrize("change,message", [
    (dict(outdoor_coupling=1.5), "Inputs!B20 (outdoor_coupling): outdoor_coupling must be between 0 and 1, got 1.5"),
    (dict(outdoor_coupling="half"), "Inputs!B20 (outdoor_coupling): holds text 'half', a number is needed"),
    (dict(heat_gain_f=300), "Inputs!B21 (heat_gain_f): heat_gain_f must be between -200 and 200 °F, got 300.0"),
    (dict(heat_gain_f=None), "Inputs!B21 (heat_gain_f): is empty, a number is needed"),
    (dict(hourly_gain=[None, "sunny"]), "Hourly!G5 (heat_gain_hourly_f): holds text 'sunny', a number is needed"),
    (dict(hourly_gain=[None, None, 450.0]), "Hourly!G6 (heat_gain_hourly_f): heat_gain_hourly_f 450 in hour 2 is "
                                            "outside -200..200 °F"),
])
def test_bad_model_inputs_are_one_line_errors_naming_the_cell(tmp_path, run_cli, change, message):
    book = set_inputs(HOT, tmp_path / "bad.xlsx", **change)
    before = book.read_bytes()
    code, out, err = run_cli("optimize", book)
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert book.read_bytes() == before


def test_a_heat_gain_of_tens_of_degrees_is_accepted():
    Settings(outdoor_coupling=0.0, heat_gain_f=75.0).validate()
    Settings(outdoor_coupling=0.06, heat_gain_f=-40.0).validate()


# ---------------------------------------------------------------- receding horizon

def week(hours=72, **model):
    settings, hourly, _ = read_workbook(WEEK)
    settings = settings.with_values(**model)
    n = hours
    gain = None
    if "heat_gain_f" in model:
        gain = model["heat_gain_f"] + AFTERNOON_GAIN[np.arange(n) % 24] - G
    cut = HourlyInputs(hourly.hour_start[:n], hourly.price_da[:n], hourly.t_out_f[:n], hourly.comfort_min_f[:n],
                       hourly.comfort_max_f[:n], hourly.price_rt[:n], heat_gain_f=gain)
    return settings, cut


def test_warm_fast_path_equals_the_rebuilt_lp_with_a_per_hour_gain():
    settings, hourly = week(outdoor_coupling=0.3, heat_gain_f=50.0)
    fast = run_mpc(settings, hourly, MpcOptions(solver="highs-warm"))
    slow = run_mpc(settings, hourly, MpcOptions(solver="cbc"))
    np.testing.assert_allclose(fast.objective, slow.objective, rtol=1e-7, atol=1e-6)
    assert fast.cost_realized_rt == pytest.approx(slow.cost_realized_rt, abs=0.01)
    # The room (plant = model) follows the generalized model with the per-hour gain.
    np.testing.assert_allclose(fast.temp_f, simulate_temperature_f(
        settings.t_initial_f, hourly.t_out_f, fast.power_kw, settings.epsilon, settings.gamma_f_per_kw, 0.3,
        hourly.heat_gain_f), atol=1e-9)
    np.testing.assert_allclose(fast.temp_inelastic_f, settings.t_set_f, atol=1e-9)


def test_mpc_plant_beta_g_differs_from_the_model():
    settings, hourly = week(48)
    options = MpcOptions(plant_outdoor_coupling=0.2, plant_heat_gain_f=55.0, plant_gamma_f_per_kw=-2.0)
    result = run_mpc(settings, hourly, options)
    plant = dict(outdoor_coupling=0.2, heat_gain_f=55.0)
    # The applied power drives the plant, not the model.
    np.testing.assert_allclose(result.temp_f, simulate_temperature_f(
        settings.t_initial_f, hourly.t_out_f, result.power_kw, settings.epsilon, -2.0, **plant), atol=1e-9)
    np.testing.assert_allclose(result.temp_perfect_f, simulate_temperature_f(
        settings.t_initial_f, hourly.t_out_f, result.power_perfect_kw, settings.epsilon, -2.0, **plant), atol=1e-9)
    np.testing.assert_allclose(result.temp_da_plan_f, simulate_temperature_f(
        settings.t_initial_f, hourly.t_out_f, result.power_da_plan_kw, settings.epsilon, -2.0, **plant), atol=1e-9)
    # The thermostat of the real room: at the set point whenever it runs; at night the balance
    # 0.2·Tout + 55 °F is below it, the AC is off and the room cools on its own.
    running = result.power_inelastic_kw > 0
    assert running.sum() > 20 and (~running).sum() > 5
    np.testing.assert_allclose(result.temp_inelastic_f[running], settings.t_set_f, atol=1e-9)
    np.testing.assert_allclose(result.temp_inelastic_f, simulate_temperature_f(
        settings.t_initial_f, hourly.t_out_f, result.power_inelastic_kw, settings.epsilon, -2.0, **plant), atol=1e-9)
    # The model (the paper's room, hotter) over-cools this room: it drops below the zone.
    assert result.temp_f.min() < 70.0 - 0.5
    same = run_mpc(settings, hourly, MpcOptions())
    assert same.discomfort_mpc_f_h < result.discomfort_mpc_f_h


def test_cli_mpc_plant_options(tmp_path, run_cli):
    code, out, err = run_cli("mpc", WEEK, "-o", tmp_path / "m.xlsx", "--horizon", "12",
                             "--plant-outdoor-coupling", "0.5", "--plant-heat-gain-f", "30")
    assert code == 0, err
    settings, hourly, _ = read_workbook(tmp_path / "m.xlsx")
    wb = openpyxl.load_workbook(tmp_path / "m.xlsx")

    def column(name):
        sheet, cells = wb.defined_names[name].attr_text.replace("$", "").split("!")
        return np.array([c[0].value for c in wb[sheet.strip("'")][cells]], dtype=float)

    power, temp = column("mpc_power_kw"), column("mpc_temp_f")
    # The room written to the MPC sheet is the plant's (β 0.5, g 30 °F), driven by the applied power.
    np.testing.assert_allclose(temp, simulate_temperature_f(settings.t_initial_f, hourly.t_out_f, power,
                                                            settings.epsilon, settings.gamma_f_per_kw, 0.5, 30.0),
                               atol=1e-9)
    assert f"-> {tmp_path / 'm.xlsx'}" in out
    code, out, err = run_cli("mpc", WEEK, "-o", tmp_path / "m2.xlsx", "--plant-outdoor-coupling", "2")
    assert code == 2 and "--plant-outdoor-coupling: true outdoor_coupling must be between 0 and 1" in err
    code, out, err = run_cli("mpc", WEEK, "-o", tmp_path / "m2.xlsx", "--plant-heat-gain-f", "900")
    assert code == 2 and "--plant-heat-gain-f: true heat_gain_f must be between -200 and 200" in err


def test_cli_backtest_takes_beta_g_and_the_gain_profile_from_the_settings_book(tmp_path, run_cli):
    profile = [float(v) for v in AFTERNOON_GAIN]
    book = set_inputs(HOT, tmp_path / "s.xlsx", hourly_gain=profile, outdoor_coupling=BETA, heat_gain_f=G)
    code, out, err = run_cli(
        "backtest", "--prices", SAMPLES / "prices" / "ercot_hubs_DA_RT_hourly_2020-2024_JunSep.csv",
        "--weather", SAMPLES / "weather" / "ercot_houston_dallas_temperature_hourly_2020-2024_JunSep_plus_winter_events.csv",
        "--location", "HB_HOUSTON", "--start", "2023-08-01", "--days", "2", "--settings", book,
        "-o", tmp_path / "bt.xlsx", "--no-progress")
    assert code == 0, err
    wb = openpyxl.load_workbook(tmp_path / "bt.xlsx")
    summary = {r[0]: r[1] for r in wb["Summary"].iter_rows(values_only=True) if r and r[0]}
    assert (summary["outdoor_coupling"], summary["heat_gain_f"]) == (BETA, G)
    assert "heat_gain_hourly_f" in summary["heat_gain_profile"]
    hs = wb["Hours"]
    cols = [c.value for c in hs[1]]
    rows = list(hs.iter_rows(min_row=2, values_only=True))
    t_out = np.array([r[cols.index("t_out_f")] for r in rows])
    hod = np.array([r[0].hour for r in rows])
    power = np.array([r[cols.index("mpc_power_kw")] for r in rows])
    temp = np.array([r[cols.index("mpc_temp_f")] for r in rows])
    # The MPC's room follows β, g and the per-hour profile (values are rounded to 1e-6 in the sheet).
    np.testing.assert_allclose(temp, simulate_temperature_f(74.0, t_out, power, 0.8, -1.5, BETA,
                                                            AFTERNOON_GAIN[hod]), atol=1e-4)
    np.testing.assert_allclose([r[cols.index("inelastic_temp_f")] for r in rows][1:], 72.0, atol=1e-6)


# ---------------------------------------------------------------- run (the hourly service)

def test_run_uses_beta_g_and_the_gain_profile(tmp_path, run_cli):
    from alm_sheet.board.sim import VirtualBoard
    from alm_sheet.runlog import RunLog

    profile = [float(v) for v in AFTERNOON_GAIN]
    book = set_inputs(HOT, tmp_path / "settings.xlsx", hourly_gain=profile, outdoor_coupling=BETA, heat_gain_f=G)
    prices = tmp_path / "prices.csv"
    src = SAMPLES / "prices" / "ercot_hubs_DA_RT_hourly_2020-2024_JunSep.csv"
    with open(src) as fh, open(prices, "w") as out:
        out.write(fh.readline())
        out.writelines(line for line in fh if "HB_HOUSTON" in line and line[:10] in ("2023-08-15", "2023-08-16"))
    with VirtualBoard(code=4321) as vb:
        code, out, err = run_cli("run", "--settings", book, "--prices", prices, "--location", "HB_HOUSTON",
                                 "--port", vb.port, "--code", "4321", "--clock", "sim", "--log", tmp_path / "r.sqlite",
                                 "--backoff", "0", "--start", "2023-08-15T11:00", "--steps", "3", "--t-out", "95")
    assert code == 0, err
    with RunLog.open(tmp_path / "r.sqlite", lock=False) as log:
        rows = log.rows()
        assert log.heat_gain_profile() == profile
        assert log.settings().outdoor_coupling == BETA
    for r in rows:
        hod = dt.datetime.fromisoformat(r["hour_local"]).hour
        assert r["temp_end_f"] == pytest.approx(next_temperature_f(
            r["temp_start_f"], r["t_out_f"], r["power_est_kw"], 0.8, -1.5, BETA, AFTERNOON_GAIN[hod]), abs=1e-9)
    code, out, err = run_cli("run-report", tmp_path / "r.sqlite", "-o", tmp_path / "run.xlsx")
    assert code == 0, err


# ---------------------------------------------------------------- the Calc button

def test_calc_button_optimize_honours_beta_g(tmp_path, run_cli):
    book = set_inputs(HOT, tmp_path / "g.xlsx", hourly_gain=[float(v) for v in AFTERNOON_GAIN],
                      outdoor_coupling=BETA, heat_gain_f=G)
    code, out, err = run_cli("lo-press", book, "-o", tmp_path / "calc.xlsx")
    assert code == 0, err
    settings, hourly, _ = read_workbook(book)
    plan = make_plan(settings, hourly)
    rs = openpyxl.load_workbook(tmp_path / "calc.xlsx", data_only=True)["Results"]
    first = C.RESULTS_FIRST_ROW
    np.testing.assert_allclose([rs[f"D{first + k}"].value for k in range(24)], plan.temp_elastic_f, atol=1e-6)
    np.testing.assert_allclose([rs[f"H{first + k}"].value for k in range(1, 24)], 72.0, atol=1e-6)
    assert rs[f"B{C.SUMMARY_ROW['cost_elastic']}"].value == pytest.approx(plan.cost_elastic, abs=1e-6)


# ---------------------------------------------------------------- what the sheets and the report say

def test_mpc_sheet_and_report_name_the_room_model(tmp_path, run_cli):
    import subprocess

    code, out, err = run_cli("mpc", WEEK, "-o", tmp_path / "m.xlsx", "--horizon", "6", "--plant-outdoor-coupling",
                             "0.5", "--plant-heat-gain-f", "30")
    assert code == 0, err
    wb = openpyxl.load_workbook(tmp_path / "m.xlsx")
    sheet, cell = wb.defined_names["mpc_plant"].attr_text.replace("$", "").split("!")
    assert wb[sheet][cell].value == "ε 0.8, γ −1.5 °F/kW, β 0.5, g 30 °F (model: ε 0.8, γ −1.5 °F/kW, β 1, g 0 °F)"
    book = set_inputs(HOT, tmp_path / "g.xlsx", outdoor_coupling=BETA, heat_gain_f=G)
    code, out, err = run_cli("report", book, "-o", tmp_path / "r.pdf")
    assert code == 0, err
    text = subprocess.run(["pdftotext", str(tmp_path / "r.pdf"), "-"], capture_output=True, text=True).stdout
    assert "Room model: ε 0.8, γ −1.5 °F/kW, β 0.06, g 68 °F" in text


def test_excel_buttons_honour_beta_g(tmp_path, run_cli):
    """Optimize and Run MPC through the xlwings store (over the stand-in object model of
    test_spreadsheet_xl) give what the command line gives for a generalized room."""
    from alm_sheet import xl
    from alm_sheet.workbook import open_workbook, save_workbook
    from test_spreadsheet_xl import _Book, _outputs, _values_of

    gain = [float(v) for v in AFTERNOON_GAIN]
    book = set_inputs(HOT, tmp_path / "g.xlsx", hourly_gain=gain, outdoor_coupling=BETA, heat_gain_f=G)
    code, _, err = run_cli("optimize", book, "-o", tmp_path / "cli.xlsx")
    assert code == 0, err
    wb = open_workbook(book)
    ok, message = xl.press("optimize", xl.XlwingsStore(_Book(wb, book.name)))
    assert ok, message
    save_workbook(wb, tmp_path / "pressed.xlsx")
    assert _outputs(tmp_path / "pressed.xlsx") == _outputs(tmp_path / "cli.xlsx")
    temps = _values_of(tmp_path / "pressed.xlsx", "temp_inelastic_f")
    np.testing.assert_allclose(np.ravel(temps)[1:], 72.0, atol=1e-9)

    week_book = set_inputs(WEEK, tmp_path / "w.xlsx", outdoor_coupling=0.5, heat_gain_f=30.0)
    code, _, err = run_cli("mpc", week_book, "-o", tmp_path / "wcli.xlsx", "--horizon", "24")
    assert code == 0, err
    wb = open_workbook(week_book)
    ok, message = xl.press("run_mpc", xl.XlwingsStore(_Book(wb, week_book.name)))
    assert ok, message
    save_workbook(wb, tmp_path / "wpressed.xlsx")
    for name in ("mpc_power_kw", "mpc_temp_f", "cost_realized_rt", "mpc_plant"):
        assert _values_of(tmp_path / "wpressed.xlsx", name) == _values_of(tmp_path / "wcli.xlsx", name), name
    assert _values_of(tmp_path / "wpressed.xlsx", "mpc_plant") == "the model: ε 0.8, γ −1.5 °F/kW, β 0.5, g 30 °F"


def test_fetch_into_keeps_the_heat_gain_of_the_hours_it_keeps(tmp_path):
    """Prices filled into the workbook (fetch --into, the Fetch button) keep each hour's g by its
    time stamp, like its outdoor temperature; new hours leave the cell empty (the constant)."""
    from alm_sheet.prices.into import fill_store
    from alm_sheet.workbook import _store, save_workbook

    gain = [float(v) for v in AFTERNOON_GAIN]
    book = set_inputs(HOT, tmp_path / "g.xlsx", hourly_gain=gain, heat_gain_f=G, outdoor_coupling=BETA)
    _, hourly, _ = read_workbook(book)
    hours = [hourly.hour_start[0] + dt.timedelta(hours=12 + k) for k in range(24)]  # 12 h later
    store = _store(book)
    fill_store(store, {"hour_start": hours, "price_da_per_mwh": [30.0] * 24}, "HB_HOUSTON", reuse_by_hour=True)
    save_workbook(store.wb, tmp_path / "filled.xlsx")
    _, filled, _ = read_workbook(tmp_path / "filled.xlsx")
    np.testing.assert_array_equal(filled.heat_gain_f[:12], gain[12:])
    np.testing.assert_array_equal(filled.heat_gain_f[12:], gain[:12])  # copied by clock hour, as Tout is


def test_calc_button_on_an_old_workbook(tmp_path, run_cli):
    """A workbook saved before the new inputs existed passes the Calc script's contract check and
    optimizes to the paper's plan."""
    shutil.copy(OLD_HOT, tmp_path / "old.xlsx")
    code, out, err = run_cli("lo-press", tmp_path / "old.xlsx", "-o", tmp_path / "old_calc.xlsx")
    assert code == 0, err
    rs = openpyxl.load_workbook(tmp_path / "old_calc.xlsx", data_only=True)["Results"]
    plan = make_plan(*read_workbook(HOT)[:2])
    np.testing.assert_allclose([rs[f"C{C.RESULTS_FIRST_ROW + k}"].value for k in range(24)], plan.power_elastic_kw,
                               atol=1e-6)
