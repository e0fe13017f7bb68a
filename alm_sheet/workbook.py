"""The openpyxl edge: open a workbook safely, read its inputs, write results and native charts,
save atomically, and build the template (``templates/alm_sheet.xlsx``).

The cell-level logic is in :mod:`alm_sheet.sheetio`; this module only adapts openpyxl to it.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import gc
import io
import zipfile
from pathlib import Path

import numpy as np

from . import contract as C
from .atomic import atomic_path
from .errors import InputError
from .plan import Plan
from .sheetio import col_index, plan_store, read_inputs, read_output_column, write_hourly_columns

OLE_MAGIC = b"\xd0\xcf\x11\xe0\xa1\xb1\x1a\xe1"  # encrypted OOXML and old .xls files
REPRODUCIBLE_TIME = (2024, 1, 1, 0, 0, 0)


# --------------------------------------------------------------------------- opening

@contextlib.contextmanager
def gc_paused():
    """Pause Python's cyclic garbage collector while openpyxl makes or writes many cells.

    Every Cell is a new object, so a big table triggers collection after collection, each one
    scanning every object of the workbook already in memory: with a year of hours that is a third
    of the time of loading and writing. openpyxl's cells leave no garbage cycles behind to collect
    (they are freed by reference counting), and the collector is restored as it was afterwards.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def open_workbook(path, data_only=False):
    """Load a workbook with openpyxl, turning every way a file can be wrong into an InputError."""
    import openpyxl
    from defusedxml import DefusedXmlException

    path = Path(path)
    label = str(path)
    if not path.exists():
        raise InputError("no such file", where=str(path))
    if path.is_dir():
        raise InputError("is a folder, not a workbook", where=str(path))
    if path.suffix.lower() in (".ods", ".fods"):
        raise InputError("is a LibreOffice Calc file: press its buttons in Calc, run 'alm-sheet lo-press' on it, or "
                         "save a copy as .xlsx for this command", where=label)
    with open(path, "rb") as fh:
        head = fh.read(8)
    if head == OLE_MAGIC:
        raise InputError("is password-protected (encrypted) or an old .xls file; save it as .xlsx without a password",
                         where=label)
    if not zipfile.is_zipfile(path):
        raise InputError("is not a workbook (.xlsx/.xlsm): not a zip file", where=label)
    try:
        with zipfile.ZipFile(path) as zf:
            bad = zf.testzip()
            if bad is not None:
                raise InputError(f"is a corrupt workbook: member {bad} fails its CRC check", where=label)
            if any(info.flag_bits & 0x1 for info in zf.infolist()):
                raise InputError("is password-protected (encrypted zip)", where=label)
    except (zipfile.BadZipFile, EOFError, OSError, NotImplementedError) as exc:
        raise InputError(f"is a corrupt workbook: {exc}", where=label) from None
    try:
        with gc_paused():
            return openpyxl.load_workbook(path, keep_vba=path.suffix.lower() == ".xlsm", data_only=data_only)
    except Exception as exc:  # noqa: BLE001 - openpyxl raises many types for a broken file
        cause = exc
        while cause is not None:  # openpyxl wraps the parser's error in a ValueError
            if isinstance(cause, DefusedXmlException):
                raise InputError("contains XML entity or DTD declarations (an 'XML bomb'?); refused",
                                 where=label) from None
            cause = cause.__cause__ or cause.__context__
        first_line = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise InputError(f"cannot be read as a workbook: {type(exc).__name__}: {first_line}", where=label) from None


