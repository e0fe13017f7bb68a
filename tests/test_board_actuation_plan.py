"""The plan side of the board's actuation (issue #11): `optimize`, `mpc` and `run` account the
energy the board delivers for their levels (min on/off times included), checked against the
firmware's host build and its Python mirror."""

import json
import random
import re
import shutil
from pathlib import Path

import numpy as np
import openpyxl
import pytest

from alm_sheet import contract as C
from alm_sheet.actuation import (board_delivery, compressor_seconds, compressor_seconds_by_second,
                                 delivered_power_kw)
from alm_sheet.thermal import simulate_temperature_f
from test_board_actuation import firmware_seconds, test_core  # noqa: F401 - the host build fixture

ROOT = Path(__file__).resolve().parents[1]


def test_switch_by_switch_mirror_gives_the_seconds_of_the_second_by_second_one():
    rng = random.Random(11)
    for _ in range(120):
        levels = [rng.choice([0, 1, 2, 5, 10, 17, 18, 19, 20, rng.randrange(21)]) for _ in range(rng.randrange(1, 8))]
        min_on, min_off = rng.choice([(3, 5), (5, 3), (1, 1), (0, 0), (0, 5), (5, 0), (20, 30), (61, 2), (1, 60)])
        for mode in ("relay", "pwm"):
            assert compressor_seconds(levels, min_on, min_off, mode).tolist() == \
                compressor_seconds_by_second(levels, min_on, min_off, mode).tolist(), (levels, min_on, min_off, mode)


def test_level_1_with_a_5_min_minimum_run_delivers_nothing_on_the_firmware(test_core):
    """Level 1 asks for 3 min of compressor: with min on 5 min the board never starts it, so the
    plan's 1/20 of Pmax is not delivered; the plan side says so, as the firmware runs it."""
    levels = [1, 1, 1, 4, 1, 0, 2, 20]
    firmware = firmware_seconds(test_core, levels, 5, 3)
    assert compressor_seconds(levels, 5, 3).tolist() == firmware
    assert firmware[:3] == [0, 0, 0] and firmware[4] == 0  # level 1 never runs
    assert firmware[3] == 4 * 180  # level 4 (12 min >= 5) runs as planned
    p_max = 20.0
    energy, temp = board_delivery(levels, p_max, 74.0, [95.0] * 8, 0.8, -1.5, min_on_min=5, min_off_min=3)
    naive = np.asarray(levels) * p_max / 20
    assert energy.tolist() == pytest.approx([p_max * s / 3600 for s in firmware])
    assert energy[0] == 0.0 and naive[0] == 1.0  # 1 kWh planned, none delivered
    assert temp.tolist() == pytest.approx(simulate_temperature_f(74.0, [95.0] * 8, energy, 0.8, -1.5).tolist())
    assert temp[0] > simulate_temperature_f(74.0, [95.0], naive[:1], 0.8, -1.5)[0]


def test_defaults_first_hour_waits_the_minimum_off_time_on_the_firmware(test_core):
    """The factory 3/5 min: level 19 in the first hour runs 55 min, not 57 (the take-over counts as
    a fresh stop), and a 3-min pause before the next hour is stretched to 5."""
    levels = [19, 19, 20, 7]
    assert compressor_seconds(levels).tolist() == firmware_seconds(test_core, levels, 3, 5) == [3300, 3420, 3480, 1260]


def _named(wb, name):
    (sheet, ref), = wb.defined_names[name].destinations
    cells = wb[sheet][ref.replace("$", "")]
    if not isinstance(cells, tuple):
        return cells.value
    return [row[0].value for row in cells]


@pytest.fixture
def hot_small_unit(tmp_path):
    """A 5 kW unit on an 82 °F day: the plan needs level 19 (4.67 kW) to hold 75 °F."""
    from alm_sheet.workbook import write_template

    path = tmp_path / "hot.xlsx"
    prices = [30.0 + 4 * (k % 6) for k in range(12)]
    write_template(path, hours=list(range(12)), prices=prices, t_out=[82.0] * 12, rt_prices=[p + 3 for p in prices],
                   settings_overrides={"p_max_kw": 5.0, "t_initial_f": 75.0})
    return path


