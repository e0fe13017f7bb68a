"""The spreadsheet buttons: Optimize, Fetch prices, Push to board, Run MPC.

Two layers, both thin:

* ``*_store(store)`` functions do what a button does on any
  :class:`alm_sheet.sheetio.CellStore` by calling the same functions as the command line
  (``read_inputs`` / ``make_plan`` / ``write_plan`` like ``alm-sheet optimize``,
  ``get_prices`` / ``hourly_columns`` like ``alm-sheet fetch``, ``BoardClient.push_schedule``
  like ``alm-sheet push``). :func:`press` runs one of them and reports the outcome in the
  workbook's status cell (and a dialog on error) instead of raising.
* The xlwings entry points (:func:`optimize`, :func:`fetch_prices`, :func:`push_to_board`,
  :func:`run_mpc`) are what the VBA macros in ``templates/vba/AlmSheet.bas`` call through
  ``RunPython``; they wrap ``xw.Book.caller()`` in :class:`XlwingsStore`. The LibreOffice
  script (:mod:`alm_sheet.lo`) calls :func:`press` with its own UNO store.

xlwings is imported only inside the entry points, so this module works without it.
"""

from __future__ import annotations

import datetime as dt
import math
import os
import re
from typing import Callable, Optional, Sequence

import numpy as np

from . import contract as C
from .errors import AlmSheetError, InputError
from .sheetio import parse_ref

STATUS_NAME = "alm_status"  # defined name of the status cell (the .xlsm has it, see alm_sheet.xlsm)
PORT_NAME = "board_port"  # optional defined name of a cell holding the board's serial port
PORT_ENV = "ALM_SHEET_BOARD_PORT"


# --------------------------------------------------------------------------- button actions on a CellStore

def optimize_store(store, solver: str = "cbc", now: Optional[dt.datetime] = None) -> str:
    """Plan the workbook's day and write the Results sheet (what ``alm-sheet optimize`` does)."""
    from .sheetio import plan_store

    plan = plan_store(store, solver, now)
    draw = getattr(store, "draw_charts", None)
    if draw is not None:
        draw(plan.n_hours)
    # No terminal behind a button: what the command line prints as warnings goes into the status.
    warned = "".join(f"; warning: {w}" for w in getattr(plan, "warnings", ()))
    return (f"optimized {plan.n_hours} h: elastic ${plan.cost_elastic:,.2f}, inelastic ${plan.cost_inelastic:,.2f}, "
            f"savings {plan.savings_pct:.2f} %, discomfort {plan.discomfort_f_h:.3f} °F·h" + warned)


def _iso_of(location: str) -> str:
    from .prices.fetch import SOURCES, source_module

    for iso in SOURCES:
        if location in source_module(iso).LOCATIONS:
            return iso
    raise InputError(f"price location {location!r} is not a hub or zone alm-sheet knows; use "
                     f"'alm-sheet fetch --iso ... --location {location} --into' for other nodes", where="location")


def fetch_prices_store(store, offline: bool = False) -> str:
    """Fill the hourly prices for the workbook's ``location`` and days (what ``alm-sheet fetch --into`` does).

    The days are those of the hourly table's first hour start (as many as its rows cover);
    outdoor temperatures and comfort columns are kept.
    """
    from .commands.prices import hourly_columns
    from .prices import get_prices
    from .prices.fetch import source_module
    from .prices.into import fill_store
    from .sheetio import read_settings

    _settings, _tz, location, _per_hour = read_settings(store)
    if not location:
        raise InputError("is empty: type a hub or zone (e.g. HB_HOUSTON) to fetch its prices",
                         where=f"{store.label}: {C.scalar_ref('location').replace('$', '')} (location)")
    iso = _iso_of(location)
    first = _hour_column(store)
    if not first or not isinstance(first[0], dt.datetime):
        first_cell = C.hourly_ref("hour_start").split(":")[0].replace("$", "")
        raise InputError("needs a date-time in the first hour start, to know which day to fetch",
                         where=f"{store.label}: {first_cell} (hour_start)")
    days = max(1, math.ceil(len(first) / 24))
    markets = ("DA", "RT")
    table = get_prices(iso, location, first[0].date(), days=days, markets=markets, offline=offline)
    zone = source_module(iso).TIMEZONE
    columns = hourly_columns(table.to_hourly(), markets, location, zone)
    # The same as 'fetch --into': keeps what still lines up, marks the old plan stale.
    report = fill_store(store, columns, location, timezone=zone.key)
    notes = "".join(f"; {note}" for note in report.notes)
    return (f"fetched {len(columns['hour_start'])} h of DA/RT prices for {location} ({iso}) from "
            f"{first[0]:%Y-%m-%d}{notes}")