class OpenpyxlStore:
    """:class:`alm_sheet.sheetio.CellStore` over an openpyxl Workbook."""

    def __init__(self, wb, label, path=None):
        self.wb = wb
        self.label = label
        self._path = path
        self._cached = None  # data_only copy, loaded only if an input cell holds a formula
        self._formulas = None

    def name_ref(self, name):
        defn = self.wb.defined_names.get(name)
        for ws in self.wb.worksheets:  # Excel uses a sheet's own copy of a name on that sheet
            local = ws.defined_names.get(name)
            if local is not None and (defn is None or local.attr_text != defn.attr_text):
                where = f" the workbook's points at {defn.attr_text}," if defn is not None else ""
                raise InputError(f"defined name '{name}' is also defined on sheet {ws.title} only (pointing at "
                                 f"{local.attr_text});{where} delete one of them in the Name Manager",
                                 where=self.label)
        return None if defn is None else defn.attr_text

    def merged_range(self, sheet, letter, row):
        """'B8:B9' when ``letter``+``row`` is a hidden part of merged cells, else None."""
        ws = self.wb[sheet]
        coord = f"{letter}{row}"
        for rng in ws.merged_cells.ranges:
            if coord in rng and coord != rng.start_cell.coordinate:
                return rng.coord
        return None

    def has_sheet(self, sheet):
        return sheet in self.wb.sheetnames

    def last_used_row(self, sheet):
        return self.wb[sheet].max_row

    def read_column(self, sheet, letter, first_row, last_row):
        col = col_index(letter)
        if last_row < first_row:
            return []
        # Straight from the cell dictionary: iter_rows would create an empty Cell for every gap
        # (8760 rows × every column read), which costs more than the reading.
        cells = self.wb[sheet]._cells
        values = [None if (cell := cells.get((row, col))) is None else cell.value
                  for row in range(first_row, last_row + 1)]
        if any(isinstance(v, str) and v.startswith("=") for v in values):
            values = self._computed(sheet, letter, first_row, values)
        return values

    def _computed(self, sheet, letter, first_row, values):
        """Replace formulas by the results the spreadsheet app stored with them, or, when there is
        none (openpyxl drops them when it saves, so after every in-place run), by the formula
        computed with the `formulas` engine (:mod:`alm_sheet.formula_cells`)."""
        if self._formulas is None:
            from .formula_cells import FormulaCells

            self._formulas = FormulaCells(self.wb, self._data_only, self.label)
        return [self._formulas.value(sheet, f"{letter}{first_row + k}") if isinstance(v, str) and v.startswith("=")
                else v for k, v in enumerate(values)]

    def _data_only(self):
        if self._cached is None:
            self._cached = open_workbook(self._path, data_only=True)
        return self._cached

    def write_column(self, sheet, letter, first_row, values, number_format=None, formula=False):
        ws = self.wb[sheet]
        col = col_index(letter)
        with gc_paused():
            self._write_cells(ws, col, first_row, values, number_format, formula)

    def _write_cells(self, ws, col, first_row, values, number_format, formula):
        from openpyxl.cell.cell import Cell
        from openpyxl.styles.cell_style import StyleArray

        cells = ws._cells
        fmt_id = None  # the number format's index, looked up once per column
        for k, value in enumerate(values):
            row = first_row + k
            cell = cells.get((row, col))
            if cell is None:
                cell = ws.cell(row=row, column=col)
            kind = type(value)
            if (kind is float or kind is int) and type(cell) is Cell:
                cell._value, cell.data_type = value, "n"  # what the value setter does for a number
            else:
                if isinstance(value, np.generic):
                    value = value.item()
                cell.value = value
                if isinstance(value, str) and not formula:
                    cell.data_type = "s"  # text stays text, even when it starts with '='
            if number_format:
                if fmt_id is None:
                    cell.number_format = number_format
                    fmt_id = cell._style.numFmtId
                else:  # what cell.number_format = ... does, without the per-cell lookup
                    if cell._style is None:
                        cell._style = StyleArray()
                    cell._style.numFmtId = fmt_id

    def clear(self, sheet, letters, first_row, last_row):
        ws = self.wb[sheet]
        cols = {col_index(letter) for letter in letters}
        # Only the cells that exist (ws.cell would create every cell of the range to empty it).
        for (row, col), cell in ws._cells.items():
            if col in cols and first_row <= row <= last_row:
                cell.value = None

    def add_sheet(self, sheet):
        """A fresh, empty sheet named ``sheet`` (replacing one of that name, at the same place)."""
        index = None
        if sheet in self.wb.sheetnames:
            index = self.wb.sheetnames.index(sheet)
            del self.wb[sheet]
        self.wb.create_sheet(sheet, index)

    def set_name(self, name, ref):
        from openpyxl.workbook.defined_name import DefinedName

        if name in self.wb.defined_names:
            del self.wb.defined_names[name]
        self.wb.defined_names[name] = DefinedName(name, attr_text=ref)