def test_optimize_results_show_what_the_board_delivers(hot_small_unit, run_cli):
    code, out, err = run_cli("optimize", hot_small_unit)
    assert code == 0, err
    wb = openpyxl.load_workbook(hot_small_unit)
    levels = [int(v) for v in _named(wb, "level_elastic")]
    energy = _named(wb, "energy_board_hour")
    temp_board = _named(wb, "temp_board_f")
    temp_plan = _named(wb, "temp_elastic_f")
    assert levels[0] == 19
    # what the firmware mirror says the board delivers, not level·Pmax/20
    assert energy == pytest.approx(delivered_power_kw(levels, 5.0).tolist())
    assert energy[0] == pytest.approx(5.0 * 3300 / 3600) and levels[0] * 5.0 / 20 == pytest.approx(4.75)
    assert temp_board == pytest.approx(simulate_temperature_f(75.0, [82.0] * 12, energy, 0.8, -1.5).tolist())
    assert temp_board[0] > temp_plan[0] + 0.02  # the room runs warmer than the continuous plan says
    # the headers and the totals as defined names
    ws = wb["Results"]
    assert [ws[f"{C.RESULT_BY_NAME[n].letter}{C.RESULTS_HEADER_ROW}"].value for n in
            ("energy_board_hour", "temp_board_f", "cost_board_hour", "discomfort_board_hour")] == \
        ["Board delivers (kWh)", "Board temp. (°F)", "Board cost ($)", "Board discomfort (°F·h)"]
    assert _named(wb, "energy_board_kwh") == "=SUM(N19:N30)" and _named(wb, "cost_board") == "=SUM(P19:P30)"
    assert _named(wb, "board_actuation") == "relay, min on 3 min, min off 5 min"
    disc = _named(wb, "discomfort_board_hour")
    assert sum(disc) > 0 and sum(_named(wb, "discomfort_elastic_hour")) == 0
    # the plan's own columns keep their letters
    assert wb.defined_names["comfort_note"].attr_text == "Results!$M$19:$M$30"


@pytest.mark.libreoffice
def test_libreoffice_computes_the_boards_cost(hot_small_unit, tmp_path):
    from lo_helpers import convert

    from alm_sheet.workbook import optimize_workbook

    plan = optimize_workbook(hot_small_unit)
    ws = openpyxl.load_workbook(convert(hot_small_unit, "xlsx", tmp_path / "lo"), data_only=True)["Results"]
    value = {name: ws[f"O{row}"].value for name, row in C.BOARD_SUMMARY_ROW.items()}
    assert value["energy_board_kwh"] == pytest.approx(plan.energy_board_kwh, rel=1e-9)
    assert value["cost_board"] == pytest.approx(float(np.sum(plan.price_per_mwh * plan.energy_board_hour)) / 1000,
                                                rel=1e-9)
    assert value["discomfort_board_f_h"] == pytest.approx(plan.discomfort_board_f_h, abs=1e-9)
    assert plan.cost_board != pytest.approx(plan.cost_elastic)


def test_mpc_sheet_shows_the_boards_actuation_of_its_levels(hot_small_unit, run_cli):
    code, out, err = run_cli("mpc", hot_small_unit)
    assert code == 0, err
    wb = openpyxl.load_workbook(hot_small_unit)
    levels = [int(v) for v in _named(wb, "mpc_level")]
    energy = _named(wb, "mpc_energy_board_hour")
    assert energy == pytest.approx(delivered_power_kw(levels, 5.0).tolist())
    assert _named(wb, "mpc_temp_board_f") == pytest.approx(
        simulate_temperature_f(75.0, [82.0] * 12, energy, 0.8, -1.5).tolist())
    rt = _named(wb, "mpc_price_rt")
    assert _named(wb, "mpc_cost_board_rt") == pytest.approx(sum(p * e for p, e in zip(rt, energy)) / 1000)
    applied = _named(wb, "mpc_power_kw")
    # the first hour's take-over waits 5 min: less than the MPC applied, and than its level's 1/20 steps
    assert energy[0] < applied[0] < levels[0] * 5.0 / 20
    assert _named(wb, "mpc_energy_board_kwh") == pytest.approx(sum(energy))
    assert _named(wb, "mpc_energy_board_kwh") != pytest.approx(sum(levels) * 5.0 / 20)
    assert _named(wb, "mpc_plan_power_kw")  # the snapshots moved right, still named
    # the MPC's table and what the board runs of it print one page wide; the snapshots do not
    ws = wb["MPC"]
    assert ws.print_area.replace("$", "").endswith(":S30"), ws.print_area
    assert ws.sheet_properties.pageSetUpPr.fitToPage and ws.page_setup.fitToWidth == 1


