"""The openpyxl edge of ``fit``: the four model Inputs and the ``Model`` sheet.

Inputs: ``epsilon``, ``gamma_f_per_kw``, ``outdoor_coupling``, ``heat_gain_f`` are written through
their defined names. A workbook made before β and g existed gets the two rows (label, value,
unit, help, name, as the template lays them out) in the first free rows under the settings, and
their defined names. When γ could not be identified (the fit sits on γ = 0) the Inputs are left
as they are: a workbook with γ = 0 could not be optimized.

Model sheet: the estimates with their 95 % intervals, the held-out errors next to persistence,
the hours used and the quality verdict (defined names ``fit_*``), the warnings, and per held-out
hour the measured temperature against the one-step and 24-h free-run predictions, with a native
line chart of them.
"""

from __future__ import annotations

import math

import numpy as np

from .. import contract as C
from ..charts import line_chart
from ..errors import InputError
from ..sheetio import col_index, parse_ref
from .fit import FitReport, hour_starts_local

MODEL_SHEET = "Model"
TABLE_HEADER_ROW = 30  # room above for up to 11 lines of warnings and notes
# (defined name, label, unit, help): the rows added to an Inputs sheet that lacks them.
# (defined name, label, unit, help) as the template lays them out (``contract.SCALARS``, where
# they are the last rows); used for a workbook made before β and g existed.
NEW_INPUTS = (
    ("outdoor_coupling", "Outdoor coupling β", "0..1",
     "Weight of outdoor air in the model T(k+1) = ε·T(k) + (1−ε)·(β·Tout(k) + γ·P(k) + g). "
     "1: the paper's model; a well-insulated home can be far lower (0.05–0.5)."),
    ("heat_gain_f", "Heat gain g", "°F",
     "Balance offset of the model: with the AC off the room relaxes toward β·Tout + g. 0: the paper's "
     "model; with a small β it is tens of °F (sun, people, appliances; e.g. 68 °F with β = 0.06). "
     "Per-hour values in the Hourly sheet override it."),
)


def _input_specs():
    """The rows for β and g: from the contract when it defines them, else :data:`NEW_INPUTS`."""
    specs = []
    for spec in NEW_INPUTS:
        scalar = C.SCALAR_BY_NAME.get(spec[0])
        specs.append((scalar.name, scalar.label, scalar.unit, scalar.help) if scalar is not None else spec)
    return tuple(specs)


MODEL_NAMES = ("fit_epsilon", "fit_gamma_f_per_kw", "fit_outdoor_coupling", "fit_heat_gain_f", "fit_rmse_1h_f",
               "fit_rmse_24h_f", "fit_rmse_24h_persistence_f", "fit_hours", "fit_quality")


def inputs_writable(report: FitReport):
    """(True, '') when the fitted values make a valid workbook, else (False, why)."""
    m = report.model
    if not m.gamma_f_per_kw < 0:
        return False, "γ could not be identified (the fit sits on γ = 0)"
    if not abs(m.heat_gain_f) <= 200:
        return False, f"g = {m.heat_gain_f:.1f} °F is outside the workbook's −200..200 °F"
    return True, ""


def write_inputs(wb, report: FitReport, label):
    """Set the four model inputs in an openpyxl workbook (adding β and g rows when missing)."""
    m = report.model
    values = {"epsilon": m.epsilon, "gamma_f_per_kw": m.gamma_f_per_kw, "outdoor_coupling": m.outdoor_coupling,
              "heat_gain_f": m.heat_gain_f}
    missing = [spec for spec in _input_specs() if spec[0] not in wb.defined_names]
    if missing:
        _add_input_rows(wb, missing, label)
    for name, value in values.items():
        sheet, letter, row = _cell_of(wb, name, label)
        wb[sheet][f"{letter}{row}"].value = float(value)


def cell_of(wb, name, label):
    """(sheet, column letter, row) of the cell a defined name points at; InputError naming ``label``."""
    return _cell_of(wb, name, label)


def _cell_of(wb, name, label):
    defn = wb.defined_names.get(name)
    parsed = parse_ref(defn.attr_text) if defn is not None else None
    if parsed is None or parsed[0] not in wb.sheetnames:
        raise InputError(f"defined name '{name}' is missing or does not point at a cell (is this an alm-sheet "
                         f"workbook? 'alm-sheet new' writes one)", where=label)
    return parsed[0], parsed[1], parsed[2]