def _hour_column(store) -> list:
    sheet, letter, r1, _c2, r2 = parse_ref(store.name_ref("hour_start") or C.hourly_ref("hour_start"))
    used = min(r2, store.last_used_row(sheet))
    values = store.read_column(sheet, letter, r1, used) if used >= r1 else []
    while values and values[-1] in (None, ""):
        values.pop()
    return values


def board_port(store) -> str:
    ref = store.name_ref(PORT_NAME)
    if ref and (parsed := parse_ref(ref)) and store.has_sheet(parsed[0]):
        value = store.read_column(parsed[0], parsed[1], parsed[2], parsed[2])[0]
        if value not in (None, "") and str(value).strip():
            return str(value).strip()
    port = os.environ.get(PORT_ENV, "").strip()
    if not port:
        raise InputError(f"no serial port: fill the '{PORT_NAME}' cell or set {PORT_ENV} (e.g. /dev/ttyUSB0, COM3)",
                         where=store.label)
    return port


def push_store(store, port: Optional[str] = None, now: Optional[dt.datetime] = None) -> str:
    """Send the plan to the board and verify it (what ``alm-sheet push`` does: the same checks
    that the plan is current, the same choice of the hours to send)."""
    from types import SimpleNamespace

    from .board.client import BoardClient
    from .board.clock import board_time, zone_name
    from .commands.board import _code, _stored_levels, _window, workbook_zone

    levels, hours = _stored_levels(store, store.label, "level_elastic")
    port = port or board_port(store)
    zone, why = workbook_zone(store, store.label)  # the board clock in the workbook's timezone, as 'run'
    now = now or board_time(zone)
    first, count, note = _window(levels, hours, SimpleNamespace(from_hour=None, hours=None, start_hour=None),
                                 store.label, now)
    with BoardClient(port, tz=zone) as board:
        board.push_schedule(levels[first:first + count], code=_code(None), now=now)
    return (f"pushed {count} h from {now:%H}:00 to {port}; read back and verified; board clock in "
            f"{zone_name(zone)} ({why})" + (f"; note: {note}" if note else ""))


def run_mpc_store(store) -> str:
    """Run the receding-horizon loop over the hourly table and write the MPC sheets (what
    ``alm-sheet mpc`` does)."""
    from .mpc_sheet import run_mpc_store as run

    return run(store)


ACTIONS: dict[str, Callable] = {
    "optimize": optimize_store,
    "fetch_prices": fetch_prices_store,
    "push_to_board": push_store,
    "run_mpc": run_mpc_store,
}


STATUS_LABEL, PORT_LABEL = "Button status", "Board serial port"
STATUS_READY = "ready: press a button (Excel: xlwings; LibreOffice: alm-sheet lo-install)"
PORT_HELP = "e.g. COM3, /dev/ttyUSB0 (Push to board)"


def add_status_cells(store, status_row: int, sheet: str = C.INPUTS_SHEET) -> None:
    """The **Button status** cell (name ``alm_status``) and the **Board serial port** cell
    (name ``board_port``) below it, in column B of ``status_row`` and the next row."""
    store.write_column(sheet, "A", status_row, [STATUS_LABEL, PORT_LABEL])
    store.write_column(sheet, "B", status_row, [STATUS_READY])
    store.write_column(sheet, "C", status_row + 1, [PORT_HELP])
    store.set_name(STATUS_NAME, C.absolute(sheet, "B", status_row))
    store.set_name(PORT_NAME, C.absolute(sheet, "B", status_row + 1))


