"""A :class:`alm_sheet.formulation.LinearProgram` as the MPS file PuLP writes for it, byte for byte.

The ``cbc`` back-end used to build a PuLP model (one Python object per variable, constraint and
coefficient) only for PuLP to write it out as MPS and run its bundled CBC on that file; for a
year of hours that took three times as long as CBC itself. This module writes the same file
straight from the LP's arrays, so CBC reads the very same problem — same names, same order, same
``% .12e`` rounding of every number — and returns the very same solution. PuLP's conventions,
reproduced here (``tests/test_perf_mps.py`` compares the text with ``LpProblem.writeMPS`` on
every kind of LP the formulation makes):

- column j is the PuLP variable ``x{j}``; a variable that appears in no emitted row and has no
  cost is not in the file (its value reads as 0), and the file lists the others sorted by that
  name (``x0, x1, x10, x100, ...``) as ``X0000000, X0000001, ...``;
- a row with ``lower == upper`` is one ``E`` constraint; otherwise a finite lower bound gives a
  ``G`` and a finite upper bound an ``L`` constraint, in that order (a free row gives none);
  constraints are named ``C0000000, ...`` in that order;
- zero coefficients of the matrix are kept, zero costs are left out of the objective ``OBJ``;
- bounds: ``FX`` when lower == upper, ``BV`` for a 0/1 integer, else ``LO`` (unless 0), ``MI``
  or ``FR``, then ``UP``.

:func:`mps_text` returns None for the one case it does not reproduce (no cost at all: PuLP then
adds a dummy variable); the caller uses PuLP itself there.
"""

from __future__ import annotations

import numpy as np

from .formulation import LinearProgram


def _num(value: float) -> str:
    return "% .12e" % value


