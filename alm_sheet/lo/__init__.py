"""LibreOffice Calc buttons through Python-UNO.

LibreOffice runs its Python scripts with its own interpreter (Debian: ``/usr/bin/python3`` with
``python3-uno``). ``alm-sheet lo-install`` writes a small script into the LibreOffice user
profile (``<profile>/Scripts/python/alm_sheet_calc.py``) that puts this package and the
installing interpreter's site-packages on ``sys.path`` and exports the four buttons; each
button wraps the calling document in :class:`UnoStore` and calls :func:`alm_sheet.xl.press`,
the same code the Excel buttons and the command line use. Only cell access and the charts are
UNO-specific (this module).

The script URL of a button is ``vnd.sun.star.script:alm_sheet_calc.py$optimize?language=Python&location=user``
(``fetch_prices``, ``push_to_board``, ``run_mpc`` likewise); :func:`add_buttons` puts form
buttons with these URLs on the Inputs sheet (the script's ``add_buttons`` macro, and
``alm-sheet lo-buttons``, call it). Calc keeps such buttons only in ``.ods`` files.
"""

from __future__ import annotations

import datetime as dt
import math
import os
from typing import Sequence
from urllib.parse import unquote

from .. import contract as C
from ..errors import InputError
from ..sheetio import _resolve, col_index, parse_ref

SCRIPT_NAME = "alm_sheet_calc.py"
BUTTONS = (("optimize", "Optimize"), ("fetch_prices", "Fetch prices"), ("push_to_board", "Push to board"),
           ("run_mpc", "Run MPC"))
NO_DIALOG_ENV = "ALM_SHEET_NO_DIALOG"  # set by headless runs: a dialog there would wait for ever


def script_url(function: str, location: str = "user") -> str:
    return f"vnd.sun.star.script:{SCRIPT_NAME}${function}?language=Python&location={location}"