def _store(path, wb=None):
    path = Path(path)
    return OpenpyxlStore(wb if wb is not None else open_workbook(path), str(path), path)


def save_workbook(wb, target):
    """Save atomically (temp file in the target's folder, renamed on success).

    The zip is built in memory and written in one go: a zip file open on a disk that fills up
    fails a second time when it is garbage-collected ('Exception ignored in ZipFile.__del__').
    """
    import sys

    from lxml.etree import SerialisationError

    from .atomic import OutputError

    buffer = io.BytesIO()
    reason = None
    hook = sys.unraisablehook
    # openpyxl writes each sheet to a temp file first; when that disk is full, the half-closed
    # writers fail again when collected: keep those echoes quiet, the error below says it once.
    sys.unraisablehook = lambda unraisable: None
    try:
        with gc_paused():  # saving a big table writes every cell: see gc_paused
            wb.save(buffer)
    except (OSError, SerialisationError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
    finally:
        if reason is not None:
            gc.collect()  # the failed writers, now that no traceback holds them
        sys.unraisablehook = hook
    if reason is not None:
        raise OutputError(f"cannot write here: no room for the workbook's temporary files ({reason})",
                          where=str(target))
    with atomic_path(target) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(buffer.getbuffer())


def normalize_zip(data: bytes, fixed_core_time: bool = False) -> bytes:
    """Same members, same order, fixed member timestamps: identical inputs give identical bytes.

    openpyxl stamps docProps/core.xml with the save time; ``fixed_core_time`` replaces it too
    (for the template, which must be byte-reproducible).
    """
    import re

    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(data)) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            payload = src.read(info.filename)
            if fixed_core_time and info.filename == "docProps/core.xml":
                stamp = dt.datetime(*REPRODUCIBLE_TIME).strftime("%Y-%m-%dT%H:%M:%SZ").encode()
                payload = re.sub(rb"(<dcterms:modified[^>]*>)[^<]*(</dcterms:modified>)", rb"\g<1>" + stamp + rb"\g<2>",
                                 payload)
            member = zipfile.ZipInfo(info.filename, date_time=REPRODUCIBLE_TIME)
            member.compress_type = zipfile.ZIP_DEFLATED
            member.external_attr = 0o600 << 16
            dst.writestr(member, payload)
    return out.getvalue()


# --------------------------------------------------------------------------- read / optimize

def read_workbook(path):
    """(settings, hourly, info) from a workbook file."""
    return read_inputs(_store(path))


def read_levels(path) -> list[int]:
    """The board levels (``level_elastic``) of an optimized workbook, one int 0..20 per hour."""
    store = _store(path)
    values = read_output_column(store, "level_elastic")
    levels = []
    for k, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 <= v <= 20 or v != int(v):
            raise InputError(f"level {v!r} of hour {k} is not a whole number 0..20 (re-run 'alm-sheet optimize')",
                             where=store.label)
        levels.append(int(v))
    return levels


def read_named_values(path, name) -> list:
    """Values of any defined name (for scripts and other modules)."""
    return read_output_column(_store(path), name)


def optimize_workbook(path, out_path=None, solver="cbc", now=None) -> Plan:
    """Read ``path``, plan, write the results into the workbook (or a copy at ``out_path``)."""
    store = _store(path)
    if C.RESULTS_SHEET not in store.wb.sheetnames:
        _results_layout(store.wb.create_sheet(C.RESULTS_SHEET))  # deleted by the user: lay it out again
    plan = plan_store(store, solver, now)
    add_result_charts(store.wb, plan.n_hours)
    save_workbook(store.wb, out_path or path)
    return plan


def write_hourly_inputs(path, columns: dict, out_path=None):
    """Fill the hourly table (defined names ``hour_start``, ``price_da_per_mwh``, ...) and save.

    ``columns`` maps names to equal-length lists; names not given are left as they are, rows
    beyond the new length are cleared. The result is validated before it is written, so a
    workbook is never left with an inconsistent table.
    """
    store = _store(path)
    write_hourly_columns(store, columns)
    save_workbook(store.wb, out_path or path)


# --------------------------------------------------------------------------- charts

