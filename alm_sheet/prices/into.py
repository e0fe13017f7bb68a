"""``fetch --into``: put fetched hourly prices into a workbook so that nothing stale remains.

The fetched hours *replace* the hourly table (a 24-h fetch into a 168-h table leaves a 24-h
table). Every other hourly column is rewritten with it, so the table never mixes days:

* a price column whose market was not fetched is cleared;
* outdoor temperatures, per-hour comfort limits and heat gains are kept for the hours whose hour start is
  unchanged (matched by time stamp, not by row); for new hours they are left empty for the user
  to fill, or, with ``reuse_by_hour``, copied from the old table's row of the same clock hour
  (a design-day profile, said so in the notes);
* the Inputs ``location`` (and, for an ISO, ``timezone``) becomes what was fetched;
* an existing plan is marked stale: ``solver_status`` (and the MPC sheet's ``mpc_solved_at``)
  says when and why, and ``alm-sheet push`` refuses it until the workbook is optimized again.

Works on any :class:`alm_sheet.sheetio.CellStore` (openpyxl file, Excel, Calc).
"""

import dataclasses
import datetime as dt

from ..errors import InputError
from ..sheetio import parse_ref, write_hourly_columns

PRICE_COLUMNS = {"DA": "price_da_per_mwh", "RT": "price_rt_per_mwh"}
CARRIED = ("t_out_f", "comfort_min_hourly_f", "comfort_max_hourly_f", "heat_gain_hourly_f")
STALE_PREFIX = "stale:"


@dataclasses.dataclass
class FillReport:
    n_hours: int
    old_hours: int
    notes: list


def stale_status(now=None, command="fetch"):
    """The text written over ``solver_status`` when the inputs change under a plan."""
    stamp = (now or dt.datetime.now()).strftime("%Y-%m-%d %H:%M:%S")
    return f"{STALE_PREFIX} inputs changed by {command} at {stamp}; run 'alm-sheet optimize'"


def _column(store, name):
    ref = store.name_ref(name)
    parsed = parse_ref(ref) if ref else None
    if parsed is None or not store.has_sheet(parsed[0]):
        return None
    sheet, letter, r1, _, r2 = parsed
    return sheet, letter, r1, r2


def _old_table(store):
    """(hour starts, {column: values}) of the rows the table has now (up to the last hour start)."""
    hour = _column(store, "hour_start")
    if hour is None:
        raise InputError("defined name 'hour_start' is missing (is this an alm-sheet workbook? "
                         "'alm-sheet new' writes one)", where=store.label)
    sheet, letter, r1, r2 = hour
    last = min(r2, store.last_used_row(sheet))
    hours = store.read_column(sheet, letter, r1, last) if last >= r1 else []
    while hours and (hours[-1] is None or (isinstance(hours[-1], str) and not hours[-1].strip())):
        hours.pop()
    values = {}
    for name in CARRIED:
        col = _column(store, name)
        if col is not None and hours:
            s, l, c1, _ = col
            values[name] = (store.read_column(s, l, c1, c1 + len(hours) - 1) + [None] * len(hours))[:len(hours)]
    return hours, values


def _keyed(hours):
    """Each hour start with its occurrence number, so the repeated hour of a fall-back day
    (the same wall-clock time twice) matches its own row."""
    seen, keys = {}, []
    for h in hours:
        key = h.replace(second=0, microsecond=0) if isinstance(h, dt.datetime) else None
        n = seen.get(key, 0)
        seen[key] = n + 1
        keys.append((key, n))
    return keys


def _range(store, name, n):
    col = _column(store, name)
    if col is None:
        return name
    sheet, letter, r1, _ = col
    return f"{sheet}!{letter}{r1}:{letter}{r1 + n - 1}" if n > 1 else f"{sheet}!{letter}{r1}"


def _set_scalar(store, name, value):
    col = _column(store, name)
    if col is not None:
        store.write_column(col[0], col[1], col[2], [value])


def _mark_stale(store, name, text):
    """Overwrite a plan's status cell when it holds something (a plan exists)."""
    col = _column(store, name)
    if col is None:
        return False
    current = store.read_column(col[0], col[1], col[2], col[2])[0]
    if current is None or not str(current).strip():
        return False
    store.write_column(col[0], col[1], col[2], [text])
    return True


