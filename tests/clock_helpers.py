"""Clock helpers for tests that push to a board set to now."""

import datetime as dt
from zoneinfo import ZoneInfo

SAMPLE_TZ = ZoneInfo("America/Chicago")  # the samples' timezone Input: push sets the board clock in it


def at_one_hour(run, tz=SAMPLE_TZ):
    """(hour of day in ``tz``, run()) for a run that began and ended in the same clock hour."""
    while True:
        before = dt.datetime.now(tz).hour
        result = run()
        if dt.datetime.now(tz).hour == before:
            return before, result
