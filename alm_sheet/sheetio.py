"""Read the inputs from, and write a plan into, a workbook through its defined names.

The logic here works on a *cell store* (anything with the small interface of
:class:`CellStore`), so the openpyxl path (:mod:`alm_sheet.workbook`), the xlwings path and the
LibreOffice path share it and differ only in how a cell is read or written.
"""

from __future__ import annotations

import datetime as dt
import math
import re
from typing import Protocol, Sequence
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

import numpy as np

from . import contract as C
from .errors import InputError
from .plan import Plan
from .settings import DEFAULTED_FIELDS, MAX_HOURS, HourlyInputs, Settings, expand_comfort, expand_heat_gain, validate_hourly

_REF = re.compile(r"^(?:'?(?P<sheet>[^'!]+)'?!)?\$?(?P<c1>[A-Z]{1,3})\$?(?P<r1>\d+)(?::\$?(?P<c2>[A-Z]{1,3})\$?(?P<r2>\d+))?$")


SPREADSHEET_ERRORS = {"#NUM!", "#DIV/0!", "#VALUE!", "#REF!", "#NAME?", "#N/A", "#NULL!", "#GETTING_DATA"}


class CellStore(Protocol):
    label: str  # file name, for messages

    def name_ref(self, name: str) -> str | None: ...  # "Sheet!$B$4" or None when undefined
    def has_sheet(self, sheet: str) -> bool: ...
    def read_column(self, sheet: str, letter: str, first_row: int, last_row: int) -> list: ...
    def last_used_row(self, sheet: str) -> int: ...
    def write_column(self, sheet: str, letter: str, first_row: int, values: Sequence, number_format: str | None = None,
                     formula: bool = False) -> None: ...
    def clear(self, sheet: str, letters: Sequence[str], first_row: int, last_row: int) -> None: ...
    def set_name(self, name: str, ref: str) -> None: ...
    def add_sheet(self, sheet: str) -> None: ...  # create it, or empty it when it exists


def col_index(letters: str) -> int:
    n = 0
    for ch in letters:
        n = n * 26 + (ord(ch) - 64)
    return n


def col_letter(index: int) -> str:
    out = ""
    while index:
        index, rem = divmod(index - 1, 26)
        out = chr(65 + rem) + out
    return out


def parse_ref(ref: str):
    """'Inputs!$B$4:$B$9' -> ('Inputs', 'B', 4, 'B', 9)."""
    m = _REF.match(ref.strip().lstrip("="))
    if not m:
        return None
    c1, r1 = m["c1"], int(m["r1"])
    c2, r2 = (m["c2"], int(m["r2"])) if m["c2"] else (c1, r1)
    return m["sheet"], c1, r1, c2, r2


def _resolve(store: CellStore, name: str, required: bool = True):
    ref = store.name_ref(name)
    if ref is None:
        if required:
            raise InputError(f"defined name '{name}' is missing (is this an alm-sheet workbook? "
                             f"'alm-sheet new' writes one)", where=store.label)
        return None
    parsed = parse_ref(ref)
    if parsed is None or parsed[0] is None:
        raise InputError(f"defined name '{name}' does not point at cells ({ref})", where=store.label)
    sheet, c1, r1, c2, r2 = parsed
    if not store.has_sheet(sheet):
        raise InputError(f"sheet '{sheet}' is missing (defined name '{name}' points at it)", where=store.label)
    if c1 != c2:
        raise InputError(f"defined name '{name}' must be one cell or one column ({ref})", where=store.label)
    return sheet, c1, r1, r2


def _cell(store, sheet, letter, row, name=None):
    base = f"{store.label}: {sheet}!{letter}{row}"
    return f"{base} ({name})" if name else base