def fill_store(store, columns, location, timezone=None, reuse_by_hour=False, now=None):
    """Replace the hourly table of ``store`` by ``columns`` (``hour_start`` and one or both price
    columns, equal lengths, naive local hour starts) as the module docstring describes.

    Returns a :class:`FillReport` whose ``notes`` tell the user what else changed. Raises
    InputError (nothing written) when the day-ahead prices are not among ``columns``.
    """
    if PRICE_COLUMNS["DA"] not in columns:
        raise InputError("the workbook plans on day-ahead prices: fetch --market da or da,rt into it "
                         "(real-time prices alone cannot fill the table)", where=store.label)
    new_hours = list(columns["hour_start"])
    n = len(new_hours)
    old_hours, old_values = _old_table(store)
    notes = []
    if old_hours and len(old_hours) != n:
        notes.append(f"the fetched {n} h replace the {len(old_hours)}-h table")
    out = dict(columns)
    for market, name in PRICE_COLUMNS.items():
        if name not in out and _column(store, name) is not None:
            out[name] = [None] * n
            notes.append(f"{market} prices cleared ({market} was not fetched)")

    old_index = {key: k for k, key in enumerate(_keyed(old_hours))}
    rows = [old_index.get(key) for key in _keyed(new_hours)]
    by_clock = {}
    for k, h in enumerate(old_hours):
        if isinstance(h, dt.datetime):
            by_clock.setdefault(h.hour, k)
    unmatched = [k for k, r in enumerate(rows) if r is None]
    if unmatched and reuse_by_hour:
        rows = [r if r is not None else by_clock.get(h.hour) for r, h in zip(rows, new_hours)]
    missing_temps = False
    for name in CARRIED:
        if _column(store, name) is None:
            continue
        old = old_values.get(name, [])
        out[name] = [old[r] if r is not None and r < len(old) else None for r in rows]
        if name == "t_out_f":
            missing_temps = any(v is None or (isinstance(v, str) and not v.strip()) for v in out[name])
    if unmatched:
        changed = f"{len(unmatched)} of the {n} fetched hours were not in the table"
        if reuse_by_hour:
            days = sorted({h.date().isoformat() for h in old_hours if isinstance(h, dt.datetime)})
            notes.append(f"{changed}: their outdoor temperatures and comfort limits were copied by "
                         f"clock hour from {', '.join(days[:3]) or 'the old table'}; replace them "
                         f"with that day's weather ({_range(store, 't_out_f', n)})")
        else:
            notes.append(f"{changed}: their outdoor temperatures were cleared, fill "
                         f"{_range(store, 't_out_f', n)} before 'alm-sheet optimize' (or fetch "
                         "with --reuse-by-hour to copy them by clock hour)")
    write_hourly_columns(store, out, validate=not missing_temps)

    _set_scalar(store, "location", location or "")
    if timezone:
        _set_scalar(store, "timezone", timezone)
    text = stale_status(now)
    marked = [what for name, what in (("solver_status", "Results"), ("mpc_solved_at", "MPC"))
              if _mark_stale(store, name, text)]
    if marked:
        again = " / ".join(f"'alm-sheet {c}'" for c, w in (("optimize", "Results"), ("mpc", "MPC"))
                           if w in marked)
        notes.append(f"the {' and '.join(marked)} plan is now marked stale: run {again} again "
                     "before 'alm-sheet push'")
    return FillReport(n, len(old_hours), notes)


def short_inner_gaps(known, max_gap_h):
    """Whether every run of missing hours is at most ``max_gap_h`` long with a known hour on both sides."""
    k, n = 0, len(known)
    while k < n:
        if known[k]:
            k += 1
            continue
        end = k
        while end < n and not known[end]:
            end += 1
        if k == 0 or end == n or end - k > max_gap_h:
            return False
        k = end
    return True


def fill_rt_store(store, rt_hours, rt_prices, tz, max_gap_h=3, now=None):
    """Put real-time prices into the RT column of the hours the table already has (DA prices,
    temperatures and the table's length stay as they are); returns notes.

    ``rt_hours``: aware hour starts, ``rt_prices``: $/MWh, ``tz``: the workbook's time zone. Table
    hours without an RT price are left empty when they form gaps of at most ``max_gap_h`` hours
    between known ones (``alm-sheet mpc`` interpolates those); otherwise InputError, nothing written.
    """
    old_hours, _ = _old_table(store)
    if not old_hours or not all(isinstance(h, dt.datetime) for h in old_hours):
        raise InputError("real-time prices go by date and hour: the table needs date-time hour starts",
                         where=store.label)
    order = sorted(range(len(rt_hours)), key=lambda i: rt_hours[i])
    local = [rt_hours[i].astimezone(tz).replace(tzinfo=None) for i in order]
    fetched = dict(zip(_keyed(local), (float(rt_prices[i]) for i in order)))
    values = [fetched.get(key) for key in _keyed([h.replace(second=0, microsecond=0) for h in old_hours])]
    known = [v is not None for v in values]
    n, found = len(values), sum(known)
    span = f"{old_hours[0]:%Y-%m-%d %H:%M} to {old_hours[-1]:%Y-%m-%d %H:%M}"
    if not found:
        raise InputError(f"the real-time prices are for none of the table's hours ({span}): fetch those days, "
                         f"or --market da,rt to replace the table", where=store.label)
    if found < n and not short_inner_gaps(known, max_gap_h):
        missing = [f"{h:%Y-%m-%d %H:%M}" for h, k in zip(old_hours, known) if not k]
        raise InputError(f"no real-time price for {n - found} of the table's hours ({', '.join(missing[:6])}"
                         f"{' ...' if len(missing) > 6 else ''}): gaps longer than {max_gap_h} h or at the ends "
                         f"(see --max-gap)", where=store.label)
    write_hourly_columns(store, {PRICE_COLUMNS["RT"]: values})
    notes = [f"RT prices for {found} of the table's {n} hours ({span}); DA prices and temperatures unchanged"]
    if found < n:
        notes.append(f"{n - found} hour(s) without an RT price left empty: 'alm-sheet mpc' interpolates gaps of up "
                     f"to {max_gap_h} h")
    outside = len(fetched) - found
    if outside > 0:
        notes.append(f"{outside} fetched hour(s) outside the table were not used")
    if _mark_stale(store, "mpc_solved_at", stale_status(now)):
        notes.append("the MPC plan is now marked stale: run 'alm-sheet mpc' again before 'alm-sheet push'")
    return notes


def results_status(store):
    """The ``solver_status`` text of the Results (None when the workbook has no such cell); a plan
    made from other inputs than the workbook now holds reads as stale."""
    from ..sheetio import plan_is_current

    col = _column(store, "solver_status")
    if col is None:
        return None
    value = store.read_column(col[0], col[1], col[2], col[2])[0]
    status = None if value is None else str(value).strip()
    if status == "Optimal":
        why = plan_is_current(store)
        if why:
            return f"{STALE_PREFIX} {why}; run 'alm-sheet optimize'"
    return status


__all__ = ["FillReport", "fill_store", "results_status", "stale_status"]