def _add_input_rows(wb, specs, label):
    from openpyxl.styles import Alignment, PatternFill
    from openpyxl.workbook.defined_name import DefinedName

    if C.INPUTS_SHEET not in wb.sheetnames:
        raise InputError(f"sheet '{C.INPUTS_SHEET}' is missing", where=label)
    ws = wb[C.INPUTS_SHEET]
    rows = [_cell_of(wb, s.name, label)[2] for s in C.SCALARS if s.name in wb.defined_names
            and _cell_of(wb, s.name, label)[0] == C.INPUTS_SHEET]
    if not rows:
        raise InputError(f"no setting of the '{C.INPUTS_SHEET}' sheet has its defined name (is this an alm-sheet "
                         f"workbook?)", where=label)
    row = max(rows) + 1  # right under the last setting, as the template puts them

    def empty(r):
        return all(ws[f"{c}{r}"].value in (None, "") for c in "ABCDE")

    while not (empty(row) and empty(row + len(specs) - 1)):
        row += 1
    for j, (name, text, unit, help_text) in enumerate(specs):
        r = row + j
        ws[f"A{r}"], ws[f"C{r}"], ws[f"D{r}"], ws[f"E{r}"] = text, unit, help_text, name
        ws[f"D{r}"].alignment = Alignment(wrap_text=True, vertical="top")
        ws[f"B{r}"].fill = PatternFill("solid", fgColor="FFF2CC")
        wb.defined_names[name] = DefinedName(name, attr_text=C.absolute(C.INPUTS_SHEET, "B", r))