class UnoStore:
    """:class:`alm_sheet.sheetio.CellStore` over a Calc document (``com.sun.star.sheet.SpreadsheetDocument``)."""

    def __init__(self, doc, label=None):
        self.doc = doc
        url = doc.getURL() if hasattr(doc, "getURL") else ""
        self.label = label or (unquote(os.path.basename(url)) if url else "Untitled")
        self._formats = {}
        self._is_date = {}
        nd = doc.NullDate
        self._null_date = dt.datetime(nd.Year, nd.Month, nd.Day)

    # -- helpers
    def _sheet(self, name):
        return self.doc.Sheets.getByName(name)

    def _range(self, sheet, letter, first_row, last_row):
        col = col_index(letter) - 1
        return self._sheet(sheet).getCellRangeByPosition(col, first_row - 1, col, last_row - 1)

    def _format_key(self, fmt):
        if fmt not in self._formats:
            import uno

            locale = uno.createUnoStruct("com.sun.star.lang.Locale")
            locale.Language, locale.Country = "en", "US"
            formats = self.doc.NumberFormats
            key = formats.queryKey(fmt, locale, False)
            if key == -1:
                key = formats.addNew(fmt, locale)
            self._formats[fmt] = key
        return self._formats[fmt]

    def _date_format(self, key):
        if key not in self._is_date:
            kind = self.doc.NumberFormats.getByKey(key).Type
            self._is_date[key] = bool(kind & 2 or kind & 4 or kind & 8)  # DATE, TIME, (DATETIME = 6)
        return self._is_date[key]

    def _serial(self, value):
        return (value - self._null_date) / dt.timedelta(days=1)

    # -- CellStore
    def name_ref(self, name):
        ranges = self.doc.NamedRanges
        if not ranges.hasByName(name):
            return None
        try:
            a = ranges.getByName(name).getReferredCells().getRangeAddress()
        except Exception:  # noqa: BLE001 - a name that is not a cell range
            return ranges.getByName(name).getContent()
        sheet = self.doc.Sheets.getByIndex(a.Sheet).Name
        ref = C.absolute(sheet, _letter(a.StartColumn), a.StartRow + 1)
        if (a.EndColumn, a.EndRow) != (a.StartColumn, a.StartRow):
            ref += f":${_letter(a.EndColumn)}${a.EndRow + 1}"
        return ref

    def has_sheet(self, sheet):
        return self.doc.Sheets.hasByName(sheet)

    def last_used_row(self, sheet):
        cursor = self._sheet(sheet).createCursor()
        cursor.gotoEndOfUsedArea(False)
        return cursor.getRangeAddress().EndRow + 1

    def read_column(self, sheet, letter, first_row, last_row):
        if last_row < first_row:
            return []
        rng = self._range(sheet, letter, first_row, last_row)
        out = []
        for k, (value,) in enumerate(rng.getDataArray()):
            if value == "":
                out.append(None)
            elif isinstance(value, float):
                cell = rng.getCellByPosition(0, k)
                out.append(self._null_date + dt.timedelta(days=value) if self._date_format(cell.NumberFormat)
                           else value)
            else:
                out.append(value)
        return [_round_time(v) for v in out]

    def write_column(self, sheet, letter, first_row, values, number_format=None, formula=False):
        if not values:
            return
        rng = self._range(sheet, letter, first_row, first_row + len(values) - 1)
        if number_format:
            rng.NumberFormat = self._format_key(number_format)
        if formula:
            rng.setFormulaArray(tuple((_api_formula(v),) for v in values))
            return
        cells = []
        for v in values:
            v = v.item() if hasattr(v, "item") else v
            if isinstance(v, dt.datetime):
                cells.append(self._serial(v))
                if not number_format:
                    rng.NumberFormat = self._format_key("yyyy-mm-dd hh:mm")
            elif isinstance(v, bool):
                cells.append(float(v))
            elif isinstance(v, (int, float)):
                cells.append(float(v) if math.isfinite(v) else "")
            else:
                cells.append("" if v is None else str(v))
        if any(v is None for v in values):
            for k, (v, c) in enumerate(zip(values, cells)):
                cell = rng.getCellByPosition(0, k)
                if v is None:
                    cell.setString("")
                    cell.clearContents(23)
                elif isinstance(c, str):
                    cell.setString(c)
                else:
                    cell.setValue(c)
        else:
            rng.setDataArray(tuple((c,) for c in cells))  # strings stay text, never formulas

    def clear(self, sheet, letters, first_row, last_row):
        for letter in letters:
            self._range(sheet, letter, first_row, last_row).clearContents(1 | 2 | 4 | 16)  # value, date, text, formula

    def add_sheet(self, sheet):
        """A fresh, empty sheet named ``sheet`` (replacing one of that name, at the same place)."""
        sheets = self.doc.Sheets
        names = list(sheets.getElementNames())
        position = names.index(sheet) if sheet in names else len(names)
        if sheet in names:
            sheets.removeByName(sheet)
        sheets.insertNewByName(sheet, position)

    def set_name(self, name, ref):
        import uno

        sheet, c1, r1, c2, r2 = parse_ref(ref)
        quoted = f"'{sheet}'" if " " in sheet else sheet
        content = f"${quoted}.${c1}${r1}" + (f":${c2}${r2}" if (c1, r1) != (c2, r2) else "")
        ranges = self.doc.NamedRanges
        if ranges.hasByName(name):
            ranges.removeByName(name)
        position = uno.createUnoStruct("com.sun.star.table.CellAddress")
        ranges.addNewByName(name, content, position, 0)

    def draw_charts(self, n_hours):
        """Make the Results charts (paper Figs. 3-5) cover ``n_hours`` rows.

        The template brings three line charts; they are kept as they are (type, series, axes,
        titles) and only the end row of their data and category ranges moves. Charts are drawn
        only on a sheet that has none (a workbook whose charts were deleted).
        """
        sheet = self._sheet(C.RESULTS_SHEET)
        charts = sheet.getCharts()
        last = C.RESULTS_FIRST_ROW + n_hours - 1
        # The charts (8.2 cm tall from row 2) fit rows 2-17 at Excel's 15-pt rows; Calc shrinks rows
        # it writes to its optimal 0.45 cm, which pushed the charts onto the header row.
        rows = sheet.getRows()
        for r in range(1, C.RESULTS_HEADER_ROW - 1):
            rows.getByIndex(r).Height = 529  # 1/100 mm: 15 pt
        if charts.getCount():
            for name in charts.getElementNames():
                _move_chart_ranges(charts.getByName(name).getEmbeddedObject(), last)
        else:
            self._new_charts(sheet, charts, last)

    def _new_charts(self, sheet, charts, last):
        # Calc's default diagram (columns). Changing the type through the API (setDiagram or a
        # chart2 template) leaves the object unsized in headless prints of LibreOffice 7.4, so
        # workbooks get their line charts from the template and this is only a fallback.
        import uno

        from ..xl import CHARTS

        index = [self.doc.Sheets.getByIndex(i).Name for i in range(self.doc.Sheets.Count)].index(C.RESULTS_SHEET)
        for k, (name, title, letters) in enumerate(CHARTS):
            addresses = []
            for letter in letters:
                a = uno.createUnoStruct("com.sun.star.table.CellRangeAddress")
                a.Sheet = index
                a.StartColumn = a.EndColumn = col_index(letter) - 1
                a.StartRow, a.EndRow = C.RESULTS_HEADER_ROW - 1, last - 1
                addresses.append(a)
            corner = sheet.getCellByPosition(col_index("O") - 1, 2 + 16 * k).Position
            rect = uno.createUnoStruct("com.sun.star.awt.Rectangle")
            rect.X, rect.Y, rect.Width, rect.Height = corner.X, corner.Y, 16000, 7500
            charts.addNewByName(name, rect, tuple(addresses), True, True)
            chart = charts.getByName(name).getEmbeddedObject()
            chart.HasMainTitle = True
            chart.getTitle().String = title