def test_run_accounts_what_the_board_delivers_for_the_levels_sent(tmp_path):
    """Three simulated hours of `alm-sheet run` at 95 °F: the log keeps, beside the level sent, the
    energy the board delivers for it after the levels before (its first hour waits 5 min)."""
    rows, settings, _ = _run_sim(tmp_path)
    sent = [r["level_sent"] for r in rows]
    assert None not in sent and sent[0] >= 19
    want = delivered_power_kw(sent, settings.p_max_kw)
    assert [r["energy_board_kwh"] for r in rows] == pytest.approx(want.tolist())
    assert rows[0]["energy_board_kwh"] < rows[0]["power_sent_kw"]  # level·Pmax/20 is not what it runs
    for r in rows:
        assert r["cost_board_usd"] == pytest.approx(r["price_used_per_mwh"] * r["energy_board_kwh"] / 1000)
    json.dumps(rows[0]["energy_board_kwh"])  # a plain number in the log


def _run_sim(tmp_path, steps=3, settings=None, t_out="95", start="2023-08-15T11:00", board_output=None,
             actuation=()):
    """`alm-sheet run` for ``steps`` simulated hours on the virtual board (set to ``board_output``
    first when given, with the `board actuation` options ``actuation``, e.g. ("--min-on", 7));
    returns (rows, settings, cost summary)."""
    import sys

    sys.path.insert(0, str(ROOT / "tests" / "fixtures" / "model"))
    import make_golden_run

    from alm_sheet.board.sim import VirtualBoard
    from alm_sheet.cli import main
    from alm_sheet.runlog import RunLog

    if settings is None:
        settings = tmp_path / "settings.xlsx"
        shutil.copy(ROOT / "tests" / "fixtures" / "model" / "old_format_hot.xlsx", settings)
    prices = make_golden_run.prices_file(tmp_path / "prices.csv")
    with VirtualBoard(code=4321) as vb:
        if board_output is not None:
            assert main(["board", "actuation", board_output, *map(str, actuation), "--port", vb.port,
                         "--code", "4321"]) == 0
        code = main(["run", "--settings", str(settings), "--prices", str(prices), "--location",
                     "HB_HOUSTON", "--port", vb.port, "--code", "4321", "--clock", "sim", "--log",
                     str(tmp_path / "r.sqlite"), "--backoff", "0", "--start", start, "--steps", str(steps),
                     "--t-out", t_out])
    assert code == 0
    with RunLog.open(tmp_path / "r.sqlite", lock=False) as log:
        return log.rows(), log.settings(), log.cost_summary()


def test_run_counts_its_cost_with_the_energy_the_board_delivers(tmp_path):
    """The run's cost (the hour's, the running total, the settled one and the headline) is the
    energy the board delivers for the level sent, not level·Pmax/20: the first hour's take-over
    waits 5 min, so level 19 of a 20 kW unit costs 55 min of it."""
    from alm_sheet.runlog import headline_text

    rows, settings, summary = _run_sim(tmp_path)
    sent = [r["level_sent"] for r in rows]
    energy = delivered_power_kw(sent, settings.p_max_kw)
    assert energy[0] < rows[0]["power_sent_kw"]
    for r, e in zip(rows, energy):
        assert r["cost_hour_usd"] == pytest.approx(r["price_used_per_mwh"] * e / 1000)
        assert r["cost_board_usd"] == pytest.approx(r["cost_hour_usd"])
        if r["rt_settled_per_mwh"] is not None:
            assert r["cost_settled_usd"] == pytest.approx(r["rt_settled_per_mwh"] * e / 1000)
    assert rows[-1]["cost_so_far_usd"] == pytest.approx(sum(r["price_used_per_mwh"] * e / 1000
                                                            for r, e in zip(rows, energy)))
    level_cost = sum(r["price_used_per_mwh"] * r["power_sent_kw"] / 1000 for r in rows)
    assert rows[-1]["cost_so_far_usd"] < level_cost - 1e-4
    total = summary["settled"] + summary["estimate"]
    assert total == pytest.approx(sum((r["rt_settled_per_mwh"] if r["cost_settled_usd"] is not None
                                       else r["price_used_per_mwh"]) * e / 1000 for r, e in zip(rows, energy)))
    assert f"${total:.4f}" in headline_text(summary)