def set_status(store, message: str) -> bool:
    """Write ``message`` into the status cell (defined name ``alm_status``); False if there is none."""
    ref = store.name_ref(STATUS_NAME)
    parsed = parse_ref(ref) if ref else None
    if parsed is None or not store.has_sheet(parsed[0]):
        return False
    store.write_column(parsed[0], parsed[1], parsed[2], [message[:2000]], "@")
    return True


def press(action: str, store, alert: Optional[Callable[[str], None]] = None, **kwargs):
    """Run one button on ``store``: (ok, message). Errors become a status message and an alert, never a traceback."""
    code, message = press_code(action, store, alert, **kwargs)
    return code == 0, message


def press_code(action: str, store, alert: Optional[Callable[[str], None]] = None, **kwargs):
    """:func:`press` with the exit code the command line would give: (0 or the error's
    ``exit_code``, e.g. 2 bad input, 5 price source or board link; message)."""
    try:
        message, code = ACTIONS[action](store, **kwargs), 0
    except AlmSheetError as exc:
        message, code = f"error: {exc}", exc.exit_code
    except Exception as exc:  # noqa: BLE001 - a button must report, not crash the host application
        message, code = f"error: unexpected {type(exc).__name__}: {exc}", 1
    stamp = dt.datetime.now().strftime("%H:%M:%S")
    try:
        set_status(store, f"{stamp} {message}")
    except Exception:  # noqa: BLE001 - the dialog below still tells the user
        pass
    if code and alert is not None:
        alert(message)
    return code, message


# --------------------------------------------------------------------------- xlwings

_R = C.RESULT_BY_NAME
# Charts drawn when a Results sheet has none: (name, title, columns; A = hour start = categories).
CHARTS = (
    ("alm_power", "AC power: elastic vs inelastic (Fig. 3)",
     ("A", _R["power_elastic_kw"].letter, _R["power_inelastic_kw"].letter)),
    ("alm_temperature", "Room temperature and comfort zone (Fig. 4)",
     ("A", _R["temp_elastic_f"].letter, _R["temp_inelastic_f"].letter, _R["result_comfort_min_f"].letter,
      _R["result_comfort_max_f"].letter)),
    ("alm_price", "Elastic power and price (Fig. 5)", ("A", _R["power_elastic_kw"].letter, _R["result_price"].letter)),
)


class XlwingsStore:
    """:class:`alm_sheet.sheetio.CellStore` over an ``xlwings.Book`` (cell access only)."""

    def __init__(self, book, label=None):
        self.book = book
        self.label = label or book.name

    def _name(self, name):
        for n in self.book.names:
            if n.name == name:
                return n
        return None

    def name_ref(self, name):
        n = self._name(name)
        return None if n is None else n.refers_to.lstrip("=")

    def has_sheet(self, sheet):
        return sheet in [s.name for s in self.book.sheets]

    def last_used_row(self, sheet):
        return self.book.sheets[sheet].used_range.last_cell.row

    def read_column(self, sheet, letter, first_row, last_row):
        if last_row < first_row:
            return []
        values = self.book.sheets[sheet].range(f"{letter}{first_row}:{letter}{last_row}").options(ndim=1).value
        return list(values)

    def write_column(self, sheet, letter, first_row, values, number_format=None, formula=False):
        if not values:
            return
        rng = self.book.sheets[sheet].range(f"{letter}{first_row}:{letter}{first_row + len(values) - 1}")
        if number_format:
            rng.number_format = number_format
        cells = []
        for v in values:
            v = v.item() if isinstance(v, np.generic) else v
            if isinstance(v, str) and not formula and v[:1] in ("=", "+", "-", "@"):
                v = "'" + v  # Excel would read it as a formula
            cells.append([v])
        if formula:
            rng.formula = cells
        else:
            rng.value = cells

    def clear(self, sheet, letters, first_row, last_row):
        ws = self.book.sheets[sheet]
        for letter in letters:
            ws.range(f"{letter}{first_row}:{letter}{last_row}").clear_contents()

    def add_sheet(self, sheet):
        """A fresh, empty sheet named ``sheet`` (emptied in place when it exists, so references stay)."""
        if self.has_sheet(sheet):
            self.book.sheets[sheet].clear()
        else:
            self.book.sheets.add(sheet, after=self.book.sheets[-1])

    def set_name(self, name, ref):
        n = self._name(name)
        if n is None:
            self.book.names.add(name, "=" + ref)
        else:
            n.refers_to = "=" + ref

    def draw_charts(self, n_hours):
        """Make the Results charts cover ``n_hours`` rows: the template's charts keep their type,
        series and axes, only the end row of each series moves (Excel's ``SERIES`` formula; the
        temperature chart's categories, a row later, keep their offset: :func:`extend_ranges`).
        Line charts are drawn only when the sheet has none. (xlwings on macOS does not expose a
        chart's series; there the charts are left as they are.)"""
        ws = self.book.sheets[C.RESULTS_SHEET]
        last = C.RESULTS_FIRST_ROW + n_hours - 1
        charts = list(ws.charts)
        for series in filter(None, map(_series_collection, charts)):
            for k in range(1, series.Count + 1):
                item = series.Item(k)
                item.Formula = extend_ranges(item.Formula, last)
        if charts:
            return
        header = C.RESULTS_HEADER_ROW
        for k, (name, _title, letters) in enumerate(CHARTS):
            anchor = ws.range(f"O{3 + 16 * k}")
            chart = ws.charts.add(left=anchor.left, top=anchor.top, width=450, height=210)
            chart.name = name
            chart.chart_type = "line"
            chart.set_source_data(ws.range(",".join(f"{c}{header}:{c}{last}" for c in letters)))


