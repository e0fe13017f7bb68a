"""Evaluate the formulas of input cells that carry no stored result, with the `formulas` engine.

A spreadsheet app stores each formula's last result next to it; openpyxl keeps the formula when it
saves but drops that result. A workbook that ``optimize`` wrote in place therefore still holds the
user's ``=B9*1.1`` in an input cell, without its value. This module computes such a cell from the
workbook itself: the formula is parsed and compiled by `formulas` (a maintained Excel formula
engine), and every cell, range or defined name it refers to is read from the workbook, using the
stored result of a referenced formula cell when there is one and evaluating it the same way when not.
Only the cells a formula needs are visited, so a 8784-row table costs nothing extra.
"""

from __future__ import annotations

import datetime as dt
import re

from .errors import InputError

_RANGE = re.compile(r"^\$?([A-Z]{1,3})\$?(\d+)(?::\$?([A-Z]{1,3})\$?(\d+))?$")


class FormulaCells:
    """Values of formula cells of an openpyxl workbook (``wb``: loaded with formulas; ``cached``: a
    callable giving the data_only copy, loaded only when a stored result is looked up)."""

    def __init__(self, wb, cached, label):
        self.wb = wb
        self._cached = cached
        self.label = label
        self._compiled = {}
        self._values = {}
        self._busy = set()
        self._saw_date = False  # the formula being evaluated refers to a date-time cell
        self._sheets = {name.upper(): name for name in wb.sheetnames}

    # ----------------------------------------------------------------- public
    def value(self, sheet: str, coord: str):
        """The value of ``sheet!coord``: the stored result of its formula, else the formula evaluated."""
        key = (sheet, coord)
        if key in self._values:
            return self._values[key]
        cell = self.wb[sheet][coord]
        raw = cell.value
        if cell.data_type != "f" or not _is_formula(raw):  # text that merely starts with '=' stays text
            return raw
        stored = self._cached()[sheet][coord].value
        if stored is None:
            stored = self._evaluate(sheet, coord, raw, cell)
        self._values[key] = stored
        return stored

    # ----------------------------------------------------------------- evaluation
    def _where(self, sheet, coord):
        return f"{self.label}: {sheet}!{coord}"

    def _evaluate(self, sheet, coord, formula, cell):
        import numpy as np
        from formulas.tokens.operand import XlError

        key = (sheet, coord)
        if key in self._busy:
            raise InputError(f"its formula {formula[:40]!r} refers to itself (a circular reference)",
                             where=self._where(sheet, coord))
        self._busy.add(key)
        outer, self._saw_date = getattr(self, "_saw_date", False), False  # per formula, nested ones too
        try:
            func = self._compile(formula, sheet, coord)
            args = [self._operand(name, sheet, coord, formula) for name in func.inputs]
            from_dates = self._saw_date
            result = func(*args)
        finally:
            self._busy.discard(key)
            self._saw_date = outer
        result = np.asarray(result, dtype=object)
        value = result.ravel()[0] if result.size else None
        if isinstance(value, XlError):
            raise InputError(f"its formula {formula[:40]!r} gives {value} here", where=self._where(sheet, coord))
        if isinstance(value, np.generic):
            value = value.item()
        if isinstance(value, str) and value == "empty":  # schedula's EMPTY: a reference to an empty cell
            value = None
        from openpyxl.styles.numbers import is_date_format

        if (is_date_format(cell.number_format) or from_dates) and isinstance(value, (int, float)) \
                and not isinstance(value, bool) and 0 < value < 2958466:
            from openpyxl.utils.datetime import from_excel

            # =A4+1/24 is a date serial with float noise: to the second, as a spreadsheet shows it.
            value = from_excel(round(value * 86400) / 86400)
        return value

    def _compile(self, formula, sheet, coord):
        if formula not in self._compiled:
            import formulas

            try:
                self._compiled[formula] = formulas.Parser().ast(formula)[1].compile()
            except Exception as exc:  # noqa: BLE001 - the parser raises several types for bad text
                raise InputError(f"holds the formula {formula[:40]!r}, which cannot be computed here "
                                 f"({type(exc).__name__}); type its value instead",
                                 where=self._where(sheet, coord)) from None
        return self._compiled[formula]

    def _operand(self, name, sheet, coord, formula):
        """The value (one cell) or the 2-D array (a range) a formula input names."""
        import numpy as np
        import schedula as sh

        ref_sheet, ref = sheet, name
        if "!" in name:
            head, ref = name.rsplit("!", 1)
            ref_sheet = self._sheets.get(head.strip("'").upper())
            if ref_sheet is None:
                raise InputError(f"its formula {formula[:40]!r} refers to a sheet that is not there ({head})",
                                 where=self._where(sheet, coord))
        match = _RANGE.match(ref)
        if match is None:  # a defined name
            defn = next((d for n, d in self.wb.defined_names.items() if n.upper() == name.upper()), None)
            if defn is None or "!" not in (defn.attr_text or ""):
                raise InputError(f"its formula {formula[:40]!r} uses the name {name}, which does not name cells",
                                 where=self._where(sheet, coord))
            head, ref = defn.attr_text.lstrip("=").rsplit("!", 1)
            ref_sheet = self._sheets.get(head.strip("'").upper())
            match = _RANGE.match(ref.replace("$", ""))
            if ref_sheet is None or match is None:
                raise InputError(f"its formula {formula[:40]!r} uses the name {name} ({defn.attr_text}), "
                                 f"which cannot be read", where=self._where(sheet, coord))
        c1, r1, c2, r2 = match.groups()
        c2, r2 = c2 or c1, r2 or r1
        from openpyxl.utils import column_index_from_string, get_column_letter

        cols = range(column_index_from_string(c1), column_index_from_string(c2) + 1)
        rows = range(int(r1), int(r2) + 1)

        def one(r, c):
            v = self.value(ref_sheet, f"{get_column_letter(c)}{r}")
            if v is None:
                return sh.EMPTY
            if isinstance(v, dt.datetime):
                from openpyxl.utils.datetime import to_excel

                self._saw_date = True  # a date plus a number is a date (=A4+1/24)
                return to_excel(v)
            return v

        if len(cols) == 1 and len(rows) == 1:
            return one(rows[0], cols[0])
        return np.array([[one(r, c) for c in cols] for r in rows], dtype=object)


def _is_formula(value) -> bool:
    return isinstance(value, str) and value.startswith("=") and len(value) > 1