# Three charts side by side above the table, right of the summary (A..C, units spilling into D):
# anchored in row 2 (the title of A1 spills to the right), ending above the header row.
CHART_ANCHORS = ("E2", "I2", "M2")
CHART_SIZE_CM = (8.2, 10.2)  # height, width: 16 rows of 0.53 cm; four 13-wide columns


def add_result_charts(wb, n_hours):
    """Native line charts on the Results sheet (paper Figs. 3, 4 and 5); old ones are replaced.

    Temperatures (T at the end of each hour) are drawn at the hour's end, as in the report: their
    categories are the next row's hour start. Multi-day tables get dates, one label a day."""
    from openpyxl.chart import Reference

    from .charts import add_secondary_axis, hour_axis, line_chart, skip_labels

    ws = wb[C.RESULTS_SHEET]
    ws._charts = []
    first, last = C.RESULTS_FIRST_ROW, C.RESULTS_FIRST_ROW + n_hours - 1
    header = C.RESULTS_HEADER_ROW
    cats = Reference(ws, min_col=col_index("A"), min_row=first, max_row=last)
    ends = Reference(ws, min_col=col_index("A"), min_row=first + 1, max_row=last + 1)
    R = C.RESULT_BY_NAME
    x_format, skip = hour_axis(ws.cell(first, 1).value, ws.cell(last, 1).value, n_hours)

    def chart(title, y_title, names, anchor, y_min=None, categories=cats, x_title="Hour"):
        made = line_chart(ws, title, y_title, [col_index(R[n].letter) for n in names], header, last, categories,
                          x_title=x_title, x_format=x_format, y_min=y_min, size=CHART_SIZE_CM)
        skip_labels(made, skip)
        ws.add_chart(made, anchor)
        return made

    chart("AC power: elastic vs inelastic (Fig. 3)", "kW", ["power_elastic_kw", "power_inelastic_kw"],
          CHART_ANCHORS[0], 0)
    chart("Room temperature and comfort zone (Fig. 4)", "°F",
          ["temp_elastic_f", "temp_inelastic_f", "result_comfort_min_f", "result_comfort_max_f"], CHART_ANCHORS[1],
          categories=ends, x_title="End of hour")
    # No x title: LibreOffice repeats it above a chart with a secondary axis.
    power = chart("Elastic power against price (Fig. 5)", "kW", ["power_elastic_kw"], CHART_ANCHORS[2], 0,
                  x_title=None)
    add_secondary_axis(power, ws, [col_index(R["result_price"].letter)], header, last, f"Price ({_price_unit(wb)})")
    _results_print_layout(ws, last)


def _price_unit(wb) -> str:
    """The Inputs price unit as the charts name it ($/MWh unless the workbook says ¢/kWh)."""
    defn = wb.defined_names.get("price_unit")
    try:
        sheet, ref = defn.attr_text.replace("$", "").split("!")
        value = wb[sheet.strip("'")][ref].value
    except (AttributeError, KeyError, ValueError):
        value = None
    text = str(value or "").replace(" ", "").lower()
    return "¢/kWh" if text in ("¢/kwh", "c/kwh", "cents/kwh") else "$/MWh"


def input_print_layout(wb, n_hours):
    """Inputs one landscape page wide, Hourly one portrait page wide (its header on every page)."""
    from .printing import fit_to_page_width

    if C.INPUTS_SHEET in wb.sheetnames:
        inputs_print_layout(wb[C.INPUTS_SHEET])
    if C.HOURLY_SHEET in wb.sheetnames:
        from openpyxl.styles import Alignment

        hs = wb[C.HOURLY_SHEET]
        fit_to_page_width(hs, C.HOURLY_COLUMNS[-1].letter, C.HOURLY_FIRST_ROW + n_hours - 1,
                          landscape=False, title_rows=f"{C.HOURLY_HEADER_ROW}:{C.HOURLY_HEADER_ROW}")
        for col in C.HOURLY_COLUMNS:  # long headers on two lines, not cut by the next column
            hs[f"{col.letter}{C.HOURLY_HEADER_ROW}"].alignment = Alignment(wrap_text=True, vertical="bottom")
        hs.row_dimensions[C.HOURLY_HEADER_ROW].height = 30