def _move_chart_ranges(chart, last_row):
    """Make every data and category range of ``chart`` (a chart2 document) cover the Results
    table up to ``last_row`` (:func:`alm_sheet.xl.extend_ranges`: the temperature chart's
    categories, one row later than its values, keep that offset); labels (single header cells)
    and everything else stay."""
    from ..xl import extend_ranges

    provider = chart.getDataProvider()

    def moved(seq):
        rep = seq.getSourceRangeRepresentation()
        new = extend_ranges(rep, last_row)
        if new == rep:
            return None
        fresh = provider.createDataSequenceByRangeRepresentation(new)
        fresh.Role = seq.Role
        return fresh

    def move_labeled(labeled):
        values = labeled.getValues()
        fresh = moved(values) if values is not None else None
        if fresh is not None:
            labeled.setValues(fresh)

    for system in chart.getFirstDiagram().getCoordinateSystems():
        for chart_type in system.getChartTypes():
            for series in chart_type.getDataSeries():
                for labeled in series.getDataSequences():
                    move_labeled(labeled)
        for dim in range(system.getDimension()):
            for index in range(system.getMaximumAxisIndexByDimension(dim) + 1):
                axis = system.getAxisByDimension(dim, index)
                scale = axis.getScaleData()
                if scale.Categories is not None:
                    move_labeled(scale.Categories)
                    axis.setScaleData(scale)


def _letter(col0):
    from ..sheetio import col_letter

    return col_letter(col0 + 1)


def _round_time(v):
    # Serial day numbers carry float noise; hour starts are whole seconds.
    if isinstance(v, dt.datetime):
        return (v + dt.timedelta(microseconds=500_000)).replace(microsecond=0)
    return v


def _api_formula(formula: str) -> str:
    """Excel-style formula -> the UNO API grammar (English names, ';' between arguments)."""
    out, quoted = [], False
    for ch in formula:
        if ch == '"':
            quoted = not quoted
        out.append(";" if ch == "," and not quoted else ch)
    return "".join(out)


# --------------------------------------------------------------------------- running inside LibreOffice

def _alert(ctx, doc, message):
    if os.environ.get(NO_DIALOG_ENV):
        return
    try:
        smgr = ctx.ServiceManager
        toolkit = smgr.createInstanceWithContext("com.sun.star.awt.Toolkit", ctx)
        parent = doc.getCurrentController().getFrame().getContainerWindow()
        from com.sun.star.awt.MessageBoxType import ERRORBOX  # type: ignore[import-not-found]

        box = toolkit.createMessageBox(parent, ERRORBOX, 1, "alm-sheet", message)
        box.execute()
    except Exception:  # noqa: BLE001 - the status cell has the message anyway
        pass


def press(action: str, script_context):
    """Entry for the installed script: run button ``action`` on the calling document.
    Returns (exit code as the command line would give it, status message)."""
    from ..xl import press_code

    doc = script_context.getDocument()
    store = UnoStore(doc)
    ctx = script_context.getComponentContext()
    code, message = press_code(action, store, alert=None)
    if code:
        _alert(ctx, doc, message)
    return code, message


def run_script(action: str, script_context):
    """What the installed script's function ``action`` does: (exit code, status message).
    A click ignores the result; ``alm-sheet lo-press`` turns the code into its own."""
    if action == "add_buttons":
        return add_buttons_here(script_context)
    return press(action, script_context)


def check_contract(store) -> None:
    """Refuse a workbook that is not alm-sheet's: it needs the Inputs sheet and every required
    defined name (values are checked when a button runs). Any :class:`CellStore`."""
    if not store.has_sheet(C.INPUTS_SHEET):
        raise InputError(f"has no sheet '{C.INPUTS_SHEET}': not an alm-sheet workbook ('alm-sheet new' writes one)",
                         where=store.label)
    for scalar in C.SCALARS:
        _resolve(store, scalar.name, required=scalar.name not in C.OPTIONAL_SCALARS)
    for column in C.HOURLY_COLUMNS:
        _resolve(store, column.name, required=column.required)


