"""HTTP for the price sources: one requests Session with urllib3 Retry and timeouts.

Retries (with exponential backoff) on connection errors, read timeouts and 5xx; a 4xx other
than 429 fails at once with a message naming the URL. Every failure is raised as
:class:`~alm_sheet.prices.errors.PriceSourceError`.

Requests to one source are *paced*: at least ``pace_s(source)`` seconds between the start of
two requests, process-wide (CAISO OASIS allows one request per 5 s). A 429 answer waits as
long as its ``Retry-After`` header says (seconds or an HTTP date), else as long as its text
says ("retry after 5 seconds", as OASIS writes it), else the source's pace (at least 1 s),
then tries again, up to the retry count; a wait longer than 120 s is reported, not slept.

Settings, each from an environment variable, else the ``[prices]`` section of the config
file (see :mod:`alm_sheet.prices.config`), else the default:

* ``ALM_SHEET_HTTP_TIMEOUT`` / ``timeout_s``: seconds to wait for a connection or for data (30)
* ``ALM_SHEET_HTTP_RETRIES`` / ``retries``: retries after the first attempt (4)
* ``ALM_SHEET_HTTP_BACKOFF`` / ``backoff_s``: backoff factor, seconds (1: waits 0, 2, 4, 8 s)
* ``ALM_SHEET_HTTP_<ISO>_PACE`` / ``<iso>_pace_s``: least seconds between two requests to
  that source (CAISO 5, the others 0)
"""

import datetime as dt
import email.utils
import json
import re
import threading
import time

import requests
from requests.adapters import HTTPAdapter
from urllib3.util.retry import Retry

from .. import __version__
from . import config
from .errors import PriceSourceError

RETRY_STATUS = (429, 500, 502, 503, 504)
# Statuses urllib3 retries by itself; 429 is handled in Client.get (pace, Retry-After, text).
_URLLIB3_RETRY = (500, 502, 503, 504)
DEFAULT_PACE_S = {"caiso": 5.0}
# A 429 asking for a longer wait than this is reported instead of slept through.
MAX_RETRY_AFTER_S = 120.0
_last_request = {}
_pace_lock = threading.Lock()


def pace_s(source):
    """Least seconds between two requests to ``source`` (setting ``<source>_pace_s``)."""
    return max(0.0, float(config.setting(f"{source}_pace_s", DEFAULT_PACE_S.get(source, 0.0))))


def wait_turn(source, sleep=time.sleep):
    """Block until ``pace_s(source)`` has passed since the previous request to ``source``
    started (in this process), then claim the slot."""
    gap = pace_s(source)
    with _pace_lock:
        now = time.monotonic()
        due = _last_request.get(source, -1e18) + gap
        wait = max(0.0, due - now)
        _last_request[source] = now + wait
    if wait:
        sleep(wait)
    return wait


def retry_after_s(resp, default_s):
    """Seconds a 429 answer asks to wait: Retry-After header, else the text, else default."""
    header = (resp.headers.get("Retry-After") or "").strip()
    if header:
        if header.isdigit():
            return float(header)
        try:
            when = email.utils.parsedate_to_datetime(header)
            return max(0.0, (when - dt.datetime.now(dt.timezone.utc)).total_seconds())
        except (TypeError, ValueError):
            pass
    text = resp.content[:2000].decode("utf-8", "replace")
    m = re.search(r"retry\s+after\s+(\d+(?:\.\d+)?)\s*s", text, re.IGNORECASE)
    if m:
        return float(m.group(1))
    return default_s


def make_session(retries=None, backoff_s=None):
    """A requests Session that retries GETs on 429/5xx/connection errors with backoff."""
    retries = int(config.setting("retries", 4) if retries is None else retries)
    backoff_s = float(config.setting("backoff_s", 1.0) if backoff_s is None else backoff_s)
    retry = Retry(
        total=retries,
        connect=retries,
        read=retries,
        status=retries,
        backoff_factor=backoff_s,
        status_forcelist=_URLLIB3_RETRY,
        allowed_methods=frozenset({"GET"}),
        # Retry-After (429) is honoured in Client.get, with a cap; urllib3 would sleep any
        # length it is told, and retries 429 when the header is there.
        respect_retry_after_header=False,
        # Give back the last response so the message can name its status.
        raise_on_status=False,
    )
    session = requests.Session()
    adapter = HTTPAdapter(max_retries=retry)
    session.mount("http://", adapter)
    session.mount("https://", adapter)
    session.headers["User-Agent"] = f"alm-sheet/{__version__} (+price-responsive AC load management)"
    return session