def inputs_print_layout(inputs):
    """The Inputs sheet one landscape page wide, down to its last used row: Table I and, in the
    .xlsm/.ods templates, the buttons and the Button status / Board serial port cells below it."""
    from .printing import fit_to_page_width

    fit_to_page_width(inputs, "E", inputs.max_row, landscape=True)


def _results_print_layout(ws, last_row):
    from .printing import fit_to_page_width

    input_print_layout(ws.parent, last_row - C.RESULTS_FIRST_ROW + 1)
    ws.row_dimensions[C.RESULTS_HEADER_ROW].height = 30  # the wrapped two-line headers, not over row 17
    # The plan's columns and, right of its note, what the board runs of it (N..Q): one page wide.
    fit_to_page_width(ws, C.RESULT_COLUMNS[-1].letter, max(last_row, C.RESULTS_HEADER_ROW), landscape=True,
                      title_rows=f"{C.RESULTS_HEADER_ROW}:{C.RESULTS_HEADER_ROW}")


# --------------------------------------------------------------------------- template


def build_template(hours=None, prices=None, t_out=None, settings_overrides=None, rt_prices=None):
    """A fresh openpyxl Workbook laid out as the contract says (optionally filled with a table)."""
    import openpyxl
    from openpyxl.styles import Alignment, Font, PatternFill
    from openpyxl.workbook.defined_name import DefinedName

    if hours is None:
        # A mild ERCOT day, so that 'new' then 'optimize' works at once.
        from .data import template_day

        hours, prices, t_out = template_day()
    wb = openpyxl.Workbook()
    wb.properties.creator = "alm-sheet"
    wb.properties.created = dt.datetime(*REPRODUCIBLE_TIME)
    wb.properties.modified = dt.datetime(*REPRODUCIBLE_TIME)
    bold = Font(bold=True)
    title = Font(bold=True, size=14)
    input_fill = PatternFill("solid", fgColor="FFF2CC")
    wrap = Alignment(wrap_text=True, vertical="top")

    ws = wb.active
    ws.title = C.INPUTS_SHEET
    ws["A1"] = "alm-sheet — price-responsive AC schedule: inputs"
    ws["A1"].font = title
    ws["A2"] = ("Yellow cells are inputs. Edit them and the Hourly sheet, then run 'alm-sheet optimize' "
                "(or press Optimize). Every cell has a defined name (Formulas ▸ Name Manager).")
    header_row = C.INPUTS_FIRST_ROW - 1
    for letter, text in zip("ABCDE", ("Setting", "Value", "Unit", "Help", "Name")):
        ws[f"{letter}{header_row}"] = text
        ws[f"{letter}{header_row}"].font = bold
    overrides = settings_overrides or {}
    for i, scalar in enumerate(C.SCALARS):
        row = C.INPUTS_FIRST_ROW + i
        ws[f"A{row}"] = scalar.label
        value = overrides.get(scalar.name, scalar.default)
        cell = ws[f"B{row}"]
        cell.value = value
        if isinstance(value, str):
            cell.data_type = "s"
        cell.fill = input_fill
        ws[f"C{row}"] = scalar.unit
        ws[f"D{row}"] = scalar.help
        ws[f"D{row}"].alignment = wrap
        ws[f"E{row}"] = scalar.name
        wb.defined_names[scalar.name] = DefinedName(scalar.name, attr_text=C.scalar_ref(scalar.name))
    table_row = C.INPUTS_FIRST_ROW + len(C.SCALARS) + 2
    ws[f"A{table_row}"] = "Table I of the paper: model parameters"
    ws[f"A{table_row}"].font = bold
    table = (
        ("Factor of inertia ε", "0.8", "dimensionless; T(k+1) = ε·T(k) + (1−ε)·(Tout(k) + γ·P(k))"),
        ("Thermal gain γ", "−1.5 °F/kW", "negative for cooling"),
        ("Rated power Pmax", "20 kW", "80,000 Btu/h unit"),
        ("Comfort zone", "70–75 °F", "the user's choice"),
        ("Time step", "1 h", "horizon = number of hourly rows (24 by default)"),
        ("Outdoor coupling β, heat gain g", "1, 0 °F", "not in the paper: T(k+1) = ε·T(k) + (1−ε)·(β·Tout(k) + "
                                                        "γ·P(k) + g); β = 1, g = 0 is the paper's model"),
    )
    for j, (a, b, c) in enumerate(table, start=1):
        ws[f"A{table_row + j}"], ws[f"B{table_row + j}"], ws[f"D{table_row + j}"] = a, b, c
    ws.column_dimensions["A"].width = 30
    ws.column_dimensions["B"].width = 18
    ws.column_dimensions["C"].width = 16
    ws.column_dimensions["D"].width = 90
    ws.column_dimensions["E"].width = 28

    hs = wb.create_sheet(C.HOURLY_SHEET)
    hs["A1"] = "Hourly table: one row per hour (1 to 8784 rows). Prices in the unit set on the Inputs sheet."
    hs["A1"].font = bold
    hs["A2"] = "Empty optional cells use the constants of the Inputs sheet."
    for col in C.HOURLY_COLUMNS:
        cell = hs[f"{col.letter}{C.HOURLY_HEADER_ROW}"]
        cell.value = col.header
        cell.font = bold
        hs.column_dimensions[col.letter].width = 22
        wb.defined_names[col.name] = DefinedName(col.name, attr_text=C.hourly_ref(col.name))
    hs.freeze_panes = f"A{C.HOURLY_FIRST_ROW}"
    for k, (h, p, t) in enumerate(zip(hours, prices, t_out)):
        row = C.HOURLY_FIRST_ROW + k
        hs[f"A{row}"] = h
        if isinstance(h, dt.datetime):
            hs[f"A{row}"].number_format = "yyyy-mm-dd hh:mm"
        hs[f"B{row}"] = p
        hs[f"D{row}"] = t
        if rt_prices is not None and rt_prices[k] is not None:
            hs[f"C{row}"] = rt_prices[k]

    _results_layout(wb.create_sheet(C.RESULTS_SHEET))
    # The charts come with the template, so a spreadsheet button only moves their ranges.
    add_result_charts(wb, max(1, len(hours)))
    return wb


