"""Hour boundaries and the clocks of ``alm-sheet run``: :func:`next_step` (pure), :class:`RealClock`
(wall clock) and :class:`SimClock` (simulated time that jumps or runs ``speed`` times faster)."""

from __future__ import annotations

import datetime as dt
import threading
from dataclasses import dataclass
from typing import Optional


UTC = dt.timezone.utc
HOUR = dt.timedelta(hours=1)


def hour_floor(when: dt.datetime) -> dt.datetime:
    """Start of the clock hour containing ``when`` (aware, UTC). The ISO zones have whole-hour
    UTC offsets, so their local hour boundaries are these instants (also across DST)."""
    return when.astimezone(UTC).replace(minute=0, second=0, microsecond=0)


def day_position(hour: dt.datetime, tz):
    """(index, hours in the day) of the hour starting at ``hour`` in ``tz``'s local day: the
    index counts the hours since local midnight, so a spring-forward day runs 0..22 and a
    fall-back day 0..24 (its two 01:00 hours are 1 and 2)."""
    day = hour.astimezone(tz).date()
    # Aware datetimes of one zone subtract as wall-clock times: compare them in UTC.
    midnight = dt.datetime.combine(day, dt.time(), tzinfo=tz).astimezone(UTC)
    next_midnight = dt.datetime.combine(day + dt.timedelta(days=1), dt.time(), tzinfo=tz).astimezone(UTC)
    return (hour_floor(hour) - midnight) // HOUR, (next_midnight - midnight) // HOUR


@dataclass(frozen=True)
class StepTime:
    """The next hourly step: the hour it runs and when it is due (both UTC: aware datetimes of
    one local zone compare and subtract as wall-clock times, wrong across a DST change)."""

    hour: dt.datetime  # start of the hour the step runs (UTC)
    due: dt.datetime  # when to run it: ``now`` when that hour is not logged yet, else its start (UTC)
    index: int  # hours since local midnight (0..22, 0..23 or 0..24)
    hours_in_day: int  # 23 (spring forward), 24, or 25 (fall back)
    tz: object

    @property
    def hour_local(self) -> dt.datetime:
        return self.hour.astimezone(self.tz)


def next_step(now: dt.datetime, tz, last_logged: Optional[dt.datetime] = None) -> StepTime:
    """The step to run at ``now`` (aware): the current hour if it has no row yet, otherwise
    the hour after the last logged one, due at its boundary. Pure: no clock is read."""
    now = now.astimezone(UTC)
    current = hour_floor(now)
    hour = current if last_logged is None or current > last_logged else hour_floor(last_logged) + HOUR
    index, n = day_position(hour, tz)
    return StepTime(hour, max(now, hour), index, n, tz)


# ------------------------------------------------------------------------------- clocks

class RealClock:
    """The wall clock in the ISO's time zone."""

    name = "real"

    def __init__(self, tz):
        self.tz = tz

    def now(self) -> dt.datetime:
        return dt.datetime.now(self.tz)

    def wait_until(self, when: dt.datetime, stop: threading.Event) -> bool:
        """Sleep until ``when``; False when ``stop`` was set first."""
        while True:
            left = (when - dt.datetime.now(UTC)).total_seconds()
            if left <= 0:
                return not stop.is_set()
            # Wake at least every minute: a suspended laptop or a clock step must not oversleep.
            if stop.wait(min(left, 60.0)):
                return False

    def sleep(self, seconds: float, stop: threading.Event) -> bool:
        return not stop.wait(max(0.0, seconds))


class SimClock:
    """Simulated time: starts at ``start``; waiting jumps ahead (``speed`` None) or sleeps
    1/``speed`` of the simulated span (``speed`` 3600: an hour per second)."""

    name = "sim"

    def __init__(self, start: dt.datetime, tz, speed: Optional[float] = None):
        if start.tzinfo is None:
            start = start.replace(tzinfo=tz)
        # Kept in UTC: local times of one zone compare as wall-clock times (the two 01:00 of a
        # fall-back day would be equal, and the clock would never pass the second).
        self._now = start.astimezone(UTC)
        self.tz = tz
        self.speed = speed

    def now(self) -> dt.datetime:
        return self._now.astimezone(self.tz)

    def wait_until(self, when: dt.datetime, stop: threading.Event) -> bool:
        when = when.astimezone(UTC)
        if when > self._now:
            if self.speed:
                if stop.wait((when - self._now).total_seconds() / self.speed):
                    return False
            elif stop.is_set():
                return False
            self._now = when
        return not stop.is_set()

    def sleep(self, seconds: float, stop: threading.Event) -> bool:
        return self.wait_until(self._now + dt.timedelta(seconds=seconds), stop)
