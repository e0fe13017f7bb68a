"""The room model, the baseline, levels and the LP optimum, on hand-computed values and real days."""

import numpy as np
import pytest
from scipy.optimize import linprog

from alm_sheet.errors import InfeasibleError
from alm_sheet.levels import level_to_power_kw, power_to_level
from alm_sheet.plan import make_plan
from alm_sheet.settings import HourlyInputs, Settings, expand_comfort
from alm_sheet.thermal import next_temperature_f, simulate_temperature_f, thermostat_schedule


def hourly(prices, t_out, settings=Settings(), hours=None):
    n = len(prices)
    lo, hi = expand_comfort(settings, n)
    return HourlyInputs(hours or list(range(n)), np.asarray(prices, float), np.asarray(t_out, float), lo, hi)


def test_model_step_matches_hand_computation():
    # 0.8·72 + 0.2·(90 − 1.5·10) = 57.6 + 15 = 72.6
    assert next_temperature_f(72.0, 90.0, 10.0, 0.8, -1.5) == pytest.approx(72.6)
    temps = simulate_temperature_f(72.0, [90.0, 90.0, 80.0], [10.0, 0.0, 20.0], 0.8, -1.5)
    # 72.6; 0.8·72.6 + 0.2·90 = 76.08; 0.8·76.08 + 0.2·(80 − 30) = 70.864
    assert temps == pytest.approx([72.6, 76.08, 70.864])


def test_thermostat_holds_set_point_and_clips():
    power, temps = thermostat_schedule(72.0, [90.0, 90.0, 60.0, 200.0], 72.0, 0.8, -1.5, 0.0, 20.0)
    # Holding 72 °F at Tout 90: 0.2·(90 − 1.5 P) = 72 − 57.6 → P = 12 kW.
    assert power[:2] == pytest.approx([12.0, 12.0])
    assert power[2] == 0.0  # cold outside: an AC cannot heat
    assert power[3] == 20.0  # 200 °F outside would need more than Pmax
    assert temps == pytest.approx([72.0, 72.0, 69.6, 0.8 * 69.6 + 0.2 * (200 - 30)])


def test_levels_are_the_nearest_of_21():
    assert power_to_level([0, 0.49, 0.5, 10, 19.6, 20, 20.3], 20).tolist() == [0, 0, 1, 10, 20, 20, 20]
    assert power_to_level([9.999999999], 20).tolist() == [10]
    assert level_to_power_kw([0, 7, 20], 20).tolist() == [0.0, 7.0, 20.0]


def independent_optimum(settings, prices_per_mwh, t_out, cmin, cmax):
    """The same problem, formulated differently: T eliminated in closed form, solved by scipy."""
    n = len(prices_per_mwh)
    eps, gamma = settings.epsilon, settings.gamma_f_per_kw
    a = np.array([eps ** (k + 1) * settings.t_initial_f
                  + sum(eps ** (k - j) * (1 - eps) * t_out[j] for j in range(k + 1)) for k in range(n)])
    B = np.array([[eps ** (k - j) * (1 - eps) * gamma if j <= k else 0.0 for j in range(n)] for k in range(n)])
    eye = np.eye(n)
    c = np.concatenate([np.asarray(prices_per_mwh) / 1000.0, np.full(2 * n, settings.discomfort_penalty_per_f_h)])
    A = np.block([[B, -eye, np.zeros((n, n))], [-B, np.zeros((n, n)), -eye]])
    b = np.concatenate([cmax - a, a - cmin])
    bounds = [(settings.p_min_kw, settings.p_max_kw)] * n + [(0, None)] * (2 * n)
    res = linprog(c, A_ub=A, b_ub=b, bounds=bounds, method="highs")
    assert res.status == 0
    return res.fun


@pytest.mark.parametrize("day", ["2023-08-15", "2022-07-20", "2021-06-15", "2020-09-01", "2024-08-20"])
def test_lp_optimum_equals_independent_solver_on_real_ercot_days(ercot_days, day):
    rows = ercot_days[day]
    prices = [p for _, p, _ in rows]
    t_out = [t for _, _, t in rows]
    s = Settings(t_initial_f=74.0)
    h = hourly(prices, t_out, s)
    plan = make_plan(s, h, "cbc")
    expected = independent_optimum(s, np.array(prices), np.array(t_out), h.comfort_min_f, h.comfort_max_f)
    assert plan.objective == pytest.approx(expected, rel=1e-6, abs=1e-6)
    assert plan.solver_status == "Optimal"


def test_lp_optimum_on_cool_boston_days_with_discomfort(boston_days):
    for day in ("2020-08-20", "2020-09-12", "2020-09-15"):
        rows = boston_days[day]
        prices = [p for _, p, _ in rows]
        t_out = [t for _, _, t in rows]
        s = Settings()
        h = hourly(prices, t_out, s)
        plan = make_plan(s, h, "cbc")
        expected = independent_optimum(s, np.array(prices), np.array(t_out), h.comfort_min_f, h.comfort_max_f)
        assert plan.objective == pytest.approx(expected, rel=1e-6)
        assert plan.discomfort_f_h > 1.0  # nights below 70 °F outside: the room cools below the zone
        assert any("too cold outside" in n for n in plan.notes)


def test_highs_backend_gives_the_cbc_optimum(ercot_days):
    rows = ercot_days["2023-08-15"]
    h = hourly([p for _, p, _ in rows], [t for _, _, t in rows])
    a, b = make_plan(Settings(), h, "cbc"), make_plan(Settings(), h, "highs")
    assert a.objective == pytest.approx(b.objective, rel=1e-7)
    assert a.cost_elastic == pytest.approx(b.cost_elastic, abs=0.005)


