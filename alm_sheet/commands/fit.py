"""Sub-command `fit`: identify the room model (ε, γ, β, g) from measured logs."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import InputError


def register(subparsers):
    p = subparsers.add_parser("fit", help="fit the room model (ε, γ, β, g) to a thermostat or logger log")
    p.add_argument("logs", nargs="+", metavar="LOG",
                   help="tidy CSV (timestamp, t_in_f, t_out_f, ac_power_kw or cool_runtime_s), ecobee portal "
                        "export, or an alm-sheet run log with measured room temperatures")
    p.add_argument("--into", metavar="BOOK.xlsx", help="write the model Inputs and a Model sheet into this workbook")
    p.add_argument("-o", "--output", metavar="MODEL.xlsx",
                   help="write to this workbook instead (a copy of --into, or a fresh one from the template)")
    p.add_argument("--rated-kw", type=float, help="the AC's power when running, kW (logs with cooling seconds)")
    p.add_argument("--holdout-days", type=float,
                   help="days at the end of the log held out to score the model (default 7, or a quarter of "
                        "a log shorter than 28 days; 0: score in-sample)")
    p.add_argument("--tz", metavar="ZONE",
                   help="time zone of logs in local time (ecobee), IANA name; default: the workbook's timezone")
    p.set_defaults(func=cmd_fit)


def cmd_fit(args):
    from ..atomic import check_output
    from ..identification.fit import check_zone, fit_logs, format_report

    logs = [Path(p) for p in args.logs]
    book = Path(args.into) if args.into else None
    target = Path(args.output) if args.output else book
    wb = None
    tz = args.tz
    if target is not None:
        from ..workbook import open_workbook

        suffixes = (book.suffix.lower(),) if book is not None and book.suffix.lower() in (".xlsx", ".xlsm") \
            else (".xlsx", ".xlsm")
        check_output(target, inputs=logs + ([book] if book is not None and target != book else []),
                     suffixes=suffixes, what="output workbook")
        if book is not None:
            wb = open_workbook(book)
            if tz is None:
                tz = _workbook_zone(wb) or None
                if tz and any(_is_ecobee(p) for p in logs):
                    print(f"alm-sheet fit: note: the ecobee export's local times are read in {tz}, the workbook's "
                          f"timezone (--tz to change)", file=sys.stderr)
    zone = check_zone(tz)
    report = fit_logs(logs, tz=tz, rated_kw=args.rated_kw, holdout_days=args.holdout_days)
    for note in report.notes:
        print(f"alm-sheet fit: note: {note}", file=sys.stderr)
    print(format_report(report))
    for warning in report.warnings:
        print(f"alm-sheet fit: warning: {warning}", file=sys.stderr)
    if target is None:
        return 0
    from ..identification.sheet import inputs_writable, write_inputs, write_model_sheet
    from ..workbook import build_template, save_workbook

    if wb is None:
        if target.suffix.lower() != ".xlsx":
            raise InputError("a fresh model workbook is an .xlsx; give a name ending in .xlsx (or --into an .xlsm)",
                             where=str(target))
        wb = build_template()
    ok, why = inputs_writable(report)
    note = ""
    if ok:
        write_inputs(wb, report, str(book or target))
    else:
        note = f"The Inputs were not changed: {why}."
        print(f"alm-sheet fit: warning: {note}", file=sys.stderr)
    write_model_sheet(wb, report, zone, note)
    save_workbook(wb, target)
    print(f"wrote {target}")
    return 0


def _is_ecobee(path):
    from ..identification import ecobee

    try:
        with open(path, encoding="utf-8-sig", errors="replace") as fh:
            return ecobee.looks_like(fh.readline().rstrip("\r\n"))
    except OSError:
        return False


def _workbook_zone(wb):
    from ..sheetio import parse_ref

    defn = wb.defined_names.get("timezone")
    ref = parse_ref(defn.attr_text) if defn is not None else None
    if not ref or ref[0] not in wb.sheetnames:
        return ""
    value = wb[ref[0]][f"{ref[1]}{ref[2]}"].value
    return str(value).strip() if value else ""
