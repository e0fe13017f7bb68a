"""``alm-sheet sources check``: is each price source reachable, and does yesterday's DA parse?

One line per source with the verdict, what was read and how long it took, so that a server
that moved, started answering with an HTML page, rate-limits, or changed its format shows up
as one readable line instead of a traceback deep in a fetch. The check bypasses the cache
and asks each source for one day of day-ahead prices at a well-known hub or zone.
"""

import dataclasses
import datetime as dt
import time

from .errors import PriceSourceError
from .fetch import check_day, source_module
from .http import Client

# Where each source is checked: a location that exists in every file of that source.
CHECK_LOCATION = {"ercot": "HB_HOUSTON", "isone": ".H.INTERNAL_HUB", "nyiso": "N.Y.C.",
                  "caiso": "TH_NP15_GEN-APND"}


@dataclasses.dataclass
class SourceCheck:
    """The outcome for one source: ``ok``, a short ``verdict`` (``ok``, ``unreachable``,
    ``moved``, ``rate-limited``, ``HTML``, ``HTTP <n>``, ``format``, ``incomplete``), the
    ``detail`` line, the seconds it took and the last URL read."""

    iso: str
    ok: bool
    verdict: str
    detail: str
    seconds: float
    url: str = ""

    def line(self):
        label = source_module(self.iso).LABEL
        return f"{label:<7} {'ok' if self.ok else 'FAIL':<4} {self.verdict:<12} {self.seconds:6.2f} s  {self.detail}"


def yesterday(iso, now=None):
    """Yesterday in the source's own time zone."""
    tz = source_module(iso).TIMEZONE
    now = now or dt.datetime.now(dt.timezone.utc)
    return now.astimezone(tz).date() - dt.timedelta(days=1)


def check_source(iso, day=None):
    """Fetch ``day`` (default: yesterday) of DA prices from ``iso``, bypassing the cache."""
    mod = source_module(iso)
    day = day or yesterday(mod.NAME)
    location = CHECK_LOCATION[mod.NAME]
    client = Client()
    t0 = time.monotonic()
    what = f"DA {location} {day}"
    try:
        table = mod.fetch_day(location, day, "DA", client)
        missing = check_day(table, mod, "DA", location, day)
    except PriceSourceError as exc:
        seconds = time.monotonic() - t0
        verdict = classify(exc)
        return SourceCheck(mod.NAME, False, verdict, str(exc), seconds,
                           exc.url or (client.urls[-1] if client.urls else ""))
    seconds = time.monotonic() - t0
    url = client.urls[-1] if client.urls else ""
    if missing:
        return SourceCheck(mod.NAME, False, "incomplete", missing, seconds, url)
    return SourceCheck(mod.NAME, True, "ok", f"{what}: {len(table)} hours parsed from {url}",
                       seconds, url)


def classify(exc):
    """A one-word verdict for a failed check."""
    text = str(exc)
    if exc.status == 404:
        return "moved"
    if exc.status == 429:
        return "rate-limited"
    if exc.status is not None:
        return f"HTTP {exc.status}"
    if "HTML" in text:
        return "HTML"
    if "cannot read" in text or "no answer within" in text or "gave up" in text:
        return "unreachable"
    return "format"




def verdict(results):
    """The summary line and the exit code (0 all healthy, 5 otherwise)."""
    bad = [r for r in results if not r.ok]
    if not bad:
        return f"verdict: {'all ' if len(results) > 1 else ''}{len(results)} source" \
               f"{'s' if len(results) > 1 else ''} healthy", 0
    names = ", ".join(f"{source_module(r.iso).LABEL} ({r.verdict})" for r in bad)
    return f"verdict: {len(bad)} of {len(results)} source{'s' if len(results) > 1 else ''} " \
           f"failing: {names}", 5
