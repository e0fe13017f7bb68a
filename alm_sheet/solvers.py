"""Solver back-ends for :class:`alm_sheet.formulation.LinearProgram`.

- ``cbc`` (default): the CBC binary that PuLP bundles, on the MPS file PuLP would write (written
  directly from the arrays by :mod:`alm_sheet.mps`, so the same file and the same answer as a
  PuLP model, several times faster for long tables). Handles the MILP (part-load).
- ``highs``: HiGHS in-process through highspy (LP and MILP).

Each back-end takes the same LinearProgram and returns a :class:`Solution`; nothing about the
model is defined here.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .errors import SolverError
from .formulation import LinearProgram

OPTIMAL = "Optimal"
INFEASIBLE = "Infeasible"

SOLVERS = ("cbc", "highs")
# The --solver choices of every command (optimize, report, mpc, backtest, run): "auto" is HiGHS for
# an LP and CBC for a part-load MILP (mpc/backtest: HiGHS warm-started from hour to hour).
SOLVER_CHOICES = ("auto",) + SOLVERS


@dataclass
class Solution:
    status: str  # "Optimal", "Infeasible", or the back-end's own word
    x: np.ndarray | None
    objective: float | None
    solver: str
    proven: bool = True  # False: a MILP stopped by its time limit with its best schedule so far

    @property
    def is_optimal(self) -> bool:
        return self.status == OPTIMAL


def available_solvers():
    found = []
    try:
        import pulp

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            cbc = pulp.PULP_CBC_CMD(msg=False)
        if cbc.available():
            found.append("cbc")
    except Exception:  # noqa: BLE001 - a broken PuLP install simply means "not available"
        pass
    try:
        import highspy  # noqa: F401

        found.append("highs")
    except ImportError:
        pass
    return found


def solve(lp: LinearProgram, solver: str = "cbc", time_limit_s: float | None = None, start=None) -> Solution:
    """Solve ``lp`` with the named back-end.

    ``start`` ({column: value}) is a known schedule for a MILP; CBC starts its search from it (a
    feasible incumbent prunes the branch-and-bound tree). It never changes the optimum.
    """
    if solver == "auto":  # as mpc and run: HiGHS for an LP, CBC for a part-load MILP
        solver = "cbc" if lp.is_mip else "highs"
    if solver == "cbc":
        return _solve_cbc(lp, time_limit_s, start)
    if solver == "highs":
        return _solve_highs(lp, time_limit_s)
    raise SolverError(f"unknown solver {solver!r}; choose one of {', '.join(SOLVERS)}")


def _finite(value):
    return value if np.isfinite(value) else None


def _pulp_problem(lp: LinearProgram):
    """The PuLP model of ``lp``: (problem, one variable per column). The reference the direct
    MPS writer (:mod:`alm_sheet.mps`) reproduces; also used when it does not apply."""
    import pulp

    prob = pulp.LpProblem("alm_sheet", pulp.LpMinimize)
    # PuLP >= 3.3 attaches variables through the problem (LpVariable(...) is deprecated there).
    make = prob.add_variable if hasattr(prob, "add_variable") else pulp.LpVariable
    variables = [
        make(
            f"x{j}",
            lowBound=_finite(lp.col_lower[j]),
            upBound=_finite(lp.col_upper[j]),
            cat=pulp.LpInteger if lp.integrality[j] else pulp.LpContinuous,
        )
        for j in range(len(lp.cost))
    ]
    prob += pulp.LpAffineExpression([(variables[j], c) for j, c in enumerate(lp.cost) if c != 0.0])
    for i, (cols, vals) in enumerate(lp.rows_as_lists()):
        expr = pulp.LpAffineExpression([(variables[j], v) for j, v in zip(cols.tolist(), vals.tolist())])
        lo, hi = lp.row_lower[i], lp.row_upper[i]
        if lo == hi:
            prob += pulp.LpConstraint(expr, pulp.LpConstraintEQ, rhs=float(lo))
            continue
        if np.isfinite(lo):
            prob += pulp.LpConstraint(expr, pulp.LpConstraintGE, rhs=float(lo))
        if np.isfinite(hi):
            prob += pulp.LpConstraint(expr, pulp.LpConstraintLE, rhs=float(hi))
    return prob, variables


def _cbc_cmd(time_limit_s, warm):
    import pulp

    with warnings.catch_warnings():
        # PuLP 3.x warns that the bundled CBC goes away in 4.0; pyproject pins pulp < 4.
        warnings.simplefilter("ignore", DeprecationWarning)
        return pulp.PULP_CBC_CMD(msg=False, timeLimit=time_limit_s, warmStart=warm)


def _solve_cbc_pulp(lp: LinearProgram, time_limit_s, start=None):
    """CBC through a PuLP model (the way PuLP users do it)."""
    import pulp

    prob, variables = _pulp_problem(lp)
    warm = bool(start) and lp.is_mip
    if warm:
        for j, value in start.items():
            variables[j].setInitialValue(float(value))
    cmd = _cbc_cmd(time_limit_s, warm)
    try:
        prob.solve(cmd)
    except pulp.PulpSolverError as exc:
        raise SolverError(f"CBC failed: {exc}") from exc
    except OSError as exc:  # CBC talks through files in the temp folder: a full disk ends here
        raise SolverError(f"CBC cannot write its files in the temp folder ({exc.strerror or exc}); free some "
                          f"space there or use --solver highs") from None
    status = pulp.LpStatus[prob.status]
    if status != OPTIMAL:
        return Solution(INFEASIBLE if status == "Infeasible" else status, None, None, "cbc")
    x = np.array([v.value() if v.value() is not None else 0.0 for v in variables], dtype=float)
    # A time-limited MILP reports "Optimal" with an integer-feasible, not proven, solution.
    proven = getattr(prob, "sol_status", pulp.LpSolutionOptimal) == pulp.LpSolutionOptimal
    return Solution(OPTIMAL, x, float(lp.cost @ x), "cbc", proven)


# CBC's first solution-file word -> (PuLP status, proven optimal), as PuLP's COIN_CMD reads it.
_CBC_STATUS = {"Optimal": ("Optimal", True), "Infeasible": ("Infeasible", False),
               "Integer": ("Infeasible", False), "Unbounded": ("Unbounded", False),
               "Stopped": ("Not Solved", False)}


def _solve_cbc(lp: LinearProgram, time_limit_s, start=None):
    """CBC on the MPS file PuLP would write for ``lp`` (:mod:`alm_sheet.mps`), run with PuLP's own
    CBC binary and arguments: the same answer as :func:`_solve_cbc_pulp`, without building the
    PuLP model (most of the time for long tables)."""
    import os
    import subprocess

    from .mps import mps_text, read_solution, start_text

    made = mps_text(lp)
    if made is None:  # no cost at all: PuLP adds a dummy variable; let it
        return _solve_cbc_pulp(lp, time_limit_s, start)
    text, used = made
    warm = bool(start) and lp.is_mip
    cmd = _cbc_cmd(time_limit_s, warm)
    if not cmd.available():
        raise SolverError(f"CBC failed: Pulp: cannot execute {cmd.path}")
    mps_path, sol_path, mst_path = cmd.create_tmp_files("alm_sheet", "mps", "sol", "mst")
    try:
        with open(mps_path, "w") as fh:
            fh.write(text)
        # The argument list PuLP's COIN_CMD.solve_CBC builds for these options.
        args = [cmd.path, mps_path]
        if warm:
            with open(mst_path, "w") as fh:
                fh.write(start_text(used, start))
            args += ["-mips", mst_path]
        if cmd.timeLimit is not None:
            args += ["-sec", f"{cmd.timeLimit}"]
        for option in cmd.options + cmd.getOptions():
            args += ("-" + option).split()
        args += ["-solve" if cmd.mip else "-initialSolve", "-printingOptions", "all", "-solution", sol_path]
        with open(os.devnull, "w") as devnull:
            code = subprocess.call(args, stdout=devnull, stderr=devnull, stdin=subprocess.DEVNULL)
        if code != 0:
            raise SolverError(f"CBC failed: Pulp: Error while trying to execute, use msg=True for more "
                              f"details{cmd.path}")
        if not os.path.exists(sol_path):
            raise SolverError(f"CBC failed: Pulp: Error while executing {cmd.path}")
        word, words, x = read_solution(sol_path, used, len(lp.cost))
        if warm:  # PuLP: a variable not in the file keeps the start value it was given
            missing = set(start) - set(used)
            for j in missing:
                x[j] = float(start[j])
    except OSError as exc:  # CBC talks through files in the temp folder: a full disk ends here
        raise SolverError(f"CBC cannot write its files in the temp folder ({exc.strerror or exc}); free some "
                          f"space there or use --solver highs") from None
    finally:
        cmd.delete_tmp_files(mps_path, sol_path, mst_path)
    status, proven = _CBC_STATUS.get(word, ("Undefined", False))
    if status == "Not Solved" and len(words) >= 5 and words[4] == "objective":
        status, proven = OPTIMAL, False  # stopped on time with a solution: integer-feasible
    if status != OPTIMAL:
        return Solution(INFEASIBLE if status == "Infeasible" else status, None, None, "cbc")
    return Solution(OPTIMAL, x, float(lp.cost @ x), "cbc", proven)


def highs_model(lp: LinearProgram):
    """A highspy ``HighsLp`` for ``lp`` (column-wise matrix, as HiGHS stores it)."""
    import highspy

    model = highspy.HighsLp()
    n_cols, n_rows = len(lp.cost), lp.rows.n_rows
    model.num_col_ = n_cols
    model.num_row_ = n_rows
    model.col_cost_ = lp.cost.astype(float)
    model.col_lower_ = lp.col_lower.astype(float)
    model.col_upper_ = lp.col_upper.astype(float)
    model.row_lower_ = lp.row_lower.astype(float)
    model.row_upper_ = lp.row_upper.astype(float)
    order = np.lexsort((lp.a_row, lp.a_col))
    cols_sorted = lp.a_col[order]
    model.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    model.a_matrix_.start_ = np.searchsorted(cols_sorted, np.arange(n_cols + 1)).astype(np.int32)
    model.a_matrix_.index_ = lp.a_row[order].astype(np.int32)
    model.a_matrix_.value_ = lp.a_val[order].astype(float)
    if lp.is_mip:
        model.integrality_ = [
            highspy.HighsVarType.kInteger if flag else highspy.HighsVarType.kContinuous for flag in lp.integrality
        ]
    return model


def new_highs(time_limit_s=None):
    import os
    import sys

    import highspy

    # HiGHS prints a copyright banner from C++ when constructed, before any option can be set;
    # hide it so that a CLI's stdout stays what the user asked for.
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        h = highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)
    h.setOptionValue("output_flag", False)
    # Tight tolerances: results must agree with CBC to better than a cent over a season.
    h.setOptionValue("primal_feasibility_tolerance", 1e-9)
    h.setOptionValue("dual_feasibility_tolerance", 1e-9)
    if time_limit_s is not None:
        h.setOptionValue("time_limit", float(time_limit_s))
    return h


def highs_solution(h, lp: LinearProgram) -> Solution:
    import highspy

    status = h.getModelStatus()
    if status == highspy.HighsModelStatus.kOptimal:
        x = np.asarray(h.getSolution().col_value, dtype=float)
        return Solution(OPTIMAL, x, float(lp.cost @ x), "highs")
    if status in (highspy.HighsModelStatus.kInfeasible, highspy.HighsModelStatus.kUnboundedOrInfeasible):
        return Solution(INFEASIBLE, None, None, "highs")
    return Solution(h.modelStatusToString(status), None, None, "highs")


def _solve_highs(lp: LinearProgram, time_limit_s):
    h = new_highs(time_limit_s)
    h.passModel(highs_model(lp))
    h.run()
    return highs_solution(h, lp)
