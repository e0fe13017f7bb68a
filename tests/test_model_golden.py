"""The paper's model (β = 1, g = 0) gives exactly the results the code gave before the
generalized model reached the LP, the baseline, the loop and the backtest: per-hour power and
temperatures, totals and explanations of every sample workbook, three MPC runs on the week sample
and a three-day backtest, to 1e-9 (numbers recorded by tests/fixtures/model/make_golden.py on
the unchanged code). The explanation sentences were re-recorded once, when the [polish] issue's
item 3 made them name pre-cooling and warm/cold starts; every number stayed as recorded."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
FIXTURES = HERE / "fixtures" / "model"
sys.path.insert(0, str(FIXTURES))

import make_golden  # noqa: E402

GOLDEN = json.loads((FIXTURES / "golden_paper_model.json").read_text())
TOL = 1e-9


def assert_same(record, expected):
    assert set(record) == set(expected)
    for key, want in expected.items():
        got = record[key]
        if isinstance(want, list) and want and isinstance(want[0], str):
            assert got == want, key
        elif isinstance(want, list):
            np.testing.assert_allclose(got, want, rtol=0, atol=TOL, err_msg=key)
        else:
            assert got == pytest.approx(want, rel=0, abs=TOL), key


@pytest.mark.parametrize("key", sorted(GOLDEN["plans"]))
def test_optimize_samples_unchanged(key):
    from alm_sheet.plan import make_plan
    from alm_sheet.workbook import read_workbook

    name, solver = key.split("|")
    settings, hourly, _info = read_workbook(make_golden.SAMPLES / name)
    assert settings.is_paper_model and hourly.heat_gain_f is None
    assert_same(make_golden.plan_record(make_plan(settings, hourly, solver)), GOLDEN["plans"][key])


@pytest.mark.parametrize("key", sorted(GOLDEN["mpc"]))
def test_mpc_week_unchanged(key):
    from alm_sheet.mpc import MpcOptions, run_mpc
    from alm_sheet.workbook import read_workbook

    settings, hourly, _info = read_workbook(make_golden.SAMPLES / make_golden.WEEK)
    result = run_mpc(settings, hourly, MpcOptions(**make_golden.MPC_RUNS[key]))
    assert_same(make_golden.mpc_record(result), GOLDEN["mpc"][key])


def test_backtest_unchanged():
    from alm_sheet.backtest import run_backtest
    from alm_sheet.mpc import MpcOptions
    from alm_sheet.settings import Settings

    _season, result, rows = run_backtest(settings=Settings(), options=MpcOptions(), progress=False,
                                         **make_golden.BACKTEST)
    assert_same(make_golden.mpc_record(result), GOLDEN["backtest"]["mpc"])
    assert_same({k: v for k, v in rows[-1].items() if isinstance(v, float)}, GOLDEN["backtest"]["total"])


def test_input_digests_unchanged():
    """A workbook optimized before the new inputs existed still counts as current (push checks it)."""
    from alm_sheet.sheetio import inputs_digest
    from alm_sheet.workbook import read_workbook

    for name, digest in GOLDEN["digests"].items():
        assert inputs_digest(*read_workbook(make_golden.SAMPLES / name)[:2]) == digest, name


def test_run_service_unchanged(tmp_path):
    """Six simulated hours of `alm-sheet run` on the virtual board (an old-format settings workbook,
    prices from a file, 95 °F) and the run-report comparisons: as recorded on the unchanged code."""
    import make_golden_run
    from alm_sheet.cli import main

    golden = json.loads((FIXTURES / "golden_run.json").read_text())
    record = make_golden_run.run_and_record(tmp_path, main)
    assert len(record["rows"]) == len(golden["rows"]) == 6
    for got, want in zip(record["rows"], golden["rows"]):
        assert_same(got, want)
    assert_same(record["report"], golden["report"])
