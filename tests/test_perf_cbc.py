"""The direct CBC path (alm_sheet.mps) against the PuLP model it replaces: the same MPS file byte for
byte, the same start file, and the very same schedule from CBC, on every kind of LP the
formulation makes (soft/hard comfort, ramp with and without P(-1), part load with a start,
negative and zero prices, Pmin > 0, a time limit)."""

from __future__ import annotations

import numpy as np
import pytest

from alm_sheet.formulation import build_lp
from alm_sheet.mps import mps_text, start_text
from alm_sheet.settings import Settings
from alm_sheet.solvers import _pulp_problem, _solve_cbc, _solve_cbc_pulp, _cbc_cmd
from alm_sheet.thermal import thermostat_schedule

RNG = np.random.default_rng(7)
HOURS = 30
PRICE = np.round(RNG.normal(40, 60, HOURS), 2)  # some negative hours
PRICE[[3, 4]] = 0.0  # and zero-price hours (left out of the objective)
T_OUT = np.round(80 + 12 * np.sin(np.arange(HOURS) / 24 * 2 * np.pi) + RNG.normal(0, 2, HOURS), 1)

CASES = {
    "soft": {},
    "hard": {"comfort_mode": "hard", "comfort_min_f": 68.0, "comfort_max_f": 78.0},
    "ramp, no P(-1)": {"ramp_kw_per_h": 4.0},
    "ramp from P(-1)": {"ramp_kw_per_h": 4.0, "p_initial_kw": 6.0},
    "Pmin > 0": {"p_min_kw": 2.0},
    "part load": {"min_part_load": 0.4},
    "part load, ramp, hard": {"min_part_load": 0.3, "ramp_kw_per_h": 8.0, "p_initial_kw": 0.0,
                              "comfort_mode": "hard", "comfort_min_f": 66.0, "comfort_max_f": 80.0},
    "beta, g": {"outdoor_coupling": 0.6, "heat_gain_f": 30.0, "epsilon": 0.93, "gamma_f_per_kw": -0.7},
}


def _lp(overrides):
    s = Settings().with_values(**overrides)
    cmin = np.full(HOURS, s.comfort_min_f)
    cmax = np.full(HOURS, s.comfort_max_f)
    cmax[10:14] = 77.0  # a per-hour comfort
    return s, build_lp(s, PRICE, T_OUT, cmin, cmax)


def _start(s, lp):
    power, _ = thermostat_schedule(s.t_initial_f, T_OUT, s.t_set_f, s.epsilon, s.gamma_f_per_kw, s.p_min_kw,
                                   s.p_max_kw, s.ramp_kw_per_h, s.p_initial_kw, s.min_part_load, **s.drive())
    start = {lp.cols.power.start + k: p for k, p in enumerate(power)}
    if lp.cols.on is not None:
        start.update({lp.cols.on.start + k: 1.0 if p > 0 else 0.0 for k, p in enumerate(power)})
    return start


@pytest.mark.parametrize("case", CASES)
def test_mps_text_is_what_pulp_writes(case, tmp_path):
    s, lp = _lp(CASES[case])
    prob, variables = _pulp_problem(lp)
    target = tmp_path / "pulp.mps"
    _, names, _, _ = prob.writeMPS(str(target), rename=1)
    text, used = mps_text(lp)
    assert text == target.read_text()
    assert [names[f"x{j}"] for j in used] == [f"X{i:07d}" for i in range(len(used))]
    if lp.is_mip:
        start = _start(s, lp)
        for j, value in start.items():
            variables[j].setInitialValue(float(value))
        vs = prob.variables()
        constraints = {c: c for c in prob._constraints}
        cmd = _cbc_cmd(None, True)
        cmd.writesol(str(tmp_path / "pulp.mst"), prob, vs, names, constraints)
        assert start_text(used, start) == (tmp_path / "pulp.mst").read_text()


@pytest.mark.parametrize("case", CASES)
def test_direct_cbc_gives_pulps_schedule(case):
    s, lp = _lp(CASES[case])
    start = _start(s, lp) if lp.is_mip else None
    ours, pulps = _solve_cbc(lp, None, start), _solve_cbc_pulp(lp, None, start)
    assert ours.status == pulps.status == "Optimal"
    np.testing.assert_array_equal(ours.x, pulps.x)  # exactly: same file, same solver
    assert ours.objective == pulps.objective
    assert ours.proven == pulps.proven


def test_infeasible_and_time_limit_as_pulp():
    # A hard zone no unit can keep: both paths say Infeasible.
    s, lp = _lp({"comfort_mode": "hard", "p_max_kw": 1.0, "comfort_min_f": 70.0, "comfort_max_f": 71.0})
    assert _solve_cbc(lp, None).status == _solve_cbc_pulp(lp, None).status == "Infeasible"
    # A MILP with a time limit: same status and proven flag.
    s, lp = _lp({"min_part_load": 0.4})
    ours, pulps = _solve_cbc(lp, 5, _start(s, lp)), _solve_cbc_pulp(lp, 5, _start(s, lp))
    assert (ours.status, ours.proven) == (pulps.status, pulps.proven)
    np.testing.assert_array_equal(ours.x, pulps.x)


def test_no_cost_at_all_goes_through_pulp():
    # Every price 0 in hard mode: no cost in the objective, PuLP's dummy-variable case.
    s = Settings().with_values(comfort_mode="hard", comfort_min_f=60.0, comfort_max_f=90.0)
    lp = build_lp(s, np.zeros(6), np.full(6, 80.0), np.full(6, 60.0), np.full(6, 90.0))
    assert mps_text(lp) is None
    ours = _solve_cbc(lp, None)
    assert ours.status == "Optimal" and ours.objective == 0.0


def test_no_room_for_cbcs_files_is_a_solver_error(tmp_path):
    # The MPS file does not fit (a file-size limit stands in for a full temp folder): one SolverError.
    import subprocess
    import sys

    code = """
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # over the limit, write() fails with EFBIG as on a full disk
import numpy as np
from alm_sheet.errors import SolverError
from alm_sheet.formulation import build_lp
from alm_sheet.settings import Settings
from alm_sheet.solvers import _solve_cbc
lp = build_lp(Settings(), np.full(200, 30.0), np.full(200, 90.0), np.full(200, 70.0), np.full(200, 75.0))
resource.setrlimit(resource.RLIMIT_FSIZE, (4000, 4000))
try:
    _solve_cbc(lp, None)
except SolverError as exc:
    print(exc)
    sys.exit(4)
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 4, proc.stderr
    assert "CBC cannot write its files in the temp folder" in proc.stdout
