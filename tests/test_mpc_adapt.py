"""What the controller knows: online adaptation (`--adapt`, strategies mpc_adapt and mpc_true),
outdoor forecasts (`--forecast perfect|persistence|FILE`) and noise on its view of the room,
on the real ERCOT/KIAH samples."""

import csv
import dataclasses
import datetime as dt

import numpy as np
import openpyxl
import pytest

from alm_sheet.backtest import load_season, run_backtest
from alm_sheet.cli import main
from alm_sheet.forecast import persistence_index, read_issued_forecasts
from alm_sheet.identification.online import OnlineAdapter, ThermalModel
from alm_sheet.mpc import MpcOptions, run_mpc
from alm_sheet.settings import Settings

from conftest import SAMPLES

ERCOT = SAMPLES / "prices" / "ercot_hubs_DA_RT_hourly_2020-2024_JunSep.csv"
TEXAS = SAMPLES / "weather" / "ercot_houston_dallas_temperature_hourly_2020-2024_JunSep_plus_winter_events.csv"


def _csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_adaptation_wins_back_three_quarters_of_what_a_wrong_gamma_costs(tmp_path, capsys):
    """The issue's case: 14 days of HB_HOUSTON from 2023-08-01, the room's γ is −1.1 while the
    workbook says −1.5. Adapting removes at least 3/4 of the discomfort gap between the MPC on the
    workbook's model and the MPC knowing the true plant, within the two weeks."""
    out = tmp_path / "card.xlsx"
    code = main(["backtest", "--prices", str(ERCOT), "--weather", str(TEXAS), "--location", "HB_HOUSTON",
                 "--start", "2023-08-01", "--days", "14", "--plant-gamma", "-1.1", "--adapt", "-o", str(out),
                 "--no-progress"])
    assert code == 0
    printed = capsys.readouterr().out
    total = _csv(tmp_path / "card.csv")[-1]
    d_mpc, d_adapt, d_true = (float(total[f"{s}_discomfort_f_h"]) for s in ("mpc", "mpc_adapt", "mpc_true"))
    assert d_mpc > d_true + 100  # a wrong model costs comfort (issue: 229 °F·h against 34 for hindsight)
    assert d_mpc - d_adapt >= 0.75 * (d_mpc - d_true), (d_mpc, d_adapt, d_true)
    assert "forecast persistence; cost / discomfort: mpc $" in printed and "mpc_adapt $" in printed
    wb = openpyxl.load_workbook(out)
    assert wb.sheetnames == ["Scorecard", "Summary", "Hours", "Adaptation"]
    ad = list(wb["Adaptation"].iter_rows(values_only=True))
    header = next(i for i, r in enumerate(ad) if r[0] == "when")
    checks = [dict(zip(ad[header], r)) for r in ad[header + 1:]]
    assert len(checks) == 14 * 24 - 48 + 1  # every hour from the 48th on, accepted or not, with the reason
    # QA2 D14: "when" is a date-time cell (the hour the check was made), not text
    assert checks[0]["when"] == dt.datetime(2023, 8, 2, 23, 0) and isinstance(checks[-1]["when"], dt.datetime)
    accepted = [c for c in checks if c["accepted"]]
    assert accepted and all(c["rmse_candidate_f"] < c["rmse_current_f"] for c in accepted)
    assert accepted[-1]["gamma_f_per_kw"] == pytest.approx(-1.1, abs=0.02)
    assert all(c["hours"] >= 48 for c in checks)
    summary = {r[0]: r[1] for r in wb["Summary"].iter_rows(values_only=True) if r and r[0]}
    assert summary["Outdoor forecast of the controller"] == "persistence"
    assert summary["Discomfort, MPC adapting its model"] == pytest.approx(d_adapt)
    # QA2 D12: the Summary records what the controller knew, so the card can be reproduced
    assert (summary["forecast"], summary["adapt"], summary["adapt_forgetting"], summary["adapt_min_hours"],
            summary["measurement_noise_f"], summary["noise_seed"]) == ("persistence", True, 0.99, 48, 0, 0)
    # QA2 D11: the headline puts each strategy's discomfort beside its cost
    d_da, d_hind = (float(total[f"{s}_discomfort_f_h"]) for s in ("da_plan", "hindsight"))
    assert f"day-ahead plan ${float(total['da_plan_cost_usd']):,.2f} / {d_da:.2f} °F·h" in printed
    assert f"hindsight ${float(total['hindsight_cost_usd']):,.2f} / {d_hind:.2f} °F·h" in printed
    hours = list(wb["Hours"].iter_rows(values_only=True))
    assert "mpc_adapt_power_kw" in hours[0] and "mpc_true_temp_f" in hours[0]