class Client:
    """What a source needs to download: base URLs, GET with errors as PriceSourceError,
    a record of the URLs read, and a per-run memo (document lists, archives)."""

    def __init__(self, session=None, timeout_s=None, retries=None):
        self.retries = int(config.setting("retries", 4) if retries is None else retries)
        self.session = session or make_session(retries=self.retries)
        self.timeout_s = float(config.setting("timeout_s", 30.0) if timeout_s is None else timeout_s)
        self.urls = []
        self.memo = {}
        self.fetched_at = None
        self.content_type = ""

    def base_url(self, iso, default):
        return config.base_url(iso, default)

    def get(self, url, params=None, what="download", source=None, headers=None):
        """GET ``url`` and return the body bytes (``self.content_type`` then holds the
        answer's media type). ``source`` (``ercot``, ``caiso``, ...) paces the request."""
        shown = requests.Request("GET", url, params=params).prepare().url
        asked = ""
        for attempt in range(self.retries + 1):
            if source:
                wait_turn(source)
            resp = self._send(url, params, shown, what, headers)
            if resp.status_code != 429 or attempt == self.retries:
                break
            wait = retry_after_s(resp, max(1.0, pace_s(source) if source else 1.0))
            if wait > MAX_RETRY_AFTER_S:
                asked = f" (asks to retry after {wait:.0f} s)"
                break
            time.sleep(wait)
        self.urls.append(resp.url)
        self.fetched_at = dt.datetime.now(dt.timezone.utc)
        self.content_type = resp.headers.get("Content-Type", "").split(";")[0].strip().lower()
        if resp.status_code >= 400:
            hint = asked or (" (still failing after retries)" if resp.status_code in RETRY_STATUS else "")
            raise PriceSourceError(
                f"{what}: HTTP {resp.status_code} {resp.reason or ''}".rstrip()
                + f" from {resp.url}{hint}", url=resp.url, status=resp.status_code)
        return resp.content

    def _send(self, url, params, shown, what, headers):
        try:
            return self.session.get(url, params=params, timeout=self.timeout_s, headers=headers)
        except requests.exceptions.Timeout:
            raise PriceSourceError(
                f"{what}: no answer within {self.timeout_s:g} s from {shown} (after retries)",
                url=shown) from None
        except requests.exceptions.RetryError as exc:
            raise PriceSourceError(f"{what}: gave up after retries on {shown}: {exc}", url=shown) from None
        except requests.exceptions.ConnectionError as exc:
            reason = _short_reason(exc)
            if reason == "timed out":  # retries exhausted on read timeouts
                raise PriceSourceError(
                    f"{what}: no answer within {self.timeout_s:g} s from {shown} (after retries)",
                    url=shown) from None
            raise PriceSourceError(f"{what}: cannot read {shown}: {reason}", url=shown) from None
        except requests.exceptions.RequestException as exc:
            raise PriceSourceError(f"{what}: request to {shown} failed: {exc}", url=shown) from None

    def get_json(self, url, params=None, what="download", source=None):
        body = self.get(url, params=params, what=what, source=source)
        try:
            return json.loads(body.decode("utf-8-sig"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise PriceSourceError(f"{what}: {self.urls[-1]} is not valid JSON ({exc})",
                                   url=self.urls[-1]) from None


def _short_reason(exc):
    text = str(exc)
    for marker in ("Connection refused", "Name or service not known", "timed out",
                   "Connection reset", "IncompleteRead", "Connection aborted"):
        if marker in text:
            return marker.lower()
    return text[:200]