def test_elastic_never_costs_more_than_a_comfortable_baseline(ercot_days):
    checked = 0
    for day in sorted(ercot_days)[::10]:
        rows = ercot_days[day]
        h = hourly([p for _, p, _ in rows], [t for _, _, t in rows])
        for s in (Settings(), Settings(ramp_kw_per_h=4.0, p_initial_kw=10.0), Settings(min_part_load=0.5)):
            plan = make_plan(s, h, "highs")
            if plan.discomfort_inelastic_f_h == 0:
                checked += 1
                assert plan.cost_elastic <= plan.cost_inelastic + 1e-7, (day, s)
    assert checked > 100


def test_schedule_respects_bounds_ramp_and_part_load(ercot_days):
    rows = ercot_days["2023-08-15"]
    h = hourly([p for _, p, _ in rows], [t for _, _, t in rows])
    s = Settings(p_min_kw=2.0, p_max_kw=18.0, ramp_kw_per_h=3.0, p_initial_kw=5.0)
    plan = make_plan(s, h, "cbc")
    p = plan.power_elastic_kw
    assert p.min() >= 2.0 - 1e-9 and p.max() <= 18.0 + 1e-9
    steps = np.diff(np.concatenate([[5.0], p]))
    assert np.abs(steps).max() <= 3.0 + 1e-7
    pl = make_plan(Settings(min_part_load=0.5), h, "cbc")
    q = pl.power_elastic_kw
    assert np.all((q == 0) | ((q >= 10.0 - 1e-7) & (q <= 20.0 + 1e-9))), q
    assert np.any(q == 0) and np.any(q >= 10)
    # The MILP can only cost more than the continuous LP, never less.
    assert pl.objective >= make_plan(Settings(), h, "cbc").objective - 1e-7


def test_soft_comfort_reports_the_degree_hours_physics_forces():
    # 60 °F outside, T(0) = 72: with the AC off the room cools 72 → 69.6 → 67.68 → 66.144.
    s = Settings()
    plan = make_plan(s, hourly([30.0, 30.0, 30.0], [60.0, 60.0, 60.0], s))
    assert plan.power_elastic_kw.tolist() == [0.0, 0.0, 0.0]
    assert plan.discomfort_elastic_hour == pytest.approx([0.4, 2.32, 3.856])
    assert plan.discomfort_f_h == pytest.approx(6.576)
    assert plan.notes[1] == "hour 1: too cold outside (Tout 60 °F), an AC cannot heat to stay above 70 °F"


def test_too_hot_for_the_unit_is_explained_and_minimised():
    s = Settings(p_max_kw=10.0, t_initial_f=75.0)
    plan = make_plan(s, hourly([50.0] * 4, [110.0] * 4, s))
    assert plan.power_elastic_kw == pytest.approx([10.0] * 4)  # never less than the unit can do
    assert "hour 0: Tout 110 °F needs more than Pmax 10 kW to stay below 75 °F" == plan.notes[0]
    # T(1) = 0.8·75 + 0.2·(110 − 15) = 79
    assert plan.temp_elastic_f[0] == pytest.approx(79.0)


def test_low_penalty_trades_comfort_for_money_and_says_so():
    s = Settings(discomfort_penalty_per_f_h=0.001)
    plan = make_plan(s, hourly([3000.0] * 3, [95.0] * 3, s))
    assert plan.power_elastic_kw.max() == 0.0
    assert plan.discomfort_f_h > 0
    assert "costs more than the discomfort penalty" in plan.notes[0]


def test_hard_comfort_infeasible_is_a_clear_error():
    s = Settings(comfort_mode="hard")
    with pytest.raises(InfeasibleError, match=r"cannot be kept.*hours 0 to 2: too cold outside \(Tout 50 °F\)"):
        make_plan(s, hourly([30.0] * 3, [50.0] * 3, s))
    ok = make_plan(s, hourly([30.0] * 3, [85.0] * 3, s))
    assert ok.discomfort_f_h == 0.0


def test_negative_prices_pay_for_precooling_within_the_zone():
    s = Settings(t_initial_f=72.0)
    prices = [-50.0, -50.0, 200.0, 200.0]
    plan = make_plan(s, hourly(prices, [95.0] * 4, s))
    assert plan.power_elastic_kw[0] > plan.power_elastic_kw[2]
    assert plan.temp_elastic_f.min() >= 70.0 - 1e-6  # the penalty keeps it out of over-cooling
    assert plan.cost_elastic_hour[0] < 0


def test_cents_per_kwh_prices_give_dollars():
    s = Settings(price_unit="¢/kWh")
    plan = make_plan(s, hourly([12.0] * 2, [90.0] * 2, s))
    # 12 ¢/kWh = 120 $/MWh; cost = P kW · 1 h · $0.12
    assert plan.cost_elastic == pytest.approx(plan.energy_elastic_kwh * 0.12)
    assert plan.price_per_mwh.tolist() == [120.0, 120.0]


def test_part_load_milp_warm_start_keeps_the_optimum(ercot_days):
    from alm_sheet.formulation import build_lp
    from alm_sheet.solvers import solve

    s = Settings(min_part_load=0.5)
    for day in ("2023-08-15", "2021-06-15", "2024-08-20"):
        rows = ercot_days[day]
        h = hourly([p for _, p, _ in rows], [t for _, _, t in rows], s)
        lp = build_lp(s, h.price_da, h.t_out_f, h.comfort_min_f, h.comfort_max_f)
        cold = solve(lp, "cbc")
        plan = make_plan(s, h, "cbc")  # starts CBC from the thermostat's schedule
        assert plan.objective == pytest.approx(cold.objective, rel=1e-7)
        assert plan.objective == pytest.approx(solve(lp, "highs").objective, rel=1e-6)
