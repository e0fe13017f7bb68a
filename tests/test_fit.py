"""`alm-sheet fit`: the room model identified from logs (tidy CSV, ecobee export, run log)."""

import datetime as dt
import math
from pathlib import Path

import numpy as np
import openpyxl
import pytest

from fit_sim import RATED_KW, TRUE, simulate, write_ecobee, write_tidy

FIXTURES = Path(__file__).resolve().parent / "fixtures" / "thermostat"
ECOBEE_FIXTURE = FIXTURES / "ecobee3_excerpt_2016-07-10_0000-0355.csv"
MODEL_ROWS = {"epsilon": "fit_epsilon", "outdoor_coupling": "fit_outdoor_coupling",
              "gamma_f_per_kw": "fit_gamma_f_per_kw", "heat_gain_f": "fit_heat_gain_f"}


@pytest.fixture(scope="module")
def home():
    return simulate()


def _named(wb, name):
    ref = wb.defined_names[name].attr_text
    sheet, cell = ref.split("!")
    return wb[sheet], cell.replace("$", "")


def _value(wb, name):
    ws, cell = _named(wb, name)
    return ws[cell].value


def _interval(wb, name):
    ws, cell = _named(wb, name)
    row = ws[cell].row
    return ws.cell(row=row, column=3).value, ws.cell(row=row, column=4).value


def test_fit_recovers_the_true_model_from_a_logger_csv(tmp_path, run_cli, home):
    log = write_tidy(tmp_path / "home.csv", *home[:4])
    code, out, err = run_cli("fit", log, "-o", tmp_path / "model.xlsx")
    assert code == 0, err
    assert "95 % interval" in out and "quality: good" in out
    wb = openpyxl.load_workbook(tmp_path / "model.xlsx")
    for param, name in MODEL_ROWS.items():
        lo, hi = _interval(wb, name)
        assert lo <= TRUE[param] <= hi, (param, lo, _value(wb, name), hi)
        assert _value(wb, param) == pytest.approx(_value(wb, name))  # the Inputs got the fitted value
    # held-out tail: the model beats "the temperature stays where it is" by far, 24 h ahead
    assert _value(wb, "fit_rmse_24h_f") < 0.3 * _value(wb, "fit_rmse_24h_persistence_f")
    assert _value(wb, "fit_rmse_1h_f") < 0.2
    assert _value(wb, "fit_quality") == "good"
    assert 400 < _value(wb, "fit_hours") < 28 * 24
    assert len(wb["Model"]._charts) == 1
    # QA2 D15: persistence is charted too, one date label a day, printed one page wide
    chart = wb["Model"]._charts[0]
    assert len(chart.series) == 4 and chart.x_axis.tickLblSkip == 24
    assert wb["Model"].sheet_properties.pageSetUpPr.fitToPage and wb["Model"].page_setup.fitToWidth == 1


def test_ecobee_layout_gives_the_same_model_as_the_csv(tmp_path, run_cli, home):
    times, measured, t_out, power, runtime = home
    empty = list(range(3000, 3010)) + list(range(5000, 5003))  # the thermostat reported nothing
    eco = write_ecobee(tmp_path / "report.csv", times, measured, t_out, runtime, empty_rows=empty)
    m2 = measured.copy()
    m2[empty] = np.nan
    p2 = runtime.copy()
    p2[empty] = np.nan
    tidy = tmp_path / "runtime.csv"
    lines = ["timestamp,t_in_f,t_out_f,cool_runtime_s"]
    for t, m, o, r in zip(times, m2, t_out, p2):
        lines.append(f"{t.isoformat()},{'' if math.isnan(m) else m},{o},{'' if math.isnan(r) else f'{r:g}'}")
    tidy.write_text("\n".join(lines) + "\n")
    code, out_e, err = run_cli("fit", eco, "--rated-kw", RATED_KW, "--tz", "America/Chicago", "-o",
                               tmp_path / "eco.xlsx")
    assert code == 0, err
    code, out_t, err = run_cli("fit", tidy, "--rated-kw", RATED_KW, "-o", tmp_path / "tidy.xlsx")
    assert code == 0, err
    assert out_e.splitlines()[:-1] == out_t.splitlines()[:-1]  # same numbers: local time read right
    wb = openpyxl.load_workbook(tmp_path / "eco.xlsx")
    for param, name in MODEL_ROWS.items():
        lo, hi = _interval(wb, name)
        assert lo <= TRUE[param] <= hi, (param, lo, hi)
    # --into: the workbook's timezone (the template's America/Chicago) reads the local times
    book = tmp_path / "book.xlsx"
    run_cli("new", book)
    code, out_b, err = run_cli("fit", eco, "--rated-kw", RATED_KW, "--into", book)
    assert code == 0 and "read in America/Chicago, the workbook's timezone" in err
    assert out_b.splitlines()[:-1] == out_e.splitlines()[:-1]
    # without the zone, an ecobee export is refused at its header line
    code, _, err = run_cli("fit", eco, "--rated-kw", RATED_KW)
    assert code == 2 and "report.csv: line 6" in err and "--tz" in err


