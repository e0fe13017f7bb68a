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
    p.add_argument("--rated-kw", type=float,
                   help="the AC's power when running, kW: scales logs with cooling seconds, and is written as the "
                        "workbook's p_max_kw (Pmax) since γ is per kW of this unit")
    p.add_argument("--clear-hourly-gain", action="store_true",
                   help="clear the Hourly sheet's per-hour heat gain cells (heat_gain_hourly_f), which would "
                        "override the fitted constant g (default: leave them and warn)")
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

        if book is not None and args.output and _same_file(book, target):
            raise InputError("-o is the --into workbook itself: give another name, or leave out -o to write the "
                             "workbook in place", where=str(target))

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
    label = str(book or target)
    if ok:
        write_inputs(wb, report, label)
        for line in unit_power_lines(wb, report, args.rated_kw, label):
            print(f"alm-sheet fit: {line}", file=sys.stderr)
        for line in hourly_gain_lines(wb, label, clear=args.clear_hourly_gain):
            print(f"alm-sheet fit: {line}", file=sys.stderr)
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


def _same_file(a, b):
    try:
        return a.resolve() == b.resolve() or (b.exists() and a.samefile(b))
    except OSError:
        return False


def unit_power_lines(wb, report, rated_kw, label):
    """γ is per kW of the unit the log was measured on, so Pmax must be that unit's: with
    ``--rated-kw`` it is written as ``p_max_kw``; without, a warning when the log's power cannot
    come from the workbook's Pmax (above it, or never above half of it)."""
    from ..identification.sheet import cell_of

    sheet, letter, row = cell_of(wb, "p_max_kw", label)
    cell = wb[sheet][f"{letter}{row}"]
    try:
        p_max = float(cell.value)
    except (TypeError, ValueError):
        p_max = None
    if rated_kw is not None:
        cell.value = float(rated_kw)
        was = f" (was {p_max:g} kW)" if p_max is not None else ""
        return [] if p_max == rated_kw else [f"note: p_max_kw set to --rated-kw {rated_kw:g} kW{was}: the fitted γ is "
                                             f"per kW of that unit"]
    import numpy as np

    power = report.hourly.power_kw
    peak = float(np.nanmax(power)) if np.isfinite(power).any() else None
    if p_max is None or peak is None:
        return []
    if peak > 1.05 * p_max:
        return [f"warning: the log's power reaches {peak:.2f} kW (hour mean), above the workbook's Pmax "
                f"p_max_kw {p_max:g} kW ({sheet}!{letter}{row}): set it to the unit's rated power"]
    if peak < 0.5 * p_max:
        return [f"warning: the log's power never exceeds {peak:.2f} kW (hour mean), under half the workbook's Pmax "
                f"p_max_kw {p_max:g} kW ({sheet}!{letter}{row}): is that the unit the model was fitted on? "
                f"(--rated-kw KW sets it)"]
    return []


def hourly_gain_lines(wb, label, clear=False):
    """The fitted g is one constant; filled Hourly ``heat_gain_hourly_f`` cells override it hour
    by hour. Warn naming the cells, or clear them (``--clear-hourly-gain``)."""
    from ..sheetio import parse_ref

    defn = wb.defined_names.get("heat_gain_hourly_f")
    ref = parse_ref(defn.attr_text) if defn is not None else None
    if not ref or ref[0] not in wb.sheetnames:
        return []
    sheet, letter, r1 = ref[0], ref[1], ref[2]
    r2 = ref[4] if len(ref) > 4 and ref[4] else r1
    ws = wb[sheet]
    filled = [r for r in range(r1, min(r2, ws.max_row) + 1) if ws[f"{letter}{r}"].value not in (None, "")]
    if not filled:
        return []
    where = f"{sheet}!{letter}{filled[0]}:{letter}{filled[-1]}"
    if clear:
        for r in filled:
            ws[f"{letter}{r}"].value = None
        return [f"note: cleared {len(filled)} per-hour heat gain cell(s) {where} (heat_gain_hourly_f): the fitted "
                f"constant g now applies to every hour"]
    return [f"warning: {len(filled)} per-hour heat gain cell(s) {where} (heat_gain_hourly_f) override the fitted "
            f"g in those hours; clear them (--clear-hourly-gain) unless they were made for this model"]
