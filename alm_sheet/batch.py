"""Optimize many workbooks in parallel; one bad file never stops the others."""

from __future__ import annotations

import os
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from .errors import AlmSheetError


@dataclass
class BatchRow:
    file: str
    status: str  # "ok" or the one-line error
    exit_code: int
    output: Optional[str] = None
    cost_elastic: Optional[float] = None
    cost_inelastic: Optional[float] = None
    savings_pct: Optional[float] = None
    discomfort_f_h: Optional[float] = None
    warnings: tuple = ()


def optimize_one(source: str, target: str, solver: str) -> BatchRow:
    from .workbook import optimize_workbook

    try:
        plan = optimize_workbook(source, target, solver=solver)
    except AlmSheetError as exc:
        return BatchRow(source, f"error: {exc}", exc.exit_code)
    except Exception as exc:  # noqa: BLE001 - one unexpected failure must not end the batch
        return BatchRow(source, f"error: unexpected {type(exc).__name__}: {exc}", 1)
    return BatchRow(source, "ok", 0, target, plan.cost_elastic, plan.cost_inelastic, plan.savings_pct,
                    plan.discomfort_f_h, tuple(getattr(plan, "warnings", ())))


def run_batch(jobs_list, solver="cbc", jobs=None, progress=True, scheduler=None):
    """``jobs_list``: [(source, target)]. Returns (BatchRows of the finished ones in input order,
    interrupted). Ctrl-C cancels what has not started, lets running workbooks finish (their
    files are written atomically) and returns what was done. ``scheduler``: a running Dask
    scheduler's address; the workbooks are then tasks on its workers (docs/fleet.md)."""
    from tqdm import tqdm

    if scheduler:
        from .fleet.engine import run_batch_on_cluster

        return run_batch_on_cluster(jobs_list, solver, scheduler, progress)

    jobs = max(1, min(jobs or os.cpu_count() or 1, len(jobs_list)))
    rows = {}
    interrupted = False
    bar = tqdm(total=len(jobs_list), unit="workbook", disable=None if progress else True)
    try:
        if jobs == 1:
            for source, target in jobs_list:
                rows[source] = optimize_one(source, target, solver)
                bar.update()
        else:
            pool = ProcessPoolExecutor(max_workers=jobs, initializer=_ignore_sigint)
            # At most one workbook per worker is handed to the pool: a submitted task is queued in
            # the pool's call queue, where Ctrl-C can no longer cancel it.
            waiting = list(jobs_list)
            running = {}
            try:
                while waiting or running:
                    while waiting and len(running) < jobs:
                        source, target = waiting.pop(0)
                        running[pool.submit(optimize_one, source, target, solver)] = source
                    done, _ = wait(running, return_when=FIRST_COMPLETED)
                    for future in done:
                        rows[running.pop(future)] = future.result()
                        bar.update()
            except KeyboardInterrupt:
                pool.shutdown(wait=True, cancel_futures=True)
                for future, source in running.items():
                    if future.done() and not future.cancelled() and source not in rows:
                        rows[source] = future.result()
                raise
            pool.shutdown(wait=True)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
    return [rows.get(source) or BatchRow(source, "not started: interrupted by Ctrl-C", 130)
            for source, _ in jobs_list], interrupted


def _ignore_sigint():
    # Ctrl-C goes to the whole process group; the parent decides what stops, the workers finish
    # the workbook they are on (so no output is half-written).
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def format_summary(rows) -> str:
    """A plain-text table: file, status, costs, savings, discomfort."""
    def num(v, fmt):
        return "" if v is None else format(v, fmt)

    table = [("file", "status", "elastic $", "inelastic $", "savings %", "discomfort °F·h")]
    for r in rows:
        state = "ok" if r.exit_code == 0 else ("NOT RUN" if r.exit_code == 130 else "FAILED")
        table.append((Path(r.file).name, state, num(r.cost_elastic, ",.2f"),
                      num(r.cost_inelastic, ",.2f"),
                      # no % against a baseline that costs nothing or earns money
                      "n/a" if r.cost_inelastic is not None and r.cost_inelastic <= 0 else num(r.savings_pct, ".2f"),
                      num(r.discomfort_f_h, ".3f")))
    widths = [max(len(row[i]) for row in table) for i in range(len(table[0]))]
    lines = ["  ".join(cell.ljust(w) if i < 2 else cell.rjust(w) for i, (cell, w) in enumerate(zip(row, widths)))
             for row in table]
    errors = [f"{Path(r.file).name}: {r.status}" for r in rows if r.exit_code not in (0, 130)]
    ok = sum(1 for r in rows if r.exit_code == 0)
    skipped = sum(1 for r in rows if r.exit_code == 130)
    lines.append(f"{ok} of {len(rows)} workbooks optimized" + (f", {skipped} not started" if skipped else ""))
    return "\n".join(lines + errors)


def write_summary_csv(rows, target):
    import csv
    import io

    from .atomic import write_text_atomic

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["file", "status", "output", "cost_elastic", "cost_inelastic", "savings_pct", "discomfort_f_h"])
    for r in rows:
        writer.writerow([r.file, r.status, r.output or "", r.cost_elastic, r.cost_inelastic, r.savings_pct,
                         r.discomfort_f_h])
    write_text_atomic(target, buffer.getvalue())