def test_guard_rails_min_data_bounds_and_better_only():
    true = ThermalModel(0.8, -1.1)
    rng = np.random.default_rng(0)
    data = []
    temp = 74.0
    for k in range(80):
        t_out, p = 85 + 8 * np.sin(2 * np.pi * k / 24), rng.uniform(0, 15)
        nxt = float(true.predict(temp, t_out, p))
        data.append((temp, t_out, p, nxt))
        temp = nxt if 68 < nxt < 80 else 74.0
    # 1. nothing before the minimum of data; then a better model is accepted
    ad = OnlineAdapter(ThermalModel(0.8, -1.5), min_hours=24, window_h=24)
    updates = [ad.observe(*row) for row in data]
    assert all(u is None for u in updates[:23]) and updates[23] is not None
    assert updates[23].accepted and ad.model.gamma_f_per_kw == pytest.approx(-1.1, abs=1e-3)
    # 2. the model already right: a candidate no better is not taken
    ad = OnlineAdapter(true, min_hours=24, window_h=24)
    checks = [u for u in (ad.observe(*row) for row in data) if u is not None]
    assert checks and not any(u.accepted for u in checks) and ad.model == true
    assert checks[0].reason.startswith("not better on the last 24 h")
    # 3. data of a heater (γ > 0) gives candidates outside the bounds: rejected, the model kept
    heater = ThermalModel(0.8, 1.0)
    ad = OnlineAdapter(ThermalModel(0.8, -1.5), min_hours=24, window_h=24)
    for temp, t_out, p, _ in data:
        u = ad.observe(temp, t_out, p, float(heater.predict(temp, t_out, p)))
    assert u is not None and not u.accepted and u.reason.startswith("out of bounds: γ")
    assert ad.model == ThermalModel(0.8, -1.5)
    # the state survives a process (run --once from a timer)
    again = OnlineAdapter(ThermalModel(0.8, -1.5), min_hours=24, window_h=24).restore(ad.state())
    assert np.array_equal(again.theta, ad.theta) and again.n == ad.n and list(again.recent) == list(ad.recent)


def _season(days=7):
    settings = Settings().with_values(price_unit="$/MWh")
    return settings, load_season([ERCOT], TEXAS, "HB_HOUSTON", "2023-08-01", days, settings)


@pytest.fixture(scope="module")
def forecast_runs():
    """run_mpc of a week with each forecast, on the observed weather and on the same weather with
    the hours from 100 (04:00 of day 5) 30 °F warmer: {(kind, changed): MpcResult}."""
    settings, season = _season()
    h = season.hourly
    changed = dataclasses.replace(h, t_out_f=np.where(np.arange(h.n_hours) >= 100, h.t_out_f + 30.0, h.t_out_f))
    return {(kind, warmer): run_mpc(settings, changed if warmer else h, MpcOptions(forecast=kind))
            for kind in ("persistence", "perfect") for warmer in (False, True)}


def test_persistence_never_looks_ahead_and_perfect_does(forecast_runs):
    for kind in ("persistence", "perfect"):
        a, b = forecast_runs[(kind, False)], forecast_runs[(kind, True)]
        same = np.array_equal(a.power_kw[:100], b.power_kw[:100])
        # Persistence: hour t's decision uses observations up to t only; a perfect forecast sees hour 100 coming.
        assert same == (kind == "persistence"), kind
        assert a.forecast_name == kind
    assert list(persistence_index(30, 26)) == [30] + list(range(7, 31)) + [7]
    assert list(persistence_index(2, 4)) == [2, 2, 2, 2]  # no day before: the current hour is held