def _number(store, value, sheet, letter, row, name, allow_empty=False):
    if value is None or (isinstance(value, str) and not value.strip()):
        merged = getattr(store, "merged_range", None)
        merged = merged(sheet, letter, row) if merged is not None else None
        if merged:
            raise InputError(f"is part of the merged cells {merged}, whose value only the first cell keeps: "
                             f"unmerge them and type a number here", _cell(store, sheet, letter, row, name))
        if allow_empty:
            return None
        raise InputError("is empty, a number is needed", _cell(store, sheet, letter, row, name))
    if isinstance(value, str) and value.strip().upper() in SPREADSHEET_ERRORS:
        raise InputError(f"holds the error value {value.strip()}, a number is needed",
                         _cell(store, sheet, letter, row, name))
    if isinstance(value, str) and value.strip().lower() in ("nan", "inf", "-inf", "+inf", "infinity", "-infinity"):
        raise InputError(f"holds {value.strip()!r}, a finite number is needed", _cell(store, sheet, letter, row, name))
    if isinstance(value, bool):
        raise InputError(f"holds {str(value).upper()} (a true/false value), a number is needed",
                         _cell(store, sheet, letter, row, name))
    if isinstance(value, (dt.datetime, dt.date, dt.time)):
        raise InputError(f"holds the date/time {value}, a number is needed (check the cell format)",
                         _cell(store, sheet, letter, row, name))
    if not isinstance(value, (int, float)):
        raise InputError(f"holds text {str(value)[:40]!r}, a number is needed", _cell(store, sheet, letter, row, name))
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"holds {value}, a finite number is needed", _cell(store, sheet, letter, row, name))
    return value


def read_settings(store: CellStore):
    """Settings plus the informational text inputs (timezone, location)."""
    values, where = {}, {}
    for scalar in C.SCALARS:
        required = scalar.name not in C.OPTIONAL_SCALARS
        resolved = _resolve(store, scalar.name, required=required)
        if resolved is None:
            values[scalar.name] = scalar.default
            continue
        sheet, letter, r1, r2 = resolved
        where[scalar.name] = _cell(store, sheet, letter, r1, scalar.name)
        if scalar.name in ("comfort_min_f", "comfort_max_f") and r2 > r1:
            values[scalar.name] = ("per-hour", sheet, letter, r1, r2)
            continue
        raw = store.read_column(sheet, letter, r1, r1)[0]
        if scalar.kind == "text":
            text = "" if raw is None else str(raw).strip()
            # An empty time zone is no time zone (hours step by one wall-clock hour), not Chicago's.
            values[scalar.name] = text if scalar.name == "timezone" else (text or scalar.default)
            if scalar.name == "board_output":
                values[scalar.name] = values[scalar.name].lower()
        else:
            values[scalar.name] = _number(store, raw, sheet, letter, r1, scalar.name,
                                          allow_empty=scalar.kind == "optional")
    per_hour = {k: values[k] for k in ("comfort_min_f", "comfort_max_f") if isinstance(values[k], tuple)}
    for k in per_hour:
        values[k] = C.SCALAR_BY_NAME[k].default
    settings_kwargs = {k: values[k] for k in C.SETTINGS_FIELDS}
    settings = Settings(**settings_kwargs).validate(lambda name: where.get(name, name))
    return settings, values["timezone"], values["location"], per_hour


EXCEL_SERIAL_EPOCH = dt.datetime(1899, 12, 31)  # serial 1 = 1900-01-01 (below Excel's leap-year bug)


def hour_value(value):
    """An hour-start cell as the planner sees it: a naive datetime, or an hour number (float).

    Hour numbers typed into a date-formatted cell arrive as dates in January 1900 (serial n) or,
    for 0, as the time 00:00: they get their number back. Anything else is returned as it is.
    An hour number h means the hour that starts at h mod 24 o'clock (see docs/hours.md).
    """
    if isinstance(value, dt.time) and value == dt.time(0, 0):
        return 0.0
    if isinstance(value, dt.datetime) and value < dt.datetime(1900, 3, 1):
        serial = (value - EXCEL_SERIAL_EPOCH) / dt.timedelta(days=1)
        if serial == int(serial):
            return float(serial)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    return value


def hour_of_day(value) -> int | None:
    """Hour of day (0..23) of an hour start: a datetime's hour, or an hour number h mod 24."""
    value = hour_value(value)
    if isinstance(value, dt.datetime):
        return value.hour
    if isinstance(value, float) and math.isfinite(value):
        return int(value) % 24
    return None


def hour_cells(hours) -> tuple[list, str]:
    """(values, number format) to write an hour-start column: date-times as dates, hour numbers
    as plain whole numbers (a date format would show 24 as 1900-01-24)."""
    if hours and not isinstance(hours[0], dt.datetime):
        return [int(h) if float(h).is_integer() else float(h) for h in hours], "General"
    return list(hours), "yyyy-mm-dd hh:mm"


