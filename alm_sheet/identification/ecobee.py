"""Reader for the ecobee web-portal export ("download data" report), in its exact layout.

The file starts with a few metadata lines beginning with ``#,`` (``#,Thermostat,name,...``,
``#,Start,date,...``), a line of bare commas, then the header::

    Date,Time,System Setting,System Mode,Calendar Event,Program Mode,Cool Set Temp (F),
    Heat Set Temp (F),Current Temp (F),Current Humidity (%RH),Outdoor Temp (F),Wind Speed (km/h),
    Cool Stage 1 (sec),Heat Stage 1 (sec),Fan (sec),DM Offset,Thermostat Temperature (F),...

followed by one column per remote sensor (names chosen by the owner). Rows are 5 minutes apart,
dates like ``7/9/2016`` (month/day/year), times like ``0:05:00``, in the thermostat's local time
with no offset: the zone comes from ``--tz``. Rows where the thermostat reported nothing (only the
outdoor values filled) and trailing rows of bare commas are normal.

Used: ``Current Temp (F)`` (what the thermostat controls on: its sensors' average) as the room
temperature, ``Outdoor Temp (F)``, and ``Cool Stage 1 (sec)`` (seconds of compressor cooling in the
row) times the rated power as the AC power. Rows in which ``Heat Stage 1 (sec)`` is above 0 get no
power (the model is for cooling), so those hours are left out. A two-stage unit's
``Cool Stage 2 (sec)`` is not added (noted when it ran).
"""

from __future__ import annotations

import csv
import datetime as dt
import io
import math
from zoneinfo import ZoneInfo

import numpy as np

from ..errors import InputError
from .readings import Readings, finish, number

HEADER_START = ("date", "time")
ROOM = "Current Temp (F)"
OUTDOOR = "Outdoor Temp (F)"
COOL = "Cool Stage 1 (sec)"
HEAT = "Heat Stage 1 (sec)"
COOL2 = "Cool Stage 2 (sec)"  # two-stage units only
REQUIRED = (ROOM, OUTDOOR, COOL)
_EPOCH_ORDINAL = dt.date(1970, 1, 1).toordinal()


def looks_like(first_line: str) -> bool:
    """True for the export's first line (``#,Thermostat,...``) or a bare ``Date,Time,...`` header."""
    cells = [c.strip().lower() for c in first_line.split(",")]
    return first_line.startswith("#,") or cells[:2] == list(HEADER_START)


def _date_days(text, where):
    """Days since 1970-01-01 of '7/9/2016' (M/D/YYYY) or '2016-07-09'."""
    try:
        if "/" in text:
            month, day, year = (int(p) for p in text.split("/"))
        else:
            year, month, day = (int(p) for p in text.split("-"))
        return dt.date(year, month, day).toordinal() - _EPOCH_ORDINAL
    except ValueError:
        raise InputError(f"date {text!r} is not like 7/9/2016 (month/day/year)", where=where) from None


def _time_seconds(text, where):
    """Seconds after midnight of '0:05:00' (or '0:05')."""
    try:
        parts = [int(p) for p in text.split(":")]
        if len(parts) == 2:
            parts.append(0)
        h, m, s = parts
        if not (0 <= h < 24 and 0 <= m < 60 and 0 <= s < 60):
            raise ValueError
        return h * 3600 + m * 60 + s
    except ValueError:
        raise InputError(f"time {text!r} is not like 0:05:00", where=where) from None


