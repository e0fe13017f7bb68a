"""Sub-commands `new`, `optimize` and `report`."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import InfeasibleError, InputError
from ..solvers import SOLVERS


def register(subparsers):
    p = subparsers.add_parser("new", help="write a fresh workbook from the template")
    p.add_argument("path", help="the workbook to create: .xlsx, .xlsm (Excel buttons) or .ods (Calc buttons)")
    p.add_argument("--force", action="store_true", help="overwrite an existing file")
    p.add_argument("--xlsm", action="store_true", help="macro-enabled workbook with the buttons (name ends in .xlsm)")
    p.set_defaults(func=cmd_new)

    p = subparsers.add_parser("optimize", help="optimize one or many workbooks and write the results into them")
    p.add_argument("paths", nargs="+", help="workbooks (.xlsx/.xlsm)")
    p.add_argument("-o", "--output", help="write the result to this file instead of into the input (one input)")
    p.add_argument("--out-dir", help="write each result into this folder (same file names)")
    p.add_argument("--jobs", type=int, default=None, help="parallel workers for many workbooks (default: cores)")
    p.add_argument("--solver", choices=("auto",) + SOLVERS, default="cbc",
                   help="LP/MILP solver: cbc (PuLP's CBC, default), highs, or auto (HiGHS for LPs, CBC for "
                        "part-load MILPs)")
    p.add_argument("--summary-csv", help="also write the batch summary table as CSV")
    p.add_argument("--scheduler", metavar="tcp://HOST:8786",
                   help="run the workbooks on this Dask scheduler's workers (files at the same path on every worker)")
    p.set_defaults(func=cmd_optimize)

    p = subparsers.add_parser("report", help="one-page PNG/PDF report of a workbook's plan")
    p.add_argument("path", help="the workbook")
    p.add_argument("-o", "--output", help="report file (.png or .pdf); default: next to the workbook")
    p.add_argument("--format", choices=("png", "pdf"), help="report format (default: from -o, else png)")
    p.add_argument("--solver", choices=("auto",) + SOLVERS, default="cbc",
                   help="solver (cbc, highs or auto) for a plan made for the report, used only when the workbook has no current "
                        "plan (default: cbc)")
    p.set_defaults(func=cmd_report)


def cmd_new(args):
    from ..workbook import new_workbook

    if args.xlsm or args.path.lower().endswith(".xlsm"):
        from ..xlsm import write_xlsm

        write_xlsm(args.path, overwrite=args.force)
    elif args.path.lower().endswith(".ods"):
        _copy_ods_template(Path(args.path), args.force)
    else:
        new_workbook(args.path, overwrite=args.force)
    print(f"wrote {args.path}")
    return 0


def _copy_ods_template(target, overwrite):
    """The Calc template with its buttons (built by 'alm-sheet build-ods' from the core template)."""
    from ..atomic import write_bytes_atomic
    from .spreadsheet import DEFAULT_ODS

    if target.exists() and not overwrite:
        raise InputError("already exists; use --force to overwrite it", where=str(target))
    if not DEFAULT_ODS.exists():
        raise InputError("the Calc template is missing; run 'alm-sheet build-ods' in a checkout", where=str(DEFAULT_ODS))
    write_bytes_atomic(target, DEFAULT_ODS.read_bytes())


WORKBOOK_SUFFIXES = (".xlsx", ".xlsm")


def _targets(args):
    from ..atomic import check_output, refuse_in_place_copy
    from ..workbook import open_workbook

    paths = [Path(p) for p in args.paths]
    if args.output and len(paths) > 1:
        raise InputError("-o/--output takes one input workbook; use --out-dir for many")
    if args.output and args.out_dir:
        raise InputError("give either -o/--output or --out-dir, not both")
    if args.jobs is not None and args.jobs < 1:
        raise InputError(f"--jobs must be 1 or more, got {args.jobs}")
    seen = {}
    for p in paths:
        key = p.resolve()
        if key in seen:
            raise InputError(f"is listed twice (also as {seen[key]})", where=str(p))
        seen[key] = p
    if args.output:
        pairs = [(paths[0], Path(args.output))]
    elif args.out_dir:
        out_dir = Path(args.out_dir)
        names = [p.name for p in paths]
        dupes = {n for n in names if names.count(n) > 1}
        if dupes:
            raise InputError(f"several inputs are named {sorted(dupes)[0]}; they would overwrite each other in "
                             f"{out_dir}")
        pairs = [(p, out_dir / p.name) for p in paths]
    else:
        pairs = [(p, p) for p in paths]
    for source, target in pairs:
        if args.output or args.out_dir:
            refuse_in_place_copy(source, target, "-o" if args.output else "--out-dir")
        if source.suffix.lower() not in WORKBOOK_SUFFIXES:
            open_workbook(source)  # says what the file is (a Calc .ods, not a workbook, missing, ...)
        # Same kind of file as the input: an .xlsm's VBA project cannot live in an .xlsx.
        suffix = source.suffix.lower() if source.suffix.lower() in WORKBOOK_SUFFIXES else None
        check_output(target, inputs=[p for p in paths if p != source],
                     suffixes=(suffix,) if suffix else WORKBOOK_SUFFIXES, what="output workbook")
    if args.summary_csv:
        check_output(args.summary_csv, inputs=paths + [t for _, t in pairs], suffixes=(".csv",),
                     what="summary CSV")
    return [(str(s), str(t)) for s, t in pairs]


def cmd_optimize(args):
    from ..batch import format_summary, optimize_one, run_batch, write_summary_csv

    targets = _targets(args)
    if len(targets) == 1 and not args.summary_csv and not args.scheduler:
        row = optimize_one(targets[0][0], targets[0][1], args.solver)
        for warning in row.warnings:
            print(f"alm-sheet: warning: {warning}", file=sys.stderr)
        if row.exit_code:
            print(f"alm-sheet: {row.status}", file=sys.stderr)
            return row.exit_code
        from ..money import money, savings_text

        savings = f"{row.savings_pct:.2f} %" if row.cost_inelastic > 0 else \
            savings_text(row.cost_inelastic, row.cost_elastic)
        print(f"{row.file}: elastic {money(row.cost_elastic)}, inelastic {money(row.cost_inelastic)}, "
              f"savings {savings}, discomfort {row.discomfort_f_h:.3f} °F·h -> {row.output}")
        return 0
    rows, interrupted = run_batch(targets, solver=args.solver, jobs=args.jobs, scheduler=args.scheduler)
    print(format_summary(rows))
    for row in rows:
        for warning in row.warnings:
            print(f"alm-sheet: warning: {warning}", file=sys.stderr)
    if args.summary_csv:
        write_summary_csv(rows, args.summary_csv)
    if interrupted:
        print("alm-sheet: interrupted; the table lists what was done", file=sys.stderr)
        return 130
    return max((r.exit_code for r in rows), default=0)


def cmd_report(args):
    from ..report import render_report
    from ..workbook import read_workbook

    from ..atomic import check_output

    source = Path(args.path)
    fmt = args.format or (Path(args.output).suffix.lstrip(".").lower() if args.output else "png")
    if fmt not in ("png", "pdf"):
        raise InputError(f"the report is a .png or .pdf, not .{fmt}", where=args.output)
    target = Path(args.output) if args.output else source.with_suffix(f".report.{fmt}")
    check_output(target, inputs=[source], suffixes=(f".{fmt}",), what="report")
    from ..stored_plan import read_stored_plan, stored_plan_status
    from ..workbook import _store

    store = _store(source)
    settings, hourly, info = read_workbook(source)
    why, shown = stored_plan_status(store, settings.price_factor)
    title = f"alm-sheet report: {source.name}" + (f" ({info['location']})" if info.get("location") else "")
    if why is None:
        plan = read_stored_plan(store, settings, hourly)  # what the Results say, not a new solve
    else:
        from .. import plan as planning

        try:
            plan = planning.make_plan(settings, hourly, args.solver)
        except InfeasibleError as exc:
            raise InfeasibleError(f"{source}: {exc}") from None
        title += "\nnot the workbook's Results: a plan made for this report (run 'alm-sheet optimize')"
        why = why.removeprefix("stale:").split("; run 'alm-sheet", 1)[0].strip()
        from ..money import money

        costs = f"the Results show {shown}, this report shows {money(plan.cost_elastic)} from" if shown else \
            "the report shows"
        print(f"alm-sheet: note: {source}: {why}: {costs} a plan made for it, not in the workbook (run "
              f"'alm-sheet optimize' to update the workbook)", file=sys.stderr)
    render_report(plan, hourly.hour_start, title, target, fmt,
                  model=settings.model_text(per_hour_gain=hourly.heat_gain_f is not None))
    print(f"wrote {target}")
    return 0