def _hour_value(store, value, sheet, letter, row):
    if isinstance(value, (dt.time, dt.datetime)) or (isinstance(value, (int, float)) and not isinstance(value, bool)):
        value = hour_value(value)
    if isinstance(value, dt.datetime):
        return value.replace(tzinfo=None) if value.tzinfo else value
    if isinstance(value, dt.date):
        return dt.datetime(value.year, value.month, value.day)
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
        return float(value)
    raise InputError(f"holds {str(value)[:40]!r}; an hour start (date-time or hour number) is needed",
                     _cell(store, sheet, letter, row, "hour_start"))


def _serial_hint(value):
    """': 45153.25 looks like an Excel date serial (2023-08-15 06:00) ...' for a number from 20000 to
    80000 (1954 to 2119 as a date: no table counts hours that far), else ''."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 20000 <= value < 80000:
        return ""
    when = dt.datetime(1899, 12, 30) + dt.timedelta(days=float(value), seconds=30)  # rounded to the minute
    return (f": {value:.10g} looks like an Excel date serial ({when:%Y-%m-%d %H:%M}); format the cell as a "
            f"date-time (yyyy-mm-dd hh:mm)")


def check_hour_steps(store, hours, sheet, letter, first_row, timezone):
    """Hours must follow each other by one hour (one clock hour in real time across DST)."""
    if not hours:
        return
    if isinstance(hours[0], dt.datetime) and not timezone:
        for k in range(1, len(hours)):
            if not isinstance(hours[k], dt.datetime) or hours[k] - hours[k - 1] != dt.timedelta(hours=1):
                raise InputError(f"hour start {hours[k]} does not follow {hours[k - 1]} by one hour (with no "
                                 f"'timezone' set, DST days cannot be told apart: fill it in)",
                                 _cell(store, sheet, letter, first_row + k, "hour_start"))
    elif isinstance(hours[0], dt.datetime):
        try:
            zone = ZoneInfo(timezone)
        except (ZoneInfoNotFoundError, ValueError):
            ref = parse_ref(store.name_ref("timezone") or "")
            where = _cell(store, ref[0], ref[1], ref[2], "timezone") if ref else f"{store.label}: timezone"
            raise InputError(f"time zone {timezone!r} is not known (use an IANA name like America/Chicago)",
                             where=where) from None
        previous_utc = None
        for k, h in enumerate(hours):
            if not isinstance(h, dt.datetime):
                raise InputError("mixes date-times and hour numbers" + _serial_hint(h),
                                 _cell(store, sheet, letter, first_row + k))
            # A repeated wall-clock hour (DST fall-back) is the second occurrence: fold=1.
            fold = 1 if k and h == hours[k - 1] else 0
            aware = h.replace(tzinfo=zone, fold=fold)
            utc = aware.astimezone(dt.timezone.utc)
            if utc.astimezone(zone).replace(tzinfo=None) != h:  # skipped by the spring-forward change
                raise InputError(f"hour start {h:%Y-%m-%d %H:%M} does not exist in {timezone} (the clocks skip it)",
                                 _cell(store, sheet, letter, first_row + k, "hour_start"))
            if previous_utc is not None and utc - previous_utc != dt.timedelta(hours=1):
                raise InputError(
                    f"hour start {h:%Y-%m-%d %H:%M} does not follow {hours[k - 1]:%Y-%m-%d %H:%M} by one hour "
                    f"(missing or repeated hours?)", _cell(store, sheet, letter, first_row + k, "hour_start"))
            previous_utc = utc
    else:
        for k in range(1, len(hours)):
            if not isinstance(hours[k], float) or hours[k] - hours[k - 1] != 1:
                hint = ""
                if isinstance(hours[k], float) and 20000 < hours[k - 1] < 80000 and \
                        abs((hours[k] - hours[k - 1]) * 24 - 1) < 1e-6:
                    from openpyxl.utils.datetime import from_excel

                    hint = (f": these look like Excel date serials ({hours[k]:.5g} = "
                            f"{from_excel(hours[k]):%Y-%m-%d %H:%M}); format the column as dates "
                            f"(yyyy-mm-dd hh:mm)")
                raise InputError(f"hour {hours[k]!r} does not follow {hours[k - 1]!r} by one hour{hint}",
                                 _cell(store, sheet, letter, first_row + k, "hour_start"))


def read_inputs(store: CellStore):
    """Read and validate everything the planner needs.

    Returns (settings, hourly, info) where info has 'timezone' and 'location'.
    """
    settings, timezone, location, per_hour = read_settings(store)

    columns = {}
    for col in C.HOURLY_COLUMNS:
        resolved = _resolve(store, col.name, required=col.required)
        if resolved is not None:
            columns[col.name] = resolved

    sheet, letter, first, last = columns["hour_start"]
    capacity = last - first + 1
    used = store.last_used_row(sheet)
    raw = {name: store.read_column(s, l, r1, min(r2, max(used, r1))) for name, (s, l, r1, r2) in columns.items()}

    def filled(v):
        return v is not None and not (isinstance(v, str) and not v.strip())

    n = 0
    for name in ("hour_start", "price_da_per_mwh", "t_out_f"):
        vals = raw[name]
        for k in range(len(vals) - 1, -1, -1):
            if filled(vals[k]):
                n = max(n, k + 1)
                break
    if used > last and any(filled(v) for v in store.read_column(sheet, letter, last + 1, used)):
        raise InputError(f"more than {min(capacity, MAX_HOURS)} hourly rows: the table ends at row {last}",
                         _cell(store, sheet, letter, last + 1, "hour_start"))
    if n == 0:
        s, l, r1, _ = columns["price_da_per_mwh"]
        raise InputError("the hourly table is empty: no hours with a price and temperature",
                         _cell(store, s, l, r1, "price_da_per_mwh"))

    def column_values(name, allow_empty):
        s, l, r1, _ = columns[name]
        vals = (raw[name] + [None] * n)[:n]
        return [_number(store, v, s, l, r1 + k, name, allow_empty=allow_empty) for k, v in enumerate(vals)]

    hours_raw = (raw["hour_start"] + [None] * n)[:n]
    hours = []
    for k, v in enumerate(hours_raw):
        if not filled(v):
            raise InputError("hour start is empty in the middle of the table",
                             _cell(store, sheet, letter, first + k, "hour_start"))
        hours.append(_hour_value(store, v, sheet, letter, first + k))
    check_hour_steps(store, hours, sheet, letter, first, timezone)

    price_da = np.array(column_values("price_da_per_mwh", False))
    t_out = np.array(column_values("t_out_f", False))
    price_rt = None
    if "price_rt_per_mwh" in columns and any(filled(v) for v in raw["price_rt_per_mwh"][:n]):
        price_rt = np.array([np.nan if v is None else v for v in column_values("price_rt_per_mwh", True)])

    def optional_column(name):
        if name not in columns:
            return None
        return np.array([np.nan if v is None else v for v in column_values(name, True)])

    # Empty cells (or a workbook without the column) use the constant heat_gain_f.
    heat_gain = expand_heat_gain(settings, n, optional_column("heat_gain_hourly_f"))
    cmin_hourly = optional_column("comfort_min_hourly_f")
    cmax_hourly = optional_column("comfort_max_hourly_f")
    # comfort_min_f / comfort_max_f may themselves name one cell per hour.
    for key, target in (("comfort_min_f", "min"), ("comfort_max_f", "max")):
        if key in per_hour:
            _, s, l, r1, r2 = per_hour[key]
            vals = (store.read_column(s, l, r1, r2) + [None] * n)[:n]
            arr = np.array([_number(store, v, s, l, r1 + k, key) for k, v in enumerate(vals)])
            if target == "min":
                cmin_hourly = arr if cmin_hourly is None else np.where(np.isnan(cmin_hourly), arr, cmin_hourly)
            else:
                cmax_hourly = arr if cmax_hourly is None else np.where(np.isnan(cmax_hourly), arr, cmax_hourly)
    lo, hi = expand_comfort(settings, n, cmin_hourly, cmax_hourly)

    hourly = HourlyInputs(hours, price_da, t_out, lo, hi, price_rt, heat_gain_f=heat_gain)

    def where_hour(name, k):
        if name == "comfort_min_f" and (cmin_hourly is None or np.isnan(cmin_hourly[k])) and \
                cmax_hourly is not None and not np.isnan(cmax_hourly[k]) and "comfort_max_hourly_f" in columns:
            name = "comfort_max_f"  # the per-hour cell the user typed, not the empty one beside it
        ref = columns.get(name) or columns.get(f"{name.replace('_f', '')}_hourly_f") or columns["price_da_per_mwh"]
        s, l, r1, _ = ref
        return _cell(store, s, l, r1 + k, name)

    validate_hourly(hourly, where_hour)
    return settings, hourly, {"timezone": timezone, "location": location}


def write_hourly_columns(store: CellStore, columns: dict, validate: bool = True):
    """Replace hourly input columns (contract names -> equal-length lists) and validate the result.

    Rows beyond the new length are cleared; NaN and numpy scalars become plain cells. Raises
    InputError (and the caller then saves nothing) when the table would not read back.
    ``validate=False`` skips that check (and returns None), for a caller that deliberately
    leaves cells for the user to fill (``fetch --into`` clearing temperatures of other hours).
    """
    lengths = {name: len(values) for name, values in columns.items()}
    if len(set(lengths.values())) != 1:
        raise InputError(f"columns have different lengths: {lengths}", where=store.label)
    n = next(iter(lengths.values()))
    if n > MAX_HOURS:
        raise InputError(f"{n} hours is over the limit of {MAX_HOURS}", where=store.label)
    for name, values in columns.items():
        if name not in C.HOURLY_BY_NAME:
            raise InputError(f"'{name}' is not an hourly input name", where=store.label)
        ref = store.name_ref(name)
        parsed = parse_ref(ref) if ref else None
        if parsed is None:
            raise InputError(f"defined name '{name}' is missing", where=store.label)
        sheet, letter, r1, _, r2 = parsed
        store.clear(sheet, [letter], r1, r2)
        cleaned = [v.item() if isinstance(v, np.generic) else v for v in values]
        cleaned = [None if isinstance(v, float) and math.isnan(v) else v for v in cleaned]
        store.write_column(sheet, letter, r1, cleaned, "yyyy-mm-dd hh:mm" if name == "hour_start" else "0.00")
    return read_inputs(store) if validate else None


def inputs_digest(settings: Settings, hourly: HourlyInputs) -> str:
    """A short fingerprint of everything a plan depends on (settings and the hourly table).

    Numbers are taken to 10 significant digits and hours to the minute, so a workbook saved by a
    spreadsheet app (15 digits, serial date-times) keeps its digest.
    """
    import hashlib

    def text(v):
        if isinstance(v, dt.datetime):
            return f"{v:%Y-%m-%dT%H:%M}"
        if isinstance(v, (float, int, np.floating, np.integer)) and not isinstance(v, bool):
            return "nan" if not math.isfinite(float(v)) else f"{float(v):.10g}"
        return str(v)

    from dataclasses import fields

    # β and g at the paper's values and the board's factory actuation are left out, so a workbook
    # optimized before they existed keeps its digest (and stays "current" for push).
    parts = [text(getattr(settings, f.name)) for f in fields(settings)
             if not (f.name in DEFAULTED_FIELDS and getattr(settings, f.name) == f.default)]
    for column in (hourly.hour_start, hourly.price_da, hourly.t_out_f, hourly.comfort_min_f, hourly.comfort_max_f):
        parts.append(",".join(text(v) for v in column))
    if hourly.heat_gain_f is not None:
        parts.append("g:" + ",".join(text(v) for v in hourly.heat_gain_f))
    return hashlib.sha256("|".join(parts).encode()).hexdigest()[:16]


def plan_store(store: CellStore, solver: str = "cbc", now: dt.datetime | None = None) -> Plan:
    """Read the inputs, plan, write the Results: what Optimize does, on any cell store."""
    from .errors import InfeasibleError
    from .plan import make_plan

    settings, hourly, _info = read_inputs(store)
    try:
        plan = make_plan(settings, hourly, solver)
    except InfeasibleError as exc:
        raise InfeasibleError(f"{store.label}: {exc}") from None
    _show_hour_numbers(store, hourly.hour_start)
    plan.warnings = input_warnings(store, hourly)
    stamp = (now or dt.datetime.now()).strftime("%Y-%m-%d %H:%M:%S")
    write_plan(store, plan, hourly, stamp, digest=inputs_digest(settings, hourly))
    plan.warnings = list(getattr(plan, "warnings", ())) + indoor_celsius_warnings(store, settings, hourly)
    return plan


def input_warnings(store: CellStore, hourly: HourlyInputs) -> list:
    """Inputs that read but look wrong (the plan is still made): outdoor temperatures in °C."""
    t_out = np.asarray(hourly.t_out_f, dtype=float)
    out = []
    if t_out.size and t_out.max() < 50 and -30 <= np.median(t_out) <= 40 and \
            np.median(hourly.comfort_min_f) > t_out.max() + 15:
        ref = store.name_ref("t_out_f") or "t_out_f"
        out.append(f"{store.label}: the outdoor temperatures ({ref.replace('$', '')}, t_out_f) run "
                   f"{t_out.min():g} to {t_out.max():g}: °C rather than °F? (°F = °C × 1.8 + 32)")
    return out


def _show_hour_numbers(store: CellStore, hours):
    """Hour numbers typed into the template's date-formatted cells show as 1899-12-30 00:00,
    1900-01-01 00:00, ...: give those cells a number format (same values, so the same plan)."""
    if not hours or isinstance(hours[0], dt.datetime):
        return
    sheet, letter, r1, _ = _resolve(store, "hour_start")
    raw = store.read_column(sheet, letter, r1, r1 + len(hours) - 1)
    if any(isinstance(v, (dt.datetime, dt.time)) for v in raw):
        values, fmt = hour_cells(hours)
        store.write_column(sheet, letter, r1, values, fmt)


def plan_is_current(store: CellStore) -> str | None:
    """None when the Results plan was made from the workbook's present inputs, else why not."""
    if store.name_ref("inputs_digest") is None:
        return None  # written before digests existed: the hours/prices check has to do
    stored = read_output_column(store, "inputs_digest")[0]
    settings, hourly, _info = read_inputs(store)
    if stored != inputs_digest(settings, hourly):
        return "the inputs changed since the plan was made (settings or the hourly table)"
    return None