def add_buttons(doc, location: str = "user"):
    """Form buttons on the Inputs sheet bound to the installed script (Calc's own way of a button).

    The buttons go below what the sheet holds, and below them the **Button status** and
    **Board serial port** cells (:func:`alm_sheet.xl.add_status_cells`) unless the workbook
    has them. Calc keeps such buttons in ``.ods`` only (an ``.xlsx``/``.xlsm`` saved by
    LibreOffice 7.4 loses their script events), so save the document as ``.ods``.
    """
    import uno

    from ..xl import STATUS_NAME, add_status_cells

    check_contract(UnoStore(doc))
    sheet = doc.Sheets.getByName(C.INPUTS_SHEET)
    page = sheet.getDrawPage()
    forms = page.getForms()
    if forms.hasByName("alm_buttons"):
        forms.removeByName("alm_buttons")
    for i in range(page.Count - 1, -1, -1):
        shape = page.getByIndex(i)
        if getattr(shape, "Name", "").startswith("alm_button_"):
            page.remove(shape)
    row = _store_row_below_template(sheet)
    # Fit the rows above to their wrapped help text now, as Calc will when it shows or prints the
    # sheet: the buttons are placed by position and would otherwise land on Table I.
    sheet.getCellRangeByPosition(0, 0, 4, row).getRows().OptimalHeight = True
    store = UnoStore(doc)
    if store.name_ref(STATUS_NAME) is None:
        add_status_cells(store, row + 1 + 3)  # as in the .xlsm: two rows of buttons, a blank row, the cells
    _print_through_used_rows(sheet)
    form = doc.createInstance("com.sun.star.form.component.Form")
    form.Name = "alm_buttons"
    forms.insertByName("alm_buttons", form)
    for k, (function, caption) in enumerate(BUTTONS):
        model = doc.createInstance("com.sun.star.form.component.CommandButton")
        model.Label = caption
        model.Name = f"alm_button_{function}"
        shape = doc.createInstance("com.sun.star.drawing.ControlShape")
        corner = sheet.getCellByPosition(k, row).Position
        pos = uno.createUnoStruct("com.sun.star.awt.Point")
        pos.X, pos.Y = corner.X + 100, corner.Y + 50
        size = uno.createUnoStruct("com.sun.star.awt.Size")
        # Within its column (as the .xlsm's buttons are), so a wide button never covers the next one.
        size.Width, size.Height = min(4200, sheet.getColumns().getByIndex(k).Width - 200), 900
        shape.Position, shape.Size = pos, size
        shape.Name = f"alm_button_{function}"
        shape.setControl(model)
        form.insertByIndex(k, model)
        page.add(shape)
        try:  # anchored to its cell, so it moves with the rows above it
            shape.Anchor = sheet.getCellByPosition(k, row)
        except Exception:  # noqa: BLE001 - an older LibreOffice: page-anchored, placed as above
            pass
        event = uno.createUnoStruct("com.sun.star.script.ScriptEventDescriptor")
        event.ListenerType = "XActionListener"
        event.EventMethod = "actionPerformed"
        event.ScriptType = "Script"
        event.ScriptCode = script_url(function, location)
        form.registerScriptEvent(k, event)
    return [caption for _f, caption in BUTTONS]


def add_buttons_here(script_context):
    """Entry for the installed script's ``add_buttons``: buttons on the calling document."""
    doc = script_context.getDocument()
    try:
        captions = add_buttons(doc)
    except InputError as exc:
        code, message = exc.exit_code, f"error: could not add the buttons: {exc}"
    except Exception as exc:  # noqa: BLE001 - a macro must report, not crash Calc
        code, message = 1, f"error: could not add the buttons: unexpected {type(exc).__name__}: {exc}"
    else:
        return 0, f"added buttons {', '.join(captions)} on {C.INPUTS_SHEET}; save as .ods to keep them"
    _alert(script_context.getComponentContext(), doc, message)
    return code, message


def _print_through_used_rows(sheet):
    """Extend the sheet's print area (when it has one) down to its last used row, so the page
    shows the buttons and the Button status / Board serial port cells below Table I, as the
    .xlsm's print area does."""
    areas = list(sheet.getPrintAreas())
    if not areas:
        return  # no print area: Calc prints every used cell anyway
    cursor = sheet.createCursor()
    cursor.gotoEndOfUsedArea(False)
    end = cursor.getRangeAddress()
    areas[0].EndRow = max(areas[0].EndRow, end.EndRow)
    sheet.setPrintAreas(tuple(areas))


def _store_row_below_template(sheet):
    cursor = sheet.createCursor()
    cursor.gotoEndOfUsedArea(False)
    return cursor.getRangeAddress().EndRow + 2


__all__: Sequence[str] = ("BUTTONS", "SCRIPT_NAME", "UnoStore", "add_buttons", "add_buttons_here", "check_contract",
                          "press",                          "run_script", "script_url")