# --- the board's settings as workbook Inputs: board_output, min_on_min, min_off_min ---------------

def _book(tmp_path, name="board.xlsx", **overrides):
    """A 30 kW unit on an 82 °F day: holding 75 °F needs 4.67 kW, level 3 (9 min of compressor)."""
    from alm_sheet.workbook import write_template

    path = tmp_path / name
    prices = [30.0 + 4 * (k % 6) for k in range(12)]
    write_template(path, hours=list(range(12)), prices=prices, t_out=[82.0] * 12, rt_prices=[p + 3 for p in prices],
                   settings_overrides={"p_max_kw": 30.0, "t_initial_f": 75.0, **overrides})
    return path


def test_a_workbook_set_to_a_10_min_minimum_run_gets_the_energy_that_honours_it(tmp_path, run_cli):
    """min_on_min 10 in the Inputs: level 3 asks for 9 min, shorter than the minimum run, so the
    board never starts the compressor; optimize's and mpc's board columns say so (the default
    3 min runs it), and name the settings they assumed."""
    book = _book(tmp_path, min_on_min=10)
    code, out, err = run_cli("optimize", book)
    assert code == 0, err
    wb = openpyxl.load_workbook(book)
    levels = [int(v) for v in _named(wb, "level_elastic")]
    assert set(levels) == {3}
    energy = _named(wb, "energy_board_hour")
    assert energy == pytest.approx(delivered_power_kw(levels, 30.0, 10, 5).tolist())
    assert energy == [0.0] * 12  # not run at all
    assert delivered_power_kw(levels, 30.0, 3, 5)[1:].tolist() == [4.5] * 11  # the factory 3 min runs it
    assert _named(wb, "board_actuation") == "relay, min on 10 min, min off 5 min"
    temp_board = _named(wb, "temp_board_f")
    assert temp_board == pytest.approx(simulate_temperature_f(75.0, [82.0] * 12, energy, 0.8, -1.5).tolist())
    assert temp_board[-1] > 81.5 and sum(_named(wb, "discomfort_board_hour")) > 30
    code, out, err = run_cli("mpc", book)
    assert code == 0, err
    wb = openpyxl.load_workbook(book)
    mpc_levels = [int(v) for v in _named(wb, "mpc_level")]
    assert _named(wb, "mpc_energy_board_hour") == pytest.approx(delivered_power_kw(mpc_levels, 30.0, 10, 5).tolist())
    assert _named(wb, "mpc_board_actuation") == "relay, min on 10 min, min off 5 min"


def test_a_pwm_board_delivers_the_energy_of_the_levels(tmp_path, run_cli):
    """board_output pwm (0-10 V, variable speed): level n is n/20 of Pmax all hour, no minimum
    times, so the board's energy is the planned levels' exactly."""
    book = _book(tmp_path, board_output="pwm", min_on_min=15, min_off_min=15)
    code, out, err = run_cli("optimize", book)
    assert code == 0, err
    wb = openpyxl.load_workbook(book)
    levels = [int(v) for v in _named(wb, "level_elastic")]
    assert _named(wb, "energy_board_hour") == pytest.approx([lv * 30.0 / 20 for lv in levels], abs=1e-12)
    assert _named(wb, "temp_board_f") == pytest.approx(
        simulate_temperature_f(75.0, [82.0] * 12, [lv * 30.0 / 20 for lv in levels], 0.8, -1.5).tolist())
    assert _named(wb, "board_actuation").startswith("pwm")
    code, out, err = run_cli("mpc", book)
    assert code == 0, err
    wb = openpyxl.load_workbook(book)
    assert _named(wb, "mpc_energy_board_hour") == pytest.approx(
        [int(v) * 30.0 / 20 for v in _named(wb, "mpc_level")], abs=1e-12)