def safe_text(value) -> str:
    """Text to store in a cell; the cell writers store it as a string, never as a formula."""
    return "" if value is None else str(value)


def write_plan(store: CellStore, plan: Plan, hourly: HourlyInputs, solved_at: str, previous_hours: int | None = None,
               digest: str | None = None):
    """Write the Results table, the summary cells and the output names for ``plan``
    (``digest``: :func:`inputs_digest` of the inputs it was made from)."""
    n = plan.n_hours
    first = C.RESULTS_FIRST_ROW
    sheet = C.RESULTS_SHEET
    letters = [o.letter for o in C.RESULT_COLUMNS]
    stale_last = first + max(previous_hours or 0, n) - 1
    old = store.name_ref("power_elastic_kw")
    if old and (parsed := parse_ref(old)):
        stale_last = max(stale_last, parsed[4])
    store.clear(sheet, letters, first, stale_last)

    price_in_unit = list(np.asarray(hourly.price_da, dtype=float))
    hours, hour_format = hour_cells(list(hourly.hour_start))
    columns = {
        "result_hour_start": hours,
        "result_price": price_in_unit,
        "power_elastic_kw": plan.power_elastic_kw.tolist(),
        "temp_elastic_f": plan.temp_elastic_f.tolist(),
        "level_elastic": [int(v) for v in plan.level_elastic],
        "power_inelastic_kw": plan.power_inelastic_kw.tolist(),
        "temp_inelastic_f": plan.temp_inelastic_f.tolist(),
        "result_comfort_min_f": plan.comfort_min_f.tolist(),
        "result_comfort_max_f": plan.comfort_max_f.tolist(),
        "discomfort_elastic_hour": plan.discomfort_elastic_hour.tolist(),
        "comfort_note": [safe_text(t) for t in plan.notes],
    }
    board = plan.energy_board_hour is not None
    if board:
        columns.update({"energy_board_hour": plan.energy_board_hour.tolist(),
                        "temp_board_f": plan.temp_board_f.tolist(),
                        "discomfort_board_hour": plan.discomfort_board_hour.tolist()})
        for out in C.RESULT_COLUMNS:  # a workbook from before the board columns has no headers for them
            if out.name.endswith(("board_hour", "board_f")):
                store.write_column(sheet, out.letter, C.RESULTS_HEADER_ROW, [out.header])
    for out in C.RESULT_COLUMNS:
        if out.name in columns:
            fmt = hour_format if out.name == "result_hour_start" else out.number_format
            store.write_column(sheet, out.letter, first, columns[out.name], fmt)
    power_el = C.RESULT_BY_NAME["power_elastic_kw"].letter
    power_in = C.RESULT_BY_NAME["power_inelastic_kw"].letter
    costs = [("cost_elastic_hour", power_el), ("cost_inelastic_hour", power_in)]
    if board:  # kWh in one hour = average kW
        costs.append(("cost_board_hour", C.RESULT_BY_NAME["energy_board_hour"].letter))
    for name, power_letter in costs:
        out = C.RESULT_BY_NAME[name]
        store.write_column(sheet, out.letter, first,
                           [C.hour_cost_formula(first + k, power_letter) for k in range(n)],
                           out.number_format, formula=True)

    formulas = C.summary_formulas(n)
    values = {
        "discomfort_inelastic_f_h": plan.discomfort_inelastic_f_h,
        "solver_status": plan.solver_status,
        "solver_name": plan.solver,
        "solved_at": solved_at,
        "n_hours": n,
        "inputs_digest": digest or "",
    }
    for label, unit, row in ((label, unit, C.SUMMARY_ROW[name]) for name, label, unit in C.SUMMARY):
        # Labels and units of this version (an older, longer unit would run under the charts).
        if store.read_column(sheet, "C", row, row)[0] != (unit or None):
            store.write_column(sheet, "A", row, [label])
            store.write_column(sheet, "C", row, [unit])
    for name, row in C.SUMMARY_ROW.items():
        if name in formulas:
            fmt = "0.000##" if name == "price_to_dollars" else "0.00"
            store.write_column(sheet, "B", row, [formulas[name]], fmt, formula=True)
        else:
            value = values[name]
            store.write_column(sheet, "B", row, [safe_text(value) if isinstance(value, str) else value],
                               "0.000" if isinstance(value, float) else None)
        store.set_name(name, C.summary_ref(name))
    if board:
        label_l, value_l, unit_l = C.BOARD_SUMMARY_LETTERS
        for name, label, unit in C.BOARD_SUMMARY:
            row = C.BOARD_SUMMARY_ROW[name]
            store.write_column(sheet, label_l, row, [label])
            store.write_column(sheet, unit_l, row, [unit or None])
            if name in formulas:
                store.write_column(sheet, value_l, row, [formulas[name]], "0.00", formula=True)
            else:
                store.write_column(sheet, value_l, row, [safe_text(plan.board_actuation)])
            store.set_name(name, C.summary_ref(name))
    for out in C.RESULT_COLUMNS:
        if board or not out.name.endswith(("board_hour", "board_f")):
            store.set_name(out.name, C.result_ref(out.name, n))