def test_ecobee_fixture_header_rows_and_empty_readings():
    from alm_sheet.identification.fit import read_log

    r = read_log(ECOBEE_FIXTURE, tz="America/Chicago", rated_kw=3.0)
    assert r.n_rows == 48 and r.step_s == 300
    first = dt.datetime.fromtimestamp(r.time_s[0], dt.timezone.utc)
    assert first == dt.datetime(2016, 7, 10, 5, 0, tzinfo=dt.timezone.utc)  # 0:00 CDT
    assert list(r.line[:2]) == [7, 8]
    at_125 = int(np.flatnonzero(r.line == 24)[0])  # 1:25, a row with only the outdoor values
    assert math.isnan(r.temp_f[at_125]) and math.isnan(r.power_kw[at_125]) and r.t_out_f[at_125] == 61.6
    assert r.temp_f[0] == 76.9 and r.t_out_f[0] == 63.7 and r.power_kw[0] == 0.0


def test_ecobee_fixture_is_too_short_to_fit(run_cli):
    code, _, err = run_cli("fit", ECOBEE_FIXTURE, "--rated-kw", 3, "--tz", "America/Chicago")
    assert code == 2 and "too short" in err and ECOBEE_FIXTURE.name in err


def _csv(tmp_path, text, name="bad.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


GOOD_ROWS = "".join(f"2023-07-01T{h:02d}:00:00-05:00,75.0,90,1.0\n" for h in range(3))


@pytest.mark.parametrize("text, where, words", [
    ("timestamp,t_in_f,ac_power_kw\n2023-07-01T00:00:00-05:00,75,1\n", "line 1", "t_out_f"),
    ("timestamp,t_in_f,t_out_f\n2023-07-01T00:00:00-05:00,75,90\n", "line 1", "ac_power_kw"),
    ("timestamp,t_in_f,t_out_f,ac_power_kw\n" + GOOD_ROWS + "2023-07-01 3 pm,75,90,1\n", "line 5", "ISO 8601"),
    ("timestamp,t_in_f,t_out_f,ac_power_kw\n" + GOOD_ROWS + "2023-07-01T03:00:00,75,90,1\n", "line 5", "UTC offset"),
    ("timestamp,t_in_f,t_out_f,ac_power_kw\n" + GOOD_ROWS + "2023-07-01T03:00:00-05:00,warm,90,1\n", "line 5",
     "not a number"),
    ("timestamp,t_in_f,t_out_f,ac_power_kw\n" + GOOD_ROWS + "2023-07-01T01:00:00-05:00,75,90,1\n", "line 5",
     "earlier than"),
    ("timestamp,t_in_f,t_out_f,cool_runtime_s\n" + GOOD_ROWS, "line 1", "--rated-kw"),
    ("timestamp,t_in_f,t_out_f,ac_power_kw\n" + "".join(
        f"2023-07-0{1 + d}T00:00:00-05:00,75,90,1\n" for d in range(3)), "line 3", "1 to 60 min"),
    ("timestamp,t_in_f,t_out_f,ac_power_kw\n" + GOOD_ROWS, "bad.csv", "too short"),
    ("Time,Inside\n1,2\n", "line 1", "not a log fit can read"),
    ("timestamp,t_in_f,t_out_f,ac_power_kw\n" + GOOD_ROWS.replace("75.0,90", "23.9,32"), "line 2", "look like °C"),
])
def test_bad_logs_are_exit_2_with_file_and_line(tmp_path, run_cli, text, where, words):
    log = _csv(tmp_path, text)
    book = tmp_path / "book.xlsx"
    run_cli("new", book)
    before = book.read_bytes()
    code, out, err = run_cli("fit", log, "--into", book)
    assert code == 2, (code, out, err)
    assert where in err and words in err, err
    assert len(err.strip().splitlines()) == 1
    assert book.read_bytes() == before  # nothing written


def test_implausible_rows_are_reported_with_their_line_and_left_out(tmp_path, run_cli, home):
    times, measured, t_out, power, _ = home
    m = measured.copy()
    m[98] = 250.0  # line 100 of the file (header is line 1)
    log = write_tidy(tmp_path / "spike.csv", times, m, t_out, power)
    code, out, err = run_cli("fit", log)
    assert code == 0, err
    assert "spike.csv: line 100: room temperature 250 °F is implausible" in err
    assert "quality: good" in out


def test_a_thermostat_holding_the_room_constant_gives_a_weak_model_warning(tmp_path, run_cli):
    times, measured, t_out, power, _ = simulate(days=14, seed=5, hold=True, sensor_noise_f=0.0,
                                                process_noise_f=0.01)
    log = write_tidy(tmp_path / "flat.csv", times, measured, t_out, power)
    code, out, err = run_cli("fit", log, "-o", tmp_path / "flat.xlsx")
    assert code == 0, err
    assert "warning: the thermostat held the room nearly constant" in err
    assert "quality: weak" in out
    wb = openpyxl.load_workbook(tmp_path / "flat.xlsx")
    assert _value(wb, "fit_quality") == "weak"


def test_too_few_days_warns_and_short_default_holdout(tmp_path, run_cli):
    times, measured, t_out, power, _ = simulate(days=3, seed=2)
    log = write_tidy(tmp_path / "short.csv", times, measured, t_out, power)
    code, out, err = run_cli("fit", log)
    assert code == 0, err
    assert "usable hours to fit: a week or more" in err and "quality: weak" in out
    assert "held-out last 1" in out  # a quarter of 3 days: 18 h
    code, _, err = run_cli("fit", log, "--holdout-days", 3)
    assert code == 2 and "lower --holdout-days" in err


def test_fit_into_then_optimize_uses_the_fitted_model(tmp_path, run_cli, home):
    from alm_sheet.thermal import thermostat_schedule
    from alm_sheet.workbook import read_workbook

    book = tmp_path / "book.xlsx"
    run_cli("new", book)
    log = write_tidy(tmp_path / "home.csv", *home[:4])
    copy = tmp_path / "copy.xlsx"
    before = book.read_bytes()
    code, _, err = run_cli("fit", log, "--into", book, "-o", copy)
    assert code == 0, err
    assert book.read_bytes() == before  # -o leaves the input byte-identical
    code, _, err = run_cli("fit", log, "--into", book)
    assert code == 0, err
    code, out, err = run_cli("optimize", book)
    assert code == 0, err
    settings, hourly, _ = read_workbook(book)
    wb = openpyxl.load_workbook(book)
    assert settings.epsilon == pytest.approx(_value(wb, "fit_epsilon"))
    assert settings.gamma_f_per_kw == pytest.approx(_value(wb, "fit_gamma_f_per_kw"))
    assert _value(wb, "outdoor_coupling") == pytest.approx(_value(wb, "fit_outdoor_coupling"))
    assert _value(wb, "heat_gain_f") == pytest.approx(_value(wb, "fit_heat_gain_f"))
    # β and g are the Inputs rows right under the other settings (label, value, unit, help, name)
    for name, label in (("outdoor_coupling", "Outdoor coupling β"), ("heat_gain_f", "Heat gain g")):
        ws, cell = _named(wb, name)
        assert ws.title == "Inputs" and ws[f"A{ws[cell].row}"].value == label
        assert ws[f"E{ws[cell].row}"].value == name
    # the baseline in Results is the thermostat of the model the workbook now holds
    power, _ = thermostat_schedule(settings.t_initial_f, hourly.t_out_f, settings.t_set_f, settings.epsilon,
                                   settings.gamma_f_per_kw, settings.p_min_kw, settings.p_max_kw,
                                   outdoor_coupling=getattr(settings, "outdoor_coupling", 1.0),
                                   heat_gain_f=getattr(settings, "heat_gain_f", 0.0))
    ws, cell = _named(wb, "power_inelastic_kw")
    col = "".join(c for c in cell.split(":")[0] if c.isalpha())
    first = int("".join(c for c in cell.split(":")[0] if c.isdigit()))
    results = [ws[f"{col}{first + k}"].value for k in range(len(power))]
    assert results == pytest.approx(list(power), abs=1e-6)
    # re-fitting replaces the Model sheet rather than adding another
    code, _, err = run_cli("fit", log, "--into", book)
    assert code == 0 and openpyxl.load_workbook(book).sheetnames.count("Model") == 1


def test_fit_output_refuses_overwriting_a_log(tmp_path, run_cli, home):
    log = write_tidy(tmp_path / "home.csv", *home[:4])
    before = log.read_bytes()
    code, _, err = run_cli("fit", log, "-o", log)
    assert code == 2 and log.read_bytes() == before


def test_run_log_with_measured_temperatures(tmp_path, run_cli):
    """The run log of `alm-sheet run` (current schema) with the measured-temperature columns the
    state feedback adds."""
    from alm_sheet.runlog import RunLog, hour_key
    from alm_sheet.thermal import next_temperature_f

    rng = np.random.default_rng(7)
    path = tmp_path / "run.sqlite"
    start = dt.datetime(2023, 7, 1, 5, tzinfo=dt.timezone.utc)
    n = 24 * 21
    temp = 76.0
    with RunLog.open(path) as log:
        log.conn.execute("PRAGMA synchronous=OFF")  # a test log: no fsync per hour
        for k in range(n):
            hour = start + dt.timedelta(hours=k)
            t_out = 82 + 10 * math.sin(2 * math.pi * ((k - 4) % 24 - 9) / 24) + rng.normal(0, 1)
            level = int(rng.integers(0, 21)) if k % 24 in range(8, 20) else int(rng.integers(0, 6))
            power = level / 20 * 5.0
            basis = "thermostat (board in its fail-safe)" if k % 50 == 49 else "level sent"
            log.append({"hour_utc": hour_key(hour), "hour_local": hour.isoformat(), "kind": "step",
                        "t_out_f": t_out, "temp_start_f": temp, "power_est_kw": power, "power_basis": basis,
                        "level_sent": level})
            with log.transaction() as c:
                if k == 0:  # the state-feedback columns, unless this runlog version already has them
                    have = {r[1] for r in c.execute("PRAGMA table_info(steps)")}
                    for col, kind in (("room_temp_measured_f", "REAL"), ("room_temp_predicted_f", "REAL"),
                                      ("room_temp_source", "TEXT")):
                        if col not in have:
                            c.execute(f"ALTER TABLE steps ADD COLUMN {col} {kind}")
                measured = None if k % 40 == 39 else round(temp + rng.normal(0, 0.02), 2)
                c.execute("UPDATE steps SET room_temp_measured_f = ?, room_temp_source = ? WHERE hour_utc = ?",
                          (measured, "board sensor" if measured is not None else "predicted", hour_key(hour)))
            temp = next_temperature_f(temp, t_out, power, TRUE["epsilon"], TRUE["gamma_f_per_kw"],
                                      TRUE["outdoor_coupling"], TRUE["heat_gain_f"]) + rng.normal(0, 0.05)
    code, out, err = run_cli("fit", path, "-o", tmp_path / "model.xlsx")
    assert code == 0, err
    assert "hours with only the thermostat model's power estimate left out" in err
    wb = openpyxl.load_workbook(tmp_path / "model.xlsx")
    for param, name in MODEL_ROWS.items():
        lo, hi = _interval(wb, name)
        assert lo <= TRUE[param] <= hi, (param, lo, hi)
    # a run log without measured temperatures says so
    old = tmp_path / "old.sqlite"
    with RunLog.open(old) as log:
        log.append({"hour_utc": hour_key(start), "hour_local": start.isoformat(), "kind": "step"})
    code, _, err = run_cli("fit", old)
    assert code == 2 and "measured room temperature" in err  # no such column, or (a newer runlog) all empty


def test_constrained_solver_matches_a_general_qp_solver():
    """The exact active-set solve against scipy's SLSQP on data that push β above 1 and γ above 0."""
    from scipy.optimize import minimize

    from alm_sheet.identification.lsq import fit_from_design, physical

    rng = np.random.default_rng(1)
    for case in range(6):
        n = 200
        x = np.column_stack([rng.normal(75, 2, n), rng.normal(85, 6, n), rng.uniform(0, 4, n), np.ones(n)])
        theta_true = [(0.7, 0.5, 0.2, 3.0), (0.9, 0.02, -0.5, 7.0), (0.5, 0.1, -1.0, 30.0)][case % 3]
        y = x @ np.array(theta_true) + rng.normal(0, 0.3, n)
        fit = fit_from_design(x, y)
        cons = [{"type": "ineq", "fun": lambda t: t[0] - 1e-3}, {"type": "ineq", "fun": lambda t: 1 - 1e-3 - t[0]},
                {"type": "ineq", "fun": lambda t: -t[2]}, {"type": "ineq", "fun": lambda t: t[1]},
                {"type": "ineq", "fun": lambda t: 1 - t[0] - t[1]}]
        ref = minimize(lambda t: np.sum((y - x @ t) ** 2), np.array([0.5, 0.1, -0.1, 30.0]), constraints=cons,
                       method="SLSQP", options={"ftol": 1e-12, "maxiter": 1000})
        sse = lambda t: float(np.sum((y - x @ t) ** 2))  # noqa: E731
        assert sse(fit.theta) <= sse(ref.x) + 1e-6 * sse(ref.x)
        p = physical(fit.theta)
        assert 0 < p["epsilon"] < 1 and p["gamma_f_per_kw"] <= 0 and -1e-12 <= p["outdoor_coupling"] <= 1 + 1e-12
        if theta_true[0] + theta_true[1] > 1:
            assert "outdoor_coupling" in fit.at_bound
        if theta_true[2] > 0:
            assert "gamma_f_per_kw" in fit.at_bound


def test_ecobee_local_time_across_the_fall_back_hour(tmp_path):
    """The repeated 1:00-1:55 of a DST fall-back day is read as the second, later hour."""
    from alm_sheet.identification.fit import read_log
    from fit_sim import ECOBEE_HEADER

    width = ECOBEE_HEADER.count(",")
    clock = [f"{h}:{m:02d}:00" for h in (0, 1) for m in range(0, 60, 5)]
    clock += [f"{h}:{m:02d}:00" for h in (1, 2) for m in range(0, 60, 5)]
    rows = [f"11/5/2023,{c},cool,compressorCoolOff,,Home,76,64,75,50,60,5,0,0,0,,74,50,0,75,0" for c in clock]
    path = tmp_path / "dst.csv"
    path.write_text("\n".join(["#,Thermostat,name,x" + "," * (width - 3), "," * width, ECOBEE_HEADER] + rows) + "\n")
    r = read_log(path, tz="America/Chicago", rated_kw=3.0)
    assert r.n_rows == 48 and np.all(np.diff(r.time_s) == 300)
    first = dt.datetime.fromtimestamp(r.time_s[0], dt.timezone.utc)
    assert first == dt.datetime(2023, 11, 5, 5, 0, tzinfo=dt.timezone.utc)  # 0:00 CDT
    # the second 1:00 is CST: 07:00 UTC, an hour after the first 1:00 (06:00 UTC)
    assert dt.datetime.fromtimestamp(r.time_s[24], dt.timezone.utc).hour == 7


def test_fit_into_an_xlsm_keeps_its_macros(tmp_path, run_cli, home):
    from oletools.olevba import VBA_Parser

    book = tmp_path / "book.xlsm"
    code, _, err = run_cli("new", book)
    assert code == 0, err
    log = write_tidy(tmp_path / "home.csv", *home[:4])
    code, _, err = run_cli("fit", log, "--into", book)
    assert code == 0, err
    assert VBA_Parser(str(book)).detect_vba_macros()
    wb = openpyxl.load_workbook(book, keep_vba=True)
    assert "Model" in wb.sheetnames and wb.defined_names["fit_quality"] is not None


@pytest.mark.libreoffice
def test_libreoffice_reads_the_fitted_workbook_and_draws_the_model_chart(tmp_path, run_cli, home):
    import subprocess

    from lo_helpers import convert

    from alm_sheet.workbook import read_workbook

    book = tmp_path / "book.xlsx"
    run_cli("new", book)
    code, _, err = run_cli("fit", write_tidy(tmp_path / "home.csv", *home[:4]), "--into", book)
    assert code == 0, err
    resaved = convert(book, "xlsx", tmp_path / "lo")
    a, b = openpyxl.load_workbook(book), openpyxl.load_workbook(resaved)
    for name in ("fit_epsilon", "fit_gamma_f_per_kw", "fit_outdoor_coupling", "fit_heat_gain_f", "fit_rmse_1h_f",
                 "fit_rmse_24h_f", "fit_rmse_24h_persistence_f", "fit_hours", "fit_quality", "outdoor_coupling",
                 "heat_gain_f"):
        assert _value(b, name) == pytest.approx(_value(a, name)) if not isinstance(_value(a, name), str) \
            else _value(b, name) == _value(a, name)
    assert read_workbook(resaved)[0].epsilon == pytest.approx(_value(a, "fit_epsilon"))
    pdf = convert(book, "pdf", tmp_path / "pdf")
    text = " ".join(subprocess.run(["pdftotext", str(pdf), "-"], capture_output=True, text=True,
                                   check=True).stdout.split())
    assert "Measured vs predicted room temperature" in text and "Room model fitted from a log" in text


def test_fit_hourly_never_fits_across_a_segment_boundary():
    """The pure core (also used by online adaptation): two noise-free stretches of the exact
    hourly model joined with a jump; with the boundary given the fit is exact, without it the
    jump corrupts it."""
    from alm_sheet.identification.lsq import fit_hourly
    from alm_sheet.thermal import simulate_temperature_f

    rng = np.random.default_rng(4)
    pieces = []
    for start_f in (76.0, 90.0):
        n = 60
        t_out = 85 + 8 * np.sin(np.arange(n) / 3.0)
        power = rng.uniform(0, 4, n)
        temps = np.concatenate([[start_f], simulate_temperature_f(start_f, t_out[:-1], power[:-1], **TRUE)])
        pieces.append((temps, t_out, power))
    temp, t_out, power = (np.concatenate([p[i] for p in pieces]) for i in range(3))
    exact = fit_hourly(temp, t_out, power, segment_starts=[60])
    assert exact.n_hours == 118
    for name, value in TRUE.items():
        assert exact.params[name] == pytest.approx(value, abs=1e-7)
    assert exact.cov_theta.shape == (4, 4)
    mixed = fit_hourly(temp, t_out, power)
    assert mixed.n_hours == 119 and abs(mixed.gamma_f_per_kw - TRUE["gamma_f_per_kw"]) > 0.05
    # a NaN hour is a boundary too
    temp_gap = temp.copy()
    temp_gap[60] = np.nan
    assert fit_hourly(temp_gap, t_out, power).n_hours == 117


def test_several_logs_that_follow_each_other_fit_as_one_and_overlaps_are_refused(tmp_path, run_cli, home):
    times, measured, t_out, power, _ = home
    whole = write_tidy(tmp_path / "whole.csv", times, measured, t_out, power)
    half = len(times) // 2
    first = write_tidy(tmp_path / "jul-a.csv", times[:half], measured[:half], t_out[:half], power[:half])
    second = write_tidy(tmp_path / "jul-b.csv", times[half:], measured[half:], t_out[half:], power[half:])
    _, out_whole, _ = run_cli("fit", whole)
    code, out_parts, err = run_cli("fit", second, first)  # any order
    assert code == 0, err
    assert out_parts.splitlines()[1:] == out_whole.splitlines()[1:]
    late = write_tidy(tmp_path / "late.csv", times[half - 10:], measured[half - 10:], t_out[half - 10:],
                      power[half - 10:])
    code, _, err = run_cli("fit", first, late)
    assert code == 2 and "late.csv: line 2: overlaps" in err and "jul-a.csv" in err


def test_rows_become_hours_as_documented():
    """T(k) is the reading at the hour start (interpolated between neighbours when rows are not
    aligned), Tout and P are hour means needing 50 of 60 minutes, effect-weighted with ε."""
    from alm_sheet.identification.hourly import row_durations_s, to_hourly

    t0 = 1_688_187_600.0  # 2023-07-01 05:00 UTC, an hour start
    t = t0 + 300.0 * np.arange(36)  # three hours of five-minute rows
    temp = 70.0 + 0.01 * np.arange(36)
    temp[12] = 99.0  # the reading at the start of hour 1 is T(1) itself, not averaged with others
    power = np.zeros(36)
    power[0] = 3.0  # hour 0: on in its first five minutes
    power[23] = 3.0  # hour 1: on in its last five minutes
    t_out = np.full(36, 90.0)
    t_out[30:33] = np.nan  # hour 2: 45 of 60 minutes covered -> missing
    h = to_hourly(t, temp, t_out, power, row_durations_s(t, 300))
    assert list(h.hour_s[:3]) == [t0, t0 + 3600, t0 + 7200]
    assert h.temp_f[0] == 70.0 and h.temp_f[1] == 99.0 and h.temp_f[2] == pytest.approx(70.24)
    assert h.power_kw[0] == pytest.approx(0.25) and h.power_kw[1] == pytest.approx(0.25)  # plain means
    assert h.t_out_f[1] == 90.0 and math.isnan(h.t_out_f[2])
    w = to_hourly(t, temp, t_out, power, row_durations_s(t, 300), epsilon=0.8)
    # the same 15 kWh·min counts more at the end of the hour than at its start ...
    assert w.power_kw[1] > 0.25 > w.power_kw[0]
    assert w.power_kw[1] / w.power_kw[0] == pytest.approx(0.8 ** -(55 / 60), rel=1e-9)
    assert w.t_out_f[1] == pytest.approx(90.0)  # ... and a constant stays itself
    # 20-minute rows at :10, :30, :50: T at the hour start is interpolated between :50 and :10
    t20 = t0 + 600 + 1200.0 * np.arange(6)
    h20 = to_hourly(t20, 70.0 + np.arange(6.0), np.full(6, 90.0), np.ones(6), row_durations_s(t20, 1200))
    assert h20.temp_f[1] == pytest.approx(72.5)


def test_a_model_worse_than_persistence_on_the_held_out_week_is_poor(tmp_path, run_cli, home):
    """The house changed in the last week (windows open: a different room): the fit itself is
    clean, but 24 h ahead it predicts the tail worse than 'the temperature stays'."""
    changed = simulate(days=28, seed=3, params=dict(epsilon=0.6, outdoor_coupling=0.9, gamma_f_per_kw=-1.0,
                                                    heat_gain_f=5.0))
    cut = 21 * 288
    columns = [list(home[0][:cut]) + list(changed[0][cut:])]
    columns += [np.concatenate([a[:cut], b[cut:]]) for a, b in zip(home[1:4], changed[1:4])]
    log = write_tidy(tmp_path / "changed.csv", *columns)
    code, out, err = run_cli("fit", log, "-o", tmp_path / "changed.xlsx")
    assert code == 0, err
    # no identification warning (the template's 20 kW Pmax against the 3.5 kW log is warned about)
    assert [line for line in err.splitlines() if "warning" in line and "p_max_kw" not in line] == []
    assert "quality: poor" in out
    wb = openpyxl.load_workbook(tmp_path / "changed.xlsx")
    assert _value(wb, "fit_quality") == "poor"
    assert _value(wb, "fit_rmse_24h_f") > _value(wb, "fit_rmse_24h_persistence_f")


def test_a_noisy_room_sensor_is_estimated_and_compensated(tmp_path):
    """0.15 °F of sensor noise on T(k): plain least squares attenuates ε and γ well outside their
    intervals; the bias-compensated fit estimates the noise and keeps the true values inside."""
    from alm_sheet.identification.fit import fit_logs
    from alm_sheet.identification.lsq import fit_hourly

    times, measured, t_out, power, _ = simulate(seed=3, sensor_noise_f=0.15)
    report = fit_logs([write_tidy(tmp_path / "noisy.csv", times, measured, t_out, power)])
    m = report.model
    # 0.15 °F plus the 0.1 °F rounding (0.029 °F)
    assert m.sensor_noise_f == pytest.approx(math.hypot(0.15, 0.1 / math.sqrt(12)), rel=0.2)
    for name, value in TRUE.items():
        lo, hi = m.intervals[name]
        assert lo <= value <= hi, (name, lo, hi)
    h = report.hourly
    temp = h.temp_f.copy()
    temp[report.split:] = np.nan  # the training hours, as the pipeline fits them
    plain = fit_hourly(temp, h.t_out_f, h.power_kw, compensate=False)
    assert plain.sensor_noise_f == 0.0
    lo, hi = plain.intervals["gamma_f_per_kw"]
    assert hi < TRUE["gamma_f_per_kw"] or lo > TRUE["gamma_f_per_kw"]
    assert plain.gamma_f_per_kw > m.gamma_f_per_kw  # attenuated toward zero


def test_mangled_logs_are_fitted_or_refused_never_a_crash(tmp_path, run_cli):
    """Random damage (deleted, repeated, cut lines; cells replaced by junk) to a tidy CSV and an
    ecobee export: every run exits 0 or 2 with a one-line message. FIT_FUZZ_N runs more."""
    import os
    import random

    times, measured, t_out, power, runtime = simulate(days=3, seed=1)
    texts = [write_tidy(tmp_path / "t.csv", times, measured, t_out, power).read_text(),
             write_ecobee(tmp_path / "e.csv", times, measured, t_out, runtime).read_text()]
    junk = ["", "x", "nan", "inf", "1e400", "250", "-40", ",,,", '"', "2023-13-01T00:00:00-05:00", "7/32/2023",
            "25:00:00", "#,a", "Date,Time", "\ufeff"]
    rng = random.Random(11)
    for i in range(int(os.environ.get("FIT_FUZZ_N", "60"))):
        lines = texts[i % 2].split("\n")
        for _ in range(rng.randint(1, 4)):
            j = rng.randrange(len(lines))
            op = rng.random()
            if op < 0.3:
                del lines[j]
            elif op < 0.6:
                cells = lines[j].split(",")
                cells[rng.randrange(len(cells))] = rng.choice(junk)
                lines[j] = ",".join(cells)
            elif op < 0.8:
                lines.insert(j, lines[rng.randrange(len(lines))])
            else:
                lines[j] = lines[j][:rng.randrange(len(lines[j]) + 1)]
        log = tmp_path / f"mangled{i}.csv"
        log.write_text("\n".join(lines))
        code, _, err = run_cli("fit", log, "--rated-kw", RATED_KW, "--tz", "America/Chicago")
        assert code in (0, 2), (i, code, err)
        if code == 2:
            assert err.startswith("alm-sheet: error: ") and f"mangled{i}.csv" in err, err


def test_a_log_where_the_ac_never_ran_is_fitted_with_warnings_and_leaves_the_inputs(tmp_path, run_cli):
    times, measured, t_out, power, _ = simulate(days=10, seed=1)
    log = write_tidy(tmp_path / "off.csv", times, measured, t_out, np.zeros(len(times)))
    book = tmp_path / "book.xlsx"
    run_cli("new", book)
    code, out, err = run_cli("fit", log, "--into", book)
    assert code == 0, err
    assert "too few hours with the AC off (" in err and "and on (0)" in err
    assert "γ is not identified" in err and "Inputs were not changed" in err
    wb = openpyxl.load_workbook(book)
    assert _value(wb, "epsilon") == 0.8 and _value(wb, "gamma_f_per_kw") == -1.5  # the template's, kept
    assert _value(wb, "fit_quality") == "weak" and _value(wb, "fit_gamma_f_per_kw") == 0.0
    code, _, err = run_cli("optimize", book)
    assert code == 0, err


def test_rated_kw_becomes_the_workbooks_pmax_and_a_disagreeing_pmax_is_warned(tmp_path, run_cli, home):
    """QA2 D2: γ is per kW of the unit the log was measured on; the workbook's Pmax must be it."""
    from alm_sheet.workbook import read_workbook

    times, measured, t_out, power, runtime = home
    runtime_log = write_tidy(tmp_path / "rt.csv", times, measured, t_out, power, runtime, "cool_runtime_s")
    code, _, err = run_cli("fit", runtime_log, "--rated-kw", RATED_KW, "-o", tmp_path / "m.xlsx")
    assert code == 0, err
    assert "p_max_kw set to --rated-kw 3.5 kW (was 20 kW)" in err
    settings, _, _ = read_workbook(tmp_path / "m.xlsx")
    assert settings.p_max_kw == RATED_KW
    # ac_power_kw and no --rated-kw: the 20 kW template Pmax is far from the 3.5 kW unit of the log
    power_log = write_tidy(tmp_path / "p.csv", times, measured, t_out, power)
    code, _, err = run_cli("fit", power_log, "-o", tmp_path / "p.xlsx")
    assert code == 0, err
    assert "warning: the log's power never exceeds 3.50 kW" in err and "p_max_kw 20 kW (Inputs!B" in err
    assert read_workbook(tmp_path / "p.xlsx")[0].p_max_kw == 20.0
    # --rated-kw with a log in kW: it does not scale the log (said), and is still the unit's Pmax
    code, out, err = run_cli("fit", power_log, "--rated-kw", "7", "-o", tmp_path / "p7.xlsx")
    assert code == 0, err
    assert "p.csv gives ac_power_kw: --rated-kw 7 does not scale it" in err
    assert read_workbook(tmp_path / "p7.xlsx")[0].p_max_kw == 7.0


def test_per_hour_heat_gain_cells_are_warned_or_cleared(tmp_path, run_cli, home):
    """QA2 D3: filled Hourly heat_gain_hourly_f cells override the fitted constant g."""
    from alm_sheet.workbook import read_workbook

    book = tmp_path / "hg.xlsx"
    run_cli("new", book)
    wb = openpyxl.load_workbook(book)
    ws, ref = _named(wb, "heat_gain_hourly_f")
    col = "".join(c for c in ref.split(":")[0] if c.isalpha())
    for r in range(4, 4 + 48):
        ws[f"{col}{r}"] = 5.0
    wb.save(book)
    log = write_tidy(tmp_path / "home.csv", *home[:4])
    code, _, err = run_cli("fit", log, "--into", book, "-o", tmp_path / "kept.xlsx")
    assert code == 0, err
    assert f"warning: 48 per-hour heat gain cell(s) Hourly!{col}4:{col}51 (heat_gain_hourly_f) override" in err
    assert read_workbook(tmp_path / "kept.xlsx")[1].heat_gain_f[0] == 5.0  # left as they were
    code, _, err = run_cli("fit", log, "--into", book, "-o", tmp_path / "cleared.xlsx", "--clear-hourly-gain")
    assert code == 0, err
    assert "cleared 48 per-hour heat gain cell(s)" in err
    settings, hourly, _ = read_workbook(tmp_path / "cleared.xlsx")
    assert hourly.heat_gain_f is None  # no per-hour override left: the fitted constant g everywhere
    assert settings.heat_gain_f == pytest.approx(_value(openpyxl.load_workbook(tmp_path / "cleared.xlsx"),
                                                        "fit_heat_gain_f"))


def test_fit_messages_name_the_fitted_span_hours_and_refuse_output_equal_to_into(tmp_path, run_cli, home):
    """QA2 D14: the span printed is the one fitted, a short log names hours, no doubled option
    names, -o equal to --into refused, logs far apart warned."""
    log = write_tidy(tmp_path / "home.csv", *home[:4])
    code, out, err = run_cli("fit", log)
    assert code == 0, err
    # 28 days from 2023-07-01 05:00 UTC, the last 7 held out
    assert "(2023-07-01 05:00 to 2023-07-22 05:00 UTC; 2023-07-22 05:00 to 2023-07-29 05:00 held out;" in out
    code, _, err = run_cli("fit", log, "--holdout-days", "-1")
    assert code == 2 and err.count("--holdout-days") == 1, err
    times, measured, t_out, power, _ = home
    short = write_tidy(tmp_path / "short.csv", times[:12 * 30], measured[:12 * 30], t_out[:12 * 30], power[:12 * 30])
    code, _, err = run_cli("fit", short, "--holdout-days", "0.3")
    assert code == 2 and "held-out tail of 7 hours (0.30 days)" in err, err
    book = tmp_path / "b.xlsx"
    run_cli("new", book)
    before = book.read_bytes()
    code, _, err = run_cli("fit", log, "--into", book, "-o", book)
    assert code == 2 and "is the --into workbook itself" in err and book.read_bytes() == before
    late = [t + dt.timedelta(days=400) for t in times]
    later = write_tidy(tmp_path / "later.csv", late, measured, t_out, power)
    code, _, err = run_cli("fit", log, later)
    assert code == 0 and "later.csv starts 372 days after" in err, err