def write_model_sheet(wb, report: FitReport, zone=None, inputs_note=""):
    """(Re)create the Model sheet with its defined names and chart."""
    from openpyxl.chart import Reference
    from openpyxl.styles import Alignment, Font
    from openpyxl.workbook.defined_name import DefinedName

    index = None
    if MODEL_SHEET in wb.sheetnames:
        index = wb.sheetnames.index(MODEL_SHEET)
        del wb[MODEL_SHEET]
    ws = wb.create_sheet(MODEL_SHEET, index)
    bold = Font(bold=True)
    m = report.model
    ws["A1"] = "Room model fitted from a log (written by alm-sheet fit; do not edit)"
    ws["A1"].font = Font(bold=True, size=14)
    ws["A2"] = ("T(k+1) = ε·T(k) + (1−ε)·(β·Tout(k) + γ·P(k) + g), fitted by constrained least squares on "
                f"{m.n_hours} hourly transitions; 95 % intervals by the delta method.")
    for j, text in enumerate(("Quantity", "Value", "95 % low", "95 % high", "Unit"), start=1):
        ws.cell(row=3, column=j, value=text).font = bold

    def name(cell_name, row):
        wb.defined_names[cell_name] = DefinedName(cell_name, attr_text=C.absolute(MODEL_SHEET, "B", row))

    rows = (("fit_epsilon", "Factor of inertia ε", "epsilon", "–", "0.0000"),
            ("fit_gamma_f_per_kw", "Thermal gain γ", "gamma_f_per_kw", "°F/kW", "0.000"),
            ("fit_outdoor_coupling", "Outdoor coupling β", "outdoor_coupling", "–", "0.0000"),
            ("fit_heat_gain_f", "Heat gain g", "heat_gain_f", "°F", "0.00"))
    for i, (cell_name, text, param, unit, fmt) in enumerate(rows, start=4):
        lo, hi = m.intervals[param]
        ws.cell(row=i, column=1, value=text + (" (at its bound)" if param in m.at_bound else ""))
        for col, v in ((2, m.params[param]), (3, lo), (4, hi)):
            ws.cell(row=i, column=col, value=_num(v)).number_format = fmt
        ws.cell(row=i, column=5, value=unit)
        name(cell_name, i)
    scope = "in-sample" if report.in_sample else f"held-out last {report.holdout_hours} h"
    quality = (
        ("fit_rmse_1h_f", f"One hour ahead, RMSE ({scope})", report.rmse_1h_f, "°F"),
        ("fit_rmse_1h_persistence_f", "One hour ahead, persistence rule (T stays), RMSE", report.rmse_1h_persistence_f,
         "°F"),
        ("fit_rmse_24h_f", f"24-h free run, RMSE ({scope})", report.rmse_24h_f, "°F"),
        ("fit_rmse_24h_persistence_f", "24-h free run, persistence rule (T stays), RMSE",
         report.rmse_24h_persistence_f, "°F"),
        ("fit_hours", "Hourly transitions fitted", m.n_hours, "h"),
        ("fit_residual_sigma_f", "Residual standard deviation", m.sigma_f, "°F"),
        ("fit_sensor_noise_f", "Room sensor noise (estimated from the residuals, compensated for)", m.sensor_noise_f,
         "°F"),
        ("fit_quality", "Quality (good / weak / poor)", report.quality, ""),
    )
    for i, (cell_name, text, value, unit) in enumerate(quality, start=9):
        ws.cell(row=i, column=1, value=text)
        cell = ws.cell(row=i, column=2, value=_num(value) if not isinstance(value, str) else value)
        if isinstance(value, str):
            cell.data_type = "s"
        elif isinstance(value, float):
            cell.number_format = "0.000"
        ws.cell(row=i, column=5, value=unit)
        name(cell_name, i)
    row = 9 + len(quality) + 1
    texts = [("Warning: " + w) for w in report.warnings] + list(report.notes[:4])
    if inputs_note:
        texts.append(inputs_note)
    texts.append("Logs: " + ", ".join(report.sources))
    for text in texts[: TABLE_HEADER_ROW - row - 1]:
        c = ws.cell(row=row, column=1, value=text)
        c.data_type = "s"
        row += 1

    zone_name = getattr(zone, "key", None) or "UTC"
    headers = (f"Time of T(k+1) ({zone_name})", "Measured T(k+1) (°F)", "One hour ahead (°F)", "24-h free run (°F)",
               "Persistence (°F)", "Outdoor temp. (°F)", "AC power (kW)")
    for j, text in enumerate(headers, start=1):
        c = ws.cell(row=TABLE_HEADER_ROW, column=j, value=text)
        c.font = bold
        c.alignment = Alignment(wrap_text=True)
    scored = np.flatnonzero(np.isfinite(report.one_step_pred))
    starts = hour_starts_local(report, zone)
    h = report.hourly
    first = TABLE_HEADER_ROW + 1
    for i, k in enumerate(scored):
        r = first + i
        end = starts[k + 1] if k + 1 < len(starts) else None
        ws.cell(row=r, column=1, value=end).number_format = "yyyy-mm-dd hh:mm"
        for col, v, fmt in ((2, h.temp_f[k + 1], "0.00"), (3, report.one_step_pred[k], "0.00"),
                            (4, report.free_run_pred[k], "0.00"), (5, report.persistence_pred[k], "0.00"),
                            (6, h.t_out_f[k], "0.0"), (7, h.power_kw[k], "0.00")):
            ws.cell(row=r, column=col, value=_num(v)).number_format = fmt
    ws.column_dimensions["A"].width = 52
    for letter in "BCDEFG":
        ws.column_dimensions[letter].width = 14
    if scored.size:
        last = first + scored.size - 1
        cats = Reference(ws, min_col=1, min_row=first, max_row=last)
        # Persistence too: the line the model has to beat.
        chart = line_chart(ws, f"Measured vs predicted room temperature ({scope})", "°F",
                           [col_index("B"), col_index("C"), col_index("D"), col_index("E")], TABLE_HEADER_ROW, last,
                           cats, x_title="Hour", x_format="mm-dd hh:mm", size=(8.5, 18))
        # One date label a day (a week of hourly labels ran into each other).
        chart.x_axis.tickLblSkip = chart.x_axis.tickMarkSkip = 24 if scored.size > 48 else 6
        ws.add_chart(chart, "I3")
    # Printed one page wide (landscape): the chart beside the table is not split across pages.
    ws.page_setup.orientation = "landscape"
    ws.page_setup.fitToWidth, ws.page_setup.fitToHeight = 1, 0
    from openpyxl.worksheet.properties import PageSetupProperties

    ws.sheet_properties.pageSetUpPr = PageSetupProperties(fitToPage=True)
    return ws


def _num(v):
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None