def local_to_utc_s(naive_s: np.ndarray, zone: ZoneInfo) -> np.ndarray:
    """UTC seconds of local wall-clock seconds (since 1970-01-01 00:00 local). A wall-clock time
    at or before one already seen is the repeated hour of a DST fall-back (fold=1)."""
    naive_s = np.asarray(naive_s, dtype=np.int64)
    seen = np.maximum.accumulate(naive_s)
    fold = np.zeros(len(naive_s), dtype=np.int64)
    fold[1:] = naive_s[1:] <= seen[:-1]
    keys = (naive_s // 3600) * 2 + fold
    unique, inverse = np.unique(keys, return_inverse=True)
    base = dt.datetime(1970, 1, 1)
    offsets = np.empty(len(unique), dtype=np.int64)
    for j, key in enumerate(unique):
        hour, f = divmod(int(key), 2)
        local = (base + dt.timedelta(hours=hour)).replace(tzinfo=zone, fold=f)
        offsets[j] = int(local.utcoffset().total_seconds())
    return naive_s - offsets[inverse]


def read_ecobee(text: str, source: str, tz=None, rated_kw=None) -> Readings:
    """Readings from the text of an ecobee portal export; ``tz`` an IANA zone name."""
    reader = csv.reader(io.StringIO(text))
    header = None
    for row in reader:
        if row and row[0].startswith("#"):
            continue  # metadata: thermostat identifier, name, start and end date
        if not any(cell.strip() for cell in row):
            continue  # the line of bare commas before the header
        if [c.strip().lower() for c in row[:2]] != list(HEADER_START):
            raise InputError(f"expected the ecobee header 'Date,Time,...' here, found {','.join(row)[:40]!r}",
                             where=f"{source}: line {reader.line_num}")
        header = [c.strip() for c in row]
        break
    if header is None:
        raise InputError("has no ecobee header line 'Date,Time,...'", where=f"{source}: line {reader.line_num or 1}")
    header_line = reader.line_num
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise InputError(f"the ecobee header has no column {', '.join(repr(m) for m in missing)}",
                         where=f"{source}: line {header_line}")
    if rated_kw is None:
        raise InputError("an ecobee export gives seconds of cooling, not power: give the unit's power with "
                         "--rated-kw KW", where=f"{source}: line {header_line}")
    if not tz:
        raise InputError("an ecobee export is in local time without a UTC offset: name the thermostat's time zone "
                         "with --tz (e.g. --tz America/Chicago)", where=f"{source}: line {header_line}")
    zone = ZoneInfo(tz)
    i_room, i_out, i_cool = (header.index(c) for c in REQUIRED)
    i_heat = header.index(HEAT) if HEAT in header else None
    i_cool2 = header.index(COOL2) if COOL2 in header else None
    stage2_rows = 0
    width = max(i_room, i_out, i_cool, i_heat or 0) + 1
    days_cache, secs_cache = {}, {}
    naive, room, outdoor, cool, heat, lines = [], [], [], [], [], []
    for row in reader:
        if not any(row):
            continue
        line = reader.line_num
        where = f"{source}: line {line}"
        if not row[0].strip() and not any(cell.strip() for cell in row):
            continue  # trailing rows of bare commas
        if len(row) < width:
            raise InputError(f"the row has {len(row)} fields, the header {len(header)}", where=where)
        d, t = row[0].strip(), row[1].strip()
        if d not in days_cache:
            days_cache[d] = _date_days(d, where)
        if t not in secs_cache:
            secs_cache[t] = _time_seconds(t, where)
        naive.append(days_cache[d] * 86400 + secs_cache[t])
        room.append(number(row[i_room], where, ROOM))
        outdoor.append(number(row[i_out], where, OUTDOOR))
        cool.append(number(row[i_cool], where, COOL))
        heat.append(number(row[i_heat], where, HEAT) if i_heat is not None else math.nan)
        if i_cool2 is not None and len(row) > i_cool2 and (number(row[i_cool2], where, COOL2) or 0) > 0:
            stage2_rows += 1
        lines.append(line)
    if not naive:
        raise InputError("has a header but no data rows", where=f"{source}: line {header_line}")
    runtime = np.array(cool, dtype=float)
    heat = np.array(heat, dtype=float)
    heating = np.flatnonzero(heat > 0)
    notes = []
    if heating.size:
        runtime[heating] = np.nan
        notes.append(f"{source}: {heating.size} rows with heating (Heat Stage 1 > 0, first at line "
                     f"{lines[heating[0]]}) left out: the model is for cooling")
    if stage2_rows:
        notes.append(f"{source}: the unit also ran its second cooling stage ({COOL2}) in {stage2_rows} rows; fit "
                     f"counts stage-1 seconds at --rated-kw only, so γ lumps both stages together")
    readings = Readings(source=source, time_s=local_to_utc_s(np.array(naive), zone).astype(float),
                        temp_f=np.array(room, dtype=float), t_out_f=np.array(outdoor, dtype=float),
                        power_kw=np.full(len(naive), math.nan), line=np.array(lines, dtype=np.int64), notes=notes)
    return finish(readings, runtime_s=runtime, rated_kw=rated_kw)