def _results_layout(rs):
    """Titles, labels and headers of an empty Results sheet."""
    from openpyxl.styles import Alignment, Font

    bold = Font(bold=True)
    rs["A1"] = "Results (written by alm-sheet optimize; do not edit)"
    rs["A1"].font = Font(bold=True, size=14)
    for name, label, unit in C.SUMMARY:
        row = C.SUMMARY_ROW[name]
        rs[f"A{row}"] = label
        rs[f"C{row}"] = unit
    label_l, _, unit_l = C.BOARD_SUMMARY_LETTERS
    for name, label, unit in C.BOARD_SUMMARY:
        row = C.BOARD_SUMMARY_ROW[name]
        rs[f"{label_l}{row}"] = label
        rs[f"{unit_l}{row}"] = unit or None
    for out in C.RESULT_COLUMNS:
        cell = rs[f"{out.letter}{C.RESULTS_HEADER_ROW}"]
        cell.value = out.header
        cell.font = bold
        cell.alignment = Alignment(wrap_text=True)
        rs.column_dimensions[out.letter].width = 13
    rs.column_dimensions["A"].width = 24
    rs.column_dimensions["B"].width = 20
    rs.column_dimensions["M"].width = 60
    rs.freeze_panes = f"A{C.RESULTS_FIRST_ROW}"


def write_template(target, **kwargs):
    buffer = io.BytesIO()
    build_template(**kwargs).save(buffer)
    with atomic_path(target) as tmp:
        tmp.write_bytes(normalize_zip(buffer.getvalue(), fixed_core_time=True))


def template_bytes() -> bytes:
    """The template as written by ``alm-sheet new``: the same bytes on every run."""
    buffer = io.BytesIO()
    build_template().save(buffer)
    return normalize_zip(buffer.getvalue(), fixed_core_time=True)


def new_workbook(target, overwrite=False):
    target = Path(target)
    if target.exists() and not overwrite:
        raise InputError("already exists; use --force to overwrite it", where=str(target))
    if target.suffix.lower() not in (".xlsx",):
        raise InputError("give a name ending in .xlsx (the template), .xlsm (with Excel buttons) or .ods (with "
                         "Calc buttons)", where=str(target))
    with atomic_path(target) as tmp:
        tmp.write_bytes(template_bytes())