@pytest.mark.parametrize("name, value, cell, says", [
    ("min_on_min", 20, "B23", "min_on_min must be a whole number of minutes 1..15"),
    ("min_off_min", 2.5, "B24", "min_off_min must be a whole number of minutes 1..15"),
    ("min_on_min", 0, "B23", "got 0"),
    ("board_output", "triac", "B22", "board_output must be 'relay' or 'pwm', got 'triac'"),
])
def test_a_bad_board_setting_names_the_sheet_and_cell(tmp_path, run_cli, name, value, cell, says):
    from alm_sheet import contract

    assert contract.scalar_ref(name) == f"Inputs!${cell[0]}${cell[1:]}"
    book = _book(tmp_path, **{name: value})
    before = book.read_bytes()
    for command in ("optimize", "mpc"):
        code, out, err = run_cli(command, book)
        assert code == 2, (command, err)
        line, = err.strip().splitlines()
        assert f"Inputs!{cell}" in line and name in line and says in line, line
    assert book.read_bytes() == before


def test_a_workbook_without_the_board_inputs_opens_with_the_factory_settings(tmp_path, run_cli):
    """A workbook made before the Inputs existed (the committed old-format fixture) plans as
    before: relay, 3/5 min, and the inputs digest it had."""
    from alm_sheet.sheetio import read_settings
    from alm_sheet.workbook import _store

    old = tmp_path / "old.xlsx"
    shutil.copy(ROOT / "tests" / "fixtures" / "model" / "old_format_hot.xlsx", old)
    assert "min_on_min" not in openpyxl.load_workbook(old).defined_names
    settings = read_settings(_store(old))[0]
    assert (settings.board_output, settings.min_on_min, settings.min_off_min) == ("relay", 3, 5)
    code, out, err = run_cli("optimize", old)
    assert code == 0, err
    wb = openpyxl.load_workbook(old)
    assert _named(wb, "board_actuation") == "relay, min on 3 min, min off 5 min"
    levels = [int(v) for v in _named(wb, "level_elastic")]
    assert _named(wb, "energy_board_hour") == pytest.approx(delivered_power_kw(levels, settings.p_max_kw).tolist())


def test_the_board_settings_at_their_defaults_keep_the_inputs_digest(tmp_path):
    """Written explicitly at the factory values they change no digest; another value does."""
    from alm_sheet.sheetio import inputs_digest, read_inputs
    from alm_sheet.workbook import _store

    def digest(path):
        settings, hourly, _ = read_inputs(_store(path))
        return inputs_digest(settings, hourly)

    base = digest(_book(tmp_path, "a.xlsx"))
    assert digest(_book(tmp_path, "b.xlsx", board_output="relay", min_on_min=3, min_off_min=5)) == base
    assert digest(_book(tmp_path, "c.xlsx", min_on_min=4)) != base
    assert digest(_book(tmp_path, "d.xlsx", board_output="pwm")) != base


def test_run_counts_nothing_for_a_level_shorter_than_the_minimum_run(tmp_path):
    """A 200 kW unit holding 75 °F at 90 °F needs 10 kW: level 1, 3 min of compressor. With the
    settings workbook's min_on_min 5 the board never runs it: the run's energy and cost for those
    hours are 0 (not 10 kWh), and its room estimate warms, so a later window plans more."""
    from alm_sheet.workbook import write_template

    book = tmp_path / "s.xlsx"
    write_template(book, hours=list(range(24)), prices=[30.0] * 24, t_out=[90.0] * 24,
                   settings_overrides={"p_max_kw": 200.0, "t_initial_f": 75.0, "min_on_min": 5, "min_off_min": 5,
                                       "location": "HB_HOUSTON"})
    rows, settings, summary = _run_sim(tmp_path, steps=3, settings=book, t_out="90", start="2023-08-15T01:00",
                                       board_output="relay", actuation=("--min-on", 5, "--min-off", 5))
    assert (settings.min_on_min, settings.min_off_min) == (5, 5)
    assert rows[0]["level_sent"] == 1 and rows[0]["power_sent_kw"] == pytest.approx(10.0)
    ones = [r for r in rows if r["level_sent"] == 1]
    for r in ones:
        assert r["energy_board_kwh"] == 0.0 and r["cost_hour_usd"] == 0.0 and r["power_est_kw"] == 0.0
    # the room, with nothing delivered, relaxes toward 90 °F: 0.8·75 + 0.2·90 = 78 °F
    assert rows[0]["temp_end_f"] == pytest.approx(78.0)
    assert rows[1]["temp_start_f"] == pytest.approx(78.0) and rows[1]["level_sent"] > 1
    assert summary["price_used"] == pytest.approx(sum(r["cost_hour_usd"] for r in rows))
    assert summary["price_used"] < sum(r["price_used_per_mwh"] * r["power_sent_kw"] / 1000 for r in rows)


