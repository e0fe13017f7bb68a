"""FLEET.csv: one row per home.

Columns (header on line 1; order free; units in the names)::

    home_id, epsilon, gamma_f_per_kw, outdoor_coupling, heat_gain_f, p_max_kw,
    comfort_min_f, comfort_max_f, t_set_f, location, station [, t_initial_f] [, settings_workbook]

- ``outdoor_coupling`` (β, 0..1) and ``heat_gain_f`` (g, °F) are those of the generalized model
  ``T(k+1) = ε·T(k) + (1−ε)·(β·Tout(k) + γ·P(k) + g)``; empty or absent: 1 and 0 (the paper).
- ``t_initial_f``: empty or absent: ``t_set_f`` (a workbook home: the workbook's ``t_initial_f``).
- ``station``: empty: the usual station of the location (``alm_sheet.backtest.DEFAULT_STATION``).
- ``settings_workbook``: a workbook whose Inputs describe the home (ε, γ, limits, comfort, ramp,
  part load, penalty, comfort mode); every *filled* cell of the row overrides the workbook's value,
  so such a row needs only ``home_id``, ``location`` and the path (relative to FLEET.csv).

A bad row (a number that is not one, ε outside (0, 1), comfort_min > comfort_max, a room
temperature outside 40..130 °F (``INDOOR_RANGE_F``; 5..40 is named as °C), a duplicate home_id,
an unreadable workbook, ...) becomes a :class:`BadHome` naming the file and line; it is
reported, never dropped, and the other homes still run. Only a file that cannot be read at all or
lacks a required column is an :class:`~alm_sheet.errors.InputError` for the whole run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from ..csvtext import csv_rows
from ..errors import AlmSheetError, InputError
from ..settings import Settings

NUMBER_COLUMNS = ("epsilon", "gamma_f_per_kw", "outdoor_coupling", "heat_gain_f", "p_max_kw", "comfort_min_f",
                  "comfort_max_f", "t_set_f", "t_initial_f")
COLUMNS = ("home_id", "epsilon", "gamma_f_per_kw", "outdoor_coupling", "heat_gain_f", "p_max_kw", "comfort_min_f",
           "comfort_max_f", "t_set_f", "location", "station", "t_initial_f", "settings_workbook")
# Needed in the header; outdoor_coupling, heat_gain_f, station, t_initial_f and settings_workbook may be absent.
REQUIRED = ("home_id", "location")
REQUIRED_WITHOUT_WORKBOOK = ("epsilon", "gamma_f_per_kw", "p_max_kw", "comfort_min_f", "comfort_max_f", "t_set_f")
DEFAULTS = {"outdoor_coupling": 1.0, "heat_gain_f": 0.0}
# A room's temperature, °F: a row outside is a typo (200) or °C (21); the workbook's °C band
# (alm_sheet.sheetio.CELSIUS_INDOOR, 5..40) gets the °C hint. A fleet row is refused, not
# warned about: one home in °C would run with thousands of °F·h and skew the fleet's totals.
INDOOR_RANGE_F = (40.0, 130.0)
INDOOR_COLUMNS = ("comfort_min_f", "comfort_max_f", "t_set_f", "t_initial_f")


@dataclass(frozen=True)
class Home:
    """One home of the fleet. ``settings`` has β = 1, g = 0: the home's own β and g are kept here
    and enter the model through the driving temperature (see :mod:`alm_sheet.fleet.simulate`)."""

    home_id: str
    line: int  # line of FLEET.csv
    settings: Settings
    outdoor_coupling: float  # β, dimensionless
    heat_gain_f: float  # g, °F
    location: str
    station: Optional[str]  # None: the location's usual station


@dataclass(frozen=True)
class BadHome:
    """A home that did not run: where it is and why (one line, as the CLI prints it)."""

    home_id: str
    line: int
    where: str  # "FLEET.csv, line 7"
    message: str

    def __str__(self):
        who = f" (home {self.home_id})" if self.home_id else ""
        return f"{self.where}{who}: {self.message}"


@dataclass
class FleetFile:
    path: str
    homes: list  # of Home, in file order
    bad: list  # of BadHome, in file order


def _number(text, column):
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{column} {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{column} {text!r} is not a finite number")
    return value


def _workbook_settings(path: Path, cache: dict) -> Settings:
    """The Inputs of a settings workbook (read once per path); AlmSheetError names its cell."""
    key = str(path.resolve())
    if key not in cache:
        try:
            from ..sheetio import read_settings
            from ..workbook import _store

            cache[key] = read_settings(_store(path))[0]
        except AlmSheetError as exc:
            cache[key] = exc
    value = cache[key]
    if isinstance(value, AlmSheetError):
        raise value
    return value


def read_fleet(path) -> FleetFile:
    """Read FLEET.csv (see module doc). Returns the good homes and the bad rows, in file order."""
    path = Path(path)
    reader, header = csv_rows(path)
    if not any(header):
        raise InputError("is empty (expected a header line home_id,epsilon,...)", where=f"{path}, line 1")
    unknown = [h for h in header if h not in COLUMNS]
    if unknown:
        raise InputError(f"unknown column {unknown[0]!r} (columns: {', '.join(COLUMNS)})", where=f"{path}, line 1")
    dupes = sorted({h for h in header if header.count(h) > 1})
    if dupes:
        raise InputError(f"column {dupes[0]!r} appears twice", where=f"{path}, line 1")
    missing = [c for c in REQUIRED if c not in header]
    if "settings_workbook" not in header:
        missing += [c for c in REQUIRED_WITHOUT_WORKBOOK if c not in header]
    if missing:
        raise InputError(f"the header lacks {', '.join(missing)}", where=f"{path}, line 1")

    homes, bad, seen, books = [], [], {}, {}
    for lineno, row in enumerate(reader, start=2):
        if not row or not "".join(row).strip():
            continue
        where = f"{path}, line {lineno}"
        cells = {h: (row[i].strip() if i < len(row) else "") for i, h in enumerate(header)}
        home_id = cells.get("home_id", "")
        try:
            if len(row) > len(header):
                raise ValueError(f"expected {len(header)} fields, found {len(row)}")
            if not home_id:
                raise ValueError("home_id is empty")
            if home_id in seen:
                raise ValueError(f"home_id {home_id!r} is also on line {seen[home_id]}")
            seen[home_id] = lineno
            homes.append(_home(path, lineno, cells, books))
        except (ValueError, AlmSheetError) as exc:
            bad.append(BadHome(home_id, lineno, where, str(exc)))
    if not homes and not bad:
        raise InputError("has no homes (only a header)", where=str(path))
    return FleetFile(str(path), homes, bad)


def _check_indoor(settings: Settings):
    """ValueError for an indoor temperature outside INDOOR_RANGE_F (with a °C hint)."""
    from ..sheetio import CELSIUS_INDOOR

    lo, hi = INDOOR_RANGE_F
    for name in INDOOR_COLUMNS:
        value = float(getattr(settings, name))
        if not lo <= value <= hi:
            hint = (f": °C? The model works in °F ({value:g} °C = {value * 1.8 + 32:.1f} °F)"
                    if CELSIUS_INDOOR[0] <= value <= CELSIUS_INDOOR[1] else "")
            raise ValueError(f"{name} {value:g} is not a plausible room temperature ({lo:g} to {hi:g} °F){hint}")


def _home(path: Path, lineno: int, cells: dict, books: dict) -> Home:
    values = {c: _number(cells[c], c) for c in NUMBER_COLUMNS if cells.get(c, "")}
    book = cells.get("settings_workbook", "")
    if book:
        book_path = Path(book) if Path(book).is_absolute() else path.parent / book
        base = _workbook_settings(book_path, books)
        beta = values.pop("outdoor_coupling", getattr(base, "outdoor_coupling", 1.0))
        gain = values.pop("heat_gain_f", getattr(base, "heat_gain_f", 0.0))
    else:
        missing = [c for c in REQUIRED_WITHOUT_WORKBOOK if c not in values]
        if missing:
            raise ValueError(f"{', '.join(missing)} {'is' if len(missing) == 1 else 'are'} empty")
        base = Settings()
        beta = values.pop("outdoor_coupling", DEFAULTS["outdoor_coupling"])
        gain = values.pop("heat_gain_f", DEFAULTS["heat_gain_f"])
    if "t_initial_f" not in values and not book:
        values["t_initial_f"] = values["t_set_f"]  # a workbook home starts where its workbook says
    location = cells.get("location", "")
    if not location:
        raise ValueError("location is empty")
    # β and g are validated by Settings (its ranges), then kept outside: the LP sees them through
    # the driving temperature β·Tout + g (passed as t_out with β = 1, g = 0; see simulate.py).
    full = base.with_values(**values, outdoor_coupling=beta, heat_gain_f=gain, price_unit="$/MWh")
    try:
        full.validate()
    except InputError as exc:
        raise ValueError(exc.message) from None
    _check_indoor(full)
    settings = full.with_values(outdoor_coupling=1.0, heat_gain_f=0.0)
    return Home(cells["home_id"], lineno, settings, float(beta), float(gain), location,
                cells.get("station", "") or None)