def test_forecast_file_is_used_by_issue_time_and_falls_back_to_persistence(tmp_path, capsys):
    settings, season = _season(3)
    truth = {t: v for t, v in zip(season.hours_utc, season.hourly.t_out_f)}
    path = tmp_path / "issued.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["issued", "timestamp", "temp_f", "station"])
        # Issued every 6 h from the start of the second day, 30 h ahead, 3 °F too warm.
        for issue in season.hours_utc[24::6]:
            for k in range(1, 31):
                target = issue + dt.timedelta(hours=k)
                if target in truth:
                    w.writerow([issue.isoformat(), target.isoformat(), f"{truth[target] + 3.0:.1f}", "KIAH"])
    issued = read_issued_forecasts(path)
    assert len(issued.issues) == len(season.hours_utc[24::6])
    forecast = issued.bind(season.hours_utc)
    result = run_mpc(settings, season.hourly, MpcOptions(forecast=forecast))
    # Day 1 has no issued forecast yet: persistence there (23 window hours per hour), then the file.
    assert forecast.fallback_hours >= 24 * 23 and forecast.issued_used
    window = forecast.window(30, np.zeros(24), season.hourly.t_out_f)
    assert window[1] == pytest.approx(truth[season.hours_utc[31]] + 3.0, abs=0.051)  # issued at hour 30
    assert window[0] == season.hourly.t_out_f[30]  # the current hour is observed
    assert any("no issued forecast and took persistence" in n for n in result.notes)
    # Through the CLI, with a broken row: exit 2 naming the file and line.
    code = main(["backtest", "--prices", str(ERCOT), "--weather", str(TEXAS), "--location", "HB_HOUSTON",
                 "--start", "2023-08-01", "--days", "3", "--forecast", str(path), "-o", str(tmp_path / "c.xlsx"),
                 "--no-progress"])
    assert code == 0
    assert "forecast file" not in capsys.readouterr().err
    summary = {r[0]: r[1] for r in openpyxl.load_workbook(tmp_path / "c.xlsx")["Summary"].iter_rows(values_only=True)
               if r and r[0]}
    assert summary["Outdoor forecast of the controller"] == "file"
    # QA2 D12: which file, in the settings and in the files row
    assert summary["forecast"] == str(path) and f"forecast {path}" in summary["files"]
    lines = path.read_text().splitlines()
    lines[5] = lines[5].replace("+00:00,", ",", 1)  # an issue time without its UTC offset
    path.write_text("\n".join(lines) + "\n")
    code = main(["backtest", "--prices", str(ERCOT), "--weather", str(TEXAS), "--location", "HB_HOUSTON",
                 "--start", "2023-08-01", "--days", "3", "--forecast", str(path), "-o", str(tmp_path / "d.xlsx"),
                 "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and f"{path}:6" in err and "has no UTC offset" in err
    assert not (tmp_path / "d.xlsx").exists()
    code = main(["backtest", "--prices", str(ERCOT), "--weather", str(TEXAS), "--location", "HB_HOUSTON",
                 "--start", "2023-08-01", "--days", "3", "--forecast", "tomorrow", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and "--forecast 'tomorrow'" in err and err.count("--forecast") == 1, err  # QA2 D14


def test_measurement_noise_is_seeded_and_only_the_controller_sees_it():
    settings, season = _season(3)
    plain = run_mpc(settings, season.hourly, MpcOptions(forecast="persistence"))
    a = run_mpc(settings, season.hourly, MpcOptions(forecast="persistence", measurement_noise_f=0.5, noise_seed=7))
    b = run_mpc(settings, season.hourly, MpcOptions(forecast="persistence", measurement_noise_f=0.5, noise_seed=7))
    c = run_mpc(settings, season.hourly, MpcOptions(forecast="persistence", measurement_noise_f=0.5, noise_seed=8))
    assert np.array_equal(a.power_kw, b.power_kw) and not np.array_equal(a.power_kw, c.power_kw)
    assert not np.array_equal(a.power_kw, plain.power_kw)
    # The room itself follows the true plant from the applied power (no noise in the plant).
    from alm_sheet.thermal import simulate_temperature_f

    assert np.allclose(a.temp_f, simulate_temperature_f(settings.t_initial_f, season.hourly.t_out_f, a.power_kw,
                                                        settings.epsilon, settings.gamma_f_per_kw))


def test_mpc_sheet_gets_the_adaptation_sheet(tmp_path, capsys):
    book = SAMPLES / "ercot_houston_2023-08-10_week_da_rt.xlsx"
    out = tmp_path / "week.xlsx"
    code = main(["mpc", str(book), "-o", str(out), "--plant-gamma", "-1.1", "--adapt", "--adapt-min-hours", "24"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "mpc_adapt $" in printed and "mpc_true $" in printed
    wb = openpyxl.load_workbook(out)
    rows = list(wb["MPC adaptation"].iter_rows(values_only=True))
    assert rows[1] == ("strategy", "cost at RT ($)", "discomfort (°F·h)") + (None,) * (len(rows[1]) - 3)
    assert [r[0] for r in rows[2:5]] == ["MPC (hourly)", "MPC adapting its model", "MPC knowing the true plant"]
    # Run again without --adapt and without a plant: no stale adaptation sheet is left behind.
    code = main(["mpc", str(out)])
    assert code == 0 and "MPC adaptation" not in openpyxl.load_workbook(out).sheetnames


def test_run_backtest_library_default_is_the_old_perfect_forecast():
    settings, season = _season(2)
    _, result, rows = run_backtest([ERCOT], TEXAS, "HB_HOUSTON", "2023-08-01", 2, settings, MpcOptions(),
                                   progress=False)
    assert result.forecast_name == "perfect" and "mpc_adapt_cost_usd" not in rows[-1]


def test_mpc_forecast_file_on_a_workbook_ignores_issues_older_than_three_days(tmp_path, capsys):
    path = tmp_path / "fc.csv"
    path.write_text("issued,timestamp,temp_f\n2023-08-10T00:00:00-05:00,2023-08-10T05:00:00-05:00,90\n")
    week = SAMPLES / "ercot_houston_2023-08-10_week_da_rt.xlsx"
    hot = SAMPLES / "ercot_houston_2023-08-15_hot.xlsx"  # 2023-08-15: the issue is 5 days old
    for book, fallback in ((week, 168 * 23 - 5), (hot, 24 * 23)):
        code = main(["mpc", str(book), "-o", str(tmp_path / "out.xlsx"), "--forecast", str(path)])
        assert code == 0
        # Windows starting 00:00..04:00 of the issue day see the 05:00 forecast (5 window hours).
        assert f"note: outdoor forecast file: {fallback} window hour(s) of the MPC had no issued forecast" in \
            capsys.readouterr().out
    # QA2 D13: the count is the MPC's windows, not 3× that with the adapting and true-plant loops
    code = main(["mpc", str(hot), "-o", str(tmp_path / "out.xlsx"), "--forecast", str(path), "--adapt",
                 "--plant-gamma", "-1.1"])
    assert code == 0
    assert f"note: outdoor forecast file: {24 * 23} window hour(s) of the MPC had" in capsys.readouterr().out


def test_the_day_ahead_plan_uses_the_controllers_forecast_not_the_observed_weather(forecast_runs):
    """QA2 D7: the open-loop plan made at midnight knew the whole day's observed weather, an
    information advantage over the MPC it is compared with."""
    # Hours from 100 (04:00 of day 5) 30 °F warmer: a midnight plan of day 5 can only know that
    # with a perfect forecast; with persistence it plans day 5 on day 4's temperatures.
    for kind in ("persistence", "perfect"):
        a, b = forecast_runs[(kind, False)], forecast_runs[(kind, True)]
        same = np.array_equal(a.power_da_plan_kw[:120], b.power_da_plan_kw[:120])
        assert same == (kind == "persistence"), kind
    persist, perfect = forecast_runs[("persistence", False)], forecast_runs[("perfect", False)]
    assert not np.array_equal(persist.power_da_plan_kw, perfect.power_da_plan_kw)


def test_a_clipped_beta_refits_the_rest_and_names_the_estimate():
    """QA2 D14: β clipped to 1 kept g as fitted with β > 1, shifting β·Tout + g by (β − 1)·Tout;
    the reason printed 'β 1.0000 clipped to 1' for an estimate just above 1."""
    over = ThermalModel(0.8, -1.1, 1.2, -15.0)  # a room whose best fit has β above its bound
    rng = np.random.default_rng(1)
    data, temp = [], 74.0
    for k in range(80):
        t_out, p = 88 + 6 * np.sin(2 * np.pi * k / 24), rng.uniform(0, 15)
        nxt = float(over.predict(temp, t_out, p))
        data.append((temp, t_out, p, nxt))
        temp = nxt if 68 < nxt < 80 else 74.0
    ad = OnlineAdapter(ThermalModel(0.8, -1.5), min_hours=24, window_h=24)
    checks = [u for u in (ad.observe(*row) for row in data) if u is not None]
    import re

    u = checks[0]
    assert u.accepted and re.search(r"β 1\.1\d{3,} clipped to 1, ε, γ and g re-fitted with it", u.reason), u.reason
    assert u.candidate.outdoor_coupling == 1.0
    raw = ThermalModel.from_regression(ad.theta)
    naive = ThermalModel(raw.epsilon, raw.gamma_f_per_kw, 1.0, raw.heat_gain_f)  # clipping β alone
    assert ad.rmse_f(ad.model) < 0.2 * ad.rmse_f(naive)


def test_a_forecast_row_not_ahead_of_its_issue_is_named_in_a_note(tmp_path, capsys):
    """QA2 D13: a forecast issued after its target hour was silently unused."""
    path = tmp_path / "fc.csv"
    path.write_text("issued,timestamp,temp_f\n2023-08-15T06:00:00-05:00,2023-08-15T09:00:00-05:00,90\n"
                    "2023-08-15T08:00:00-05:00,2023-08-15T07:00:00-05:00,88\n")
    hot = SAMPLES / "ercot_houston_2023-08-15_hot.xlsx"
    assert main(["mpc", str(hot), "-o", str(tmp_path / "out.xlsx"), "--forecast", str(path)]) == 0
    assert f"1 row(s) (the first at {path}:3) forecast an hour that does not start after" in capsys.readouterr().out