def mps_text(lp: LinearProgram):
    """(text, used) for ``lp``: the MPS text and the LP column of each MPS variable in file
    order (``X0000000`` first); None when the objective has no non-zero cost."""
    cost = np.asarray(lp.cost, dtype=float)
    if not np.any(cost != 0.0):
        return None
    lo, hi = np.asarray(lp.row_lower, dtype=float), np.asarray(lp.row_upper, dtype=float)
    n_rows, n_cols = lp.rows.n_rows, len(cost)

    # Emitted constraints, in PuLP's order: per row E, or G then L.
    eq = lo == hi
    has_g = ~eq & np.isfinite(lo)
    has_l = ~eq & np.isfinite(hi)
    per_row = eq.astype(int) + has_g + has_l
    first_con = np.concatenate(([0], np.cumsum(per_row)))  # first constraint index of each row
    con_row, con_sense, con_rhs = [], [], []
    for i in range(n_rows):
        if eq[i]:
            con_row.append(i), con_sense.append("E"), con_rhs.append(lo[i])
            continue
        if has_g[i]:
            con_row.append(i), con_sense.append("G"), con_rhs.append(lo[i])
        if has_l[i]:
            con_row.append(i), con_sense.append("L"), con_rhs.append(hi[i])
    n_cons = len(con_row)

    # Matrix entries: within a row ordered by column (how the PuLP expression was built), one
    # entry per (row, column) with duplicates summed, as PuLP's expression would.
    order = np.lexsort((lp.a_col, lp.a_row))
    r, c, v = lp.a_row[order], lp.a_col[order], np.asarray(lp.a_val, dtype=float)[order]
    if r.size:
        new = np.ones(r.size, dtype=bool)
        new[1:] = (r[1:] != r[:-1]) | (c[1:] != c[:-1])
        if not new.all():
            starts = np.flatnonzero(new)
            v = np.add.reduceat(v, starts)
            r, c = r[starts], c[starts]
    # Every emitted constraint of a row carries the row's entries.
    entry_con, entry_col, entry_val = [], [], []
    for offset in range(3):
        rows_with = per_row[r] > offset
        entry_con.append(first_con[r[rows_with]] + offset)
        entry_col.append(c[rows_with])
        entry_val.append(v[rows_with])
    entry_con = np.concatenate(entry_con)
    entry_col = np.concatenate(entry_col)
    entry_val = np.concatenate(entry_val)

    used_mask = np.zeros(n_cols, dtype=bool)
    used_mask[entry_col] = True
    used_mask |= cost != 0.0
    used = sorted(np.flatnonzero(used_mask).tolist(), key=lambda j: f"x{j}")  # PuLP sorts by name
    rank = np.full(n_cols, -1)
    rank[used] = np.arange(len(used))
    names = ["X%07d" % i for i in range(len(used))]
    con_names = ["C%07d" % i for i in range(n_cons)]

    # COLUMNS: per variable (file order) an INTORG marker if integer, its entries in constraint
    # order, its cost, an INTEND marker: one sort of all those lines by (variable, kind, constraint).
    integer = np.asarray(lp.integrality, dtype=bool)
    used_arr = np.asarray(used, dtype=np.int64)
    costed = np.flatnonzero(cost[used_arr] != 0.0)  # ranks with a cost
    marked = np.flatnonzero(integer[used_arr])
    e_rank = rank[entry_col]
    key_rank = np.concatenate([e_rank, costed, marked, marked])
    key_kind = np.concatenate([np.ones(e_rank.size, dtype=np.int64), np.full(costed.size, 2),
                               np.zeros(marked.size, dtype=np.int64), np.full(marked.size, 3)])
    key_con = np.concatenate([entry_con, np.zeros(costed.size + 2 * marked.size, dtype=np.int64)])
    values = np.concatenate([entry_val, cost[used_arr[costed]], np.zeros(2 * marked.size)])
    order = np.lexsort((key_con, key_kind, key_rank))
    lines_rank, lines_kind = key_rank[order].tolist(), key_kind[order].tolist()
    lines_con, lines_val = key_con[order].tolist(), values[order].tolist()
    marker = {0: "    MARK      'MARKER'                 'INTORG'\n", 3: "    MARK      'MARKER'                 'INTEND'\n"}
    out = ["*SENSE:Minimize\n", "NAME          MODEL\n", "ROWS\n", " N  OBJ\n"]
    out += [f" {s}  {con_names[i]}\n" for i, s in enumerate(con_sense)]
    out.append("COLUMNS\n")
    out += ["    %-8s  %-8s  % .12e\n" % (names[rk], con_names[cn] if kd == 1 else "OBJ", val) if kd in (1, 2)
            else marker[kd] for rk, kd, cn, val in zip(lines_rank, lines_kind, lines_con, lines_val)]
    col_lo, col_hi = np.asarray(lp.col_lower, dtype=float), np.asarray(lp.col_upper, dtype=float)
    out.append("RHS\n")
    out += ["    RHS       %-8s  % .12e\n" % (con_names[i], rhs if rhs != 0 else 0) for i, rhs in enumerate(con_rhs)]
    out.append("BOUNDS\n")
    for i, j in enumerate(used):
        low = float(col_lo[j]) if np.isfinite(col_lo[j]) else None
        up = float(col_hi[j]) if np.isfinite(col_hi[j]) else None
        name = names[i]
        if low is not None and low == up:
            out.append(" FX BND       %-8s  % .12e\n" % (name, low))
            continue
        if low == 0 and up == 1 and integer[j]:
            out.append(" BV BND       %-8s\n" % name)
            continue
        if low is not None:
            if low != 0 or (integer[j] and up is None):
                out.append(" LO BND       %-8s  % .12e\n" % (name, low))
        else:
            out.append((" MI BND       %-8s\n" if up is not None else " FR BND       %-8s\n") % name)
        if up is not None:
            out.append(" UP BND       %-8s  % .12e\n" % (name, up))
    out.append("ENDATA\n")
    return "".join(out), used


def start_text(used, start: dict) -> str:
    """The ``-mips`` start file PuLP writes: every MPS variable with its start value (0 if none)."""
    lines = ["Stopped on time - objective value 0\n"]
    for i, j in enumerate(used):
        value = start.get(j)
        value = 0 if value is None else float(value)
        lines.append("{:>7} {} {:>15} {:>23}\n".format(i, "X%07d" % i, value, 0))
    return "".join(lines)


def read_solution(path, used, n_cols: int):
    """(status word, proven, x) from CBC's ``-solution`` file, as PuLP reads it: the status from
    the first line ('Optimal', 'Infeasible', ... ; 'Stopped on time ... objective' is a solution
    found but not proven), x with 0 for every column not in the file."""
    x = np.zeros(n_cols)
    index = {"X%07d" % i: j for i, j in enumerate(used)}
    with open(path) as fh:
        first = fh.readline()
        for line in fh:
            if len(line) <= 2:
                break
            fields = line.split()
            if fields[0] == "**":  # CBC marks rows/columns that violate a bound
                fields = fields[1:]
            j = index.get(fields[1])
            if j is not None:
                x[j] = float(fields[2])
    words = first.split()
    return (words[0] if words else ""), words, x