def test_push_says_what_the_board_runs_with_its_own_settings_and_warns_when_the_workbook_differs(
        tmp_path, run_cli):
    """push does not send the board's actuation (relay vs 0-10 V is wiring, and the workbook holds no
    hand-back limit); it accounts the board's own settings from its STATUS and warns when the
    board's output mode or minimum times are not the workbook's."""
    from alm_sheet.board.sim import VirtualBoard

    book = _book(tmp_path, min_on_min=10)
    assert run_cli("optimize", book)[0] == 0
    with VirtualBoard(code=4321) as vb:
        assert run_cli("board", "actuation", "pwm", "--port", vb.port, "--code", "4321")[0] == 0
        code, out, err = run_cli("push", book, "--port", vb.port, "--code", "4321", "--start-hour", 0)
        assert code == 0, err
        assert "the board runs 1.80 h of full power of the 1.80 h planned (pwm output)" in out
        assert ("alm-sheet: warning: the board runs pwm but the workbook's Inputs (board_output, min_on_min, "
                "min_off_min) say relay, minimum on 10 / off 5 min: its Results account the workbook's; set the "
                f"board with 'alm-sheet board actuation relay --min-on 10 --min-off 5 --port {vb.port} --code CODE' (or the "
                "workbook's Inputs to the board's: board_output pwm)") in err
        assert run_cli("board", "actuation", "relay", "--min-on", "10", "--min-off", "5", "--port", vb.port,
                       "--code", "4321")[0] == 0
        code, out, err = run_cli("push", book, "--port", vb.port, "--code", "4321", "--start-hour", 0)
        assert code == 0, err
        assert ("the board runs 0.00 h of full power of the 1.80 h planned (relay output; compressor minimum on "
                "10 / off 5 min, the board's)") in out
        assert "the board runs relay" not in err  # no mismatch warning (--start-hour 0 may warn of the link timeout)


def test_push_against_a_board_set_to_7_9_warns_naming_both_and_accounts_the_boards(tmp_path, run_cli):
    """A workbook at the factory 3/5 min plans level 2 (6 min of compressor) every hour of a 40 kW
    unit; the board was set to 7/9 min with a hand-back limit. push names both settings and the
    exact command that sets the board to the workbook's, keeping its hand-back limit, and says the
    board runs 0 h of the 1.20 h planned (a 6-min run is shorter than its 7-min minimum)."""
    from alm_sheet.board.protocol import adc_to_f, f_to_adc
    from alm_sheet.board.sim import VirtualBoard

    book = _book(tmp_path, p_max_kw=40.0)
    assert run_cli("optimize", book)[0] == 0
    levels = [int(v) for v in _named(openpyxl.load_workbook(book), "level_elastic")]
    assert set(levels) == {2}
    assert compressor_seconds(levels, 3, 5).sum() == 12 * 360  # what the workbook's 3/5 would run
    limit_f = adc_to_f(f_to_adc(86.0))
    with VirtualBoard(code=4321) as vb:
        assert run_cli("board", "actuation", "relay", "--min-on", 7, "--min-off", 9, "--hand-back-f", 86,
                       "--port", vb.port, "--code", "4321")[0] == 0
        code, out, err = run_cli("push", book, "--port", vb.port, "--code", "4321", "--start-hour", 0)
        assert code == 0, err
        assert ("the board runs 0.00 h of full power of the 1.20 h planned (relay output; compressor minimum on "
                "7 / off 9 min, the board's)") in out
        assert ("alm-sheet: warning: the board runs relay, minimum on 7 / off 9 min but the workbook's Inputs "
                "(board_output, min_on_min, min_off_min) say relay, minimum on 3 / off 5 min: its Results account "
                "the workbook's; set the board with 'alm-sheet board actuation relay --min-on 3 --min-off 5 "
                f"--hand-back-f {limit_f:.1f} --port {vb.port} --code CODE' (or the workbook's Inputs to the board's: "
                "min_on_min 7, min_off_min 9)") in err
        # the warned command, run as printed, keeps the limit and ends the warning
        command = err.split("set the board with '")[1].split("'")[0].split()[1:]
        assert run_cli(*command, "--code", "4321")[0] == 0
        code, out, err = run_cli("board", "status", "--port", vb.port)
        assert f"minimum on 3 min, off 5 min; room hand-back above {limit_f:.1f} °F" in out
        code, out, err = run_cli("push", book, "--port", vb.port, "--code", "4321", "--start-hour", 0)
        assert code == 0 and "the board runs relay" not in err  # no mismatch warning left
        assert "the board runs 1.20 h of full power of the 1.20 h planned" in out