def read_output_column(store: CellStore, name: str) -> list:
    """Values of an output vector (e.g. level_elastic) of a workbook that was optimized."""
    resolved = _resolve(store, name, required=False)
    if resolved is None:
        raise InputError(f"has no '{name}' results yet: run 'alm-sheet optimize' on it first", where=store.label)
    sheet, letter, r1, r2 = resolved
    return store.read_column(sheet, letter, r1, r2)


# Indoor temperatures in this band are comfortable in °C and impossible in °F.
CELSIUS_INDOOR = (5.0, 40.0)


def indoor_celsius_warnings(store: CellStore, settings: Settings, hourly: HourlyInputs) -> list:
    """A warning naming the indoor temperatures (comfort limits, set point, T(0), per-hour comfort
    cells) that look like °C, e.g. comfort_min_f = 21: the model works in °F."""
    def ref(name, k=0):
        parsed = parse_ref(store.name_ref(name) or "")
        return f"{parsed[0]}!{parsed[1]}{parsed[2] + k}" if parsed else name

    def celsius(value):
        return CELSIUS_INDOOR[0] <= value <= CELSIUS_INDOOR[1]

    found = [(f"{ref(name)} ({name})", getattr(settings, name))
             for name in ("comfort_min_f", "comfort_max_f", "t_set_f", "t_initial_f")
             if celsius(getattr(settings, name)) and store.name_ref(name)]
    for name, column, constant in (("comfort_min_hourly_f", hourly.comfort_min_f, settings.comfort_min_f),
                                   ("comfort_max_hourly_f", hourly.comfort_max_f, settings.comfort_max_f)):
        typed = [k for k, v in enumerate(np.asarray(column, dtype=float)) if celsius(v) and v != constant]
        if typed and store.name_ref(name):
            found.append((f"{ref(name, typed[0])} ({name})", float(column[typed[0]])))
    if not found:
        return []
    shown = ", ".join(f"{cell} = {value:g}" for cell, value in found[:3])
    first = found[0][1]
    return [f"{store.label}: {shown}: indoor temperatures in °C? The model works in °F ({first:g} °C = "
            f"{first * 1.8 + 32:.1f} °F)"]
