"""The board's clock: a wall-clock time with no zone (the board counts local days, hours,
minutes and seconds), read in the zone its plans' hours are in.

``run`` (the market's zone), ``push`` and the Push button (the workbook's ``timezone``) all set
the board with :func:`board_time`, so a board served by one and then the other keeps its hours.
"""

import datetime as dt
from typing import Optional
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

from ..errors import InputError


def board_time(tz=None, when: Optional[dt.datetime] = None) -> dt.datetime:
    """The naive wall-clock time in ``tz`` (a tzinfo; None: the PC's local zone) at the aware
    instant ``when`` (default: now), i.e. what the board's clock is set to."""
    when = dt.datetime.now(dt.timezone.utc) if when is None else when
    if when.tzinfo is None:
        raise ValueError("board_time needs an aware instant")
    return (when.astimezone(tz) if tz is not None else when.astimezone()).replace(tzinfo=None)


def zone_name(tz=None) -> str:
    """The name a user knows ``tz`` by: its IANA key, or the PC's zone abbreviation (None)."""
    if tz is None:
        return dt.datetime.now().astimezone().tzname() or "local time"
    return getattr(tz, "key", None) or str(tz)


def parse_zone(name: str, where: str):
    """ZoneInfo(``name``); InputError naming ``where`` (an option or a cell) when unknown."""
    try:
        return ZoneInfo(str(name).strip())
    except (ZoneInfoNotFoundError, ValueError):
        raise InputError(f"unknown time zone {name!r} (use an IANA name like America/Chicago)", where=where) from None