def test_run_accounts_the_output_the_board_reports_and_says_when_the_settings_differ(tmp_path):
    """A board set to pwm (its STATUS says so) under a workbook that says relay: the run counts
    what the board runs, level/20 of Pmax exactly, and logs a board event each hour."""
    import sqlite3

    rows, settings, _ = _run_sim(tmp_path, steps=2, board_output="pwm")
    assert settings.board_output == "relay"
    for r in rows:
        assert r["energy_board_kwh"] == pytest.approx(r["power_sent_kw"]) and r["power_sent_kw"] > 0
        assert r["cost_hour_usd"] == pytest.approx(r["price_used_per_mwh"] * r["power_sent_kw"] / 1000)
        assert re.search(re.escape("board: the board runs pwm but the settings (board_output, min_on_min, min_off_min) "
                                   "say relay, minimum on 3 / off 5 min: accounting the board's; make them agree "
                                   "('alm-sheet board actuation relay --min-on 3 --min-off 5 --port ")
                         + r"\S+" + re.escape(" --code CODE', or the settings' board_output pwm)"), r["events"])
    with sqlite3.connect(tmp_path / "r.sqlite") as conn:
        kinds = [k for k, in conn.execute("SELECT kind FROM events WHERE message LIKE 'the board runs pwm%'")]
    assert kinds == ["board", "board"]


def test_run_accounts_with_the_minimum_times_the_board_reports(tmp_path):
    """The settings workbook says 3/5 min, the board was set to 7/9: the run's energy and cost
    are the board's 7/9 replay of the levels sent (its first hour waits 9 min, not 5), and each
    hour's board event names both settings."""
    rows, settings, _ = _run_sim(tmp_path, steps=3, board_output="relay", actuation=("--min-on", 7, "--min-off", 9))
    assert (settings.min_on_min, settings.min_off_min) == (3, 5)
    sent = [r["level_sent"] for r in rows]
    board = delivered_power_kw(sent, settings.p_max_kw, min_on_min=7, min_off_min=9)
    workbook = delivered_power_kw(sent, settings.p_max_kw, min_on_min=3, min_off_min=5)
    assert board[0] < workbook[0]  # 51 min of level ~19, not 55
    assert [r["energy_board_kwh"] for r in rows] == pytest.approx(board.tolist())
    for r, e in zip(rows, board):
        assert r["cost_hour_usd"] == pytest.approx(r["price_used_per_mwh"] * e / 1000)
        assert re.search(re.escape("board: the board runs relay, minimum on 7 / off 9 min but the settings (board_output, "
                                   "min_on_min, min_off_min) say relay, minimum on 3 / off 5 min: accounting the board's; "
                                   "make them agree ('alm-sheet board actuation relay --min-on 3 --min-off 5 --port ")
                         + r"\S+" + re.escape(" --code CODE', or the settings' min_on_min 7, min_off_min 9)"),
                         r["events"])