_RANGE = re.compile(r"(\$?[A-Z]{1,3}\$?)(\d+)(:\$?[A-Z]{1,3}\$?)(\d+)")


def extend_ranges(text: str, last_row: int, first_row: int = C.RESULTS_FIRST_ROW) -> str:
    """Make every range in ``text`` (a chart's series formula or range list) cover the table
    ``first_row``..``last_row``; single cells (the series names in the header row) stay.

    A range that starts ``s`` rows below ``first_row`` ends ``s`` rows below ``last_row``, so it
    keeps the table's length: the temperature charts' categories are the *next* row's hour starts
    (T at the end of each hour), one row later than their values. A range starting above the
    table (the header row) ends at ``last_row``."""
    def moved(m):
        offset = max(0, int(m.group(2)) - first_row)
        return f"{m.group(1)}{m.group(2)}{m.group(3)}{last_row + offset}"

    return _RANGE.sub(moved, text)


def _series_collection(chart):
    """Excel's ``SeriesCollection`` of an xlwings chart (Windows COM), or None."""
    try:
        return chart.api[1].SeriesCollection()
    except Exception:  # noqa: BLE001 - macOS (appscript) or an object without series
        return None


def _caller():
    import xlwings as xw

    book = xw.Book.caller()
    return book, XlwingsStore(book)


def _excel_button(action):
    book, store = _caller()

    def alert(message):
        try:
            book.app.alert(message, title="alm-sheet")
        except Exception:  # noqa: BLE001 - older xlwings/Excel: the status cell still has it
            pass

    return press(action, store, alert)


def optimize():
    """Button **Optimize** (VBA ``AlmSheet.Optimize``)."""
    return _excel_button("optimize")


def fetch_prices():
    """Button **Fetch prices** (VBA ``AlmSheet.FetchPrices``)."""
    return _excel_button("fetch_prices")


def push_to_board():
    """Button **Push to board** (VBA ``AlmSheet.PushToBoard``)."""
    return _excel_button("push_to_board")


def run_mpc():
    """Button **Run MPC** (VBA ``AlmSheet.RunMPC``)."""
    return _excel_button("run_mpc")


__all__: Sequence[str] = ("ACTIONS", "XlwingsStore", "fetch_prices", "fetch_prices_store", "optimize",
                          "optimize_store", "press", "press_code", "push_store", "push_to_board", "run_mpc", "set_status",
                          "add_status_cells", "extend_ranges")
