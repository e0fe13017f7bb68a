"""The durable run log of ``alm-sheet run``: one SQLite file (stdlib ``sqlite3``).

Tables:

* ``steps`` — one row per hour, keyed by the hour start in UTC (``hour_utc``), so an hour can
  never be logged twice: the prices used, the window plan, the level sent, the board's ack,
  the estimated room temperature, cost and discomfort so far, and the events of that hour.
  ``kind`` is ``step`` (the service ran that hour) or ``missed`` (it was not running; the row
  says what the board was assumed to do, and its cost and discomfort are NULL: unknown). The
  "so far" columns sum the hours run only.
* ``events`` — one row per failure or notice (price download failed, solver failed, board
  unreachable, service stopped/started, hour missed), with the hour it belongs to.
* ``prices`` — every hourly price the service has seen (market ``DA`` or ``RT``), so a failed
  download falls back to what was fetched before, and the RT price of an hour settles the
  cost of that hour later (``steps.rt_settled_per_mwh``).
* ``meta`` — ISO, location, settings and horizon of the run, checked on resume.

Each hour is written in one transaction, so a killed service leaves either the whole row or
none of it; a restart re-runs the hour that has no row (pushing the same plan again is
harmless) and never one that has.

:func:`write_report` turns the log into a workbook (``alm-sheet run-report``): a Run sheet
(summary and one row per hour), an Events sheet, and the MPC sheets of
:mod:`alm_sheet.mpc_sheet` with their charts (power against DA and RT prices, the plans made
around the largest price surprise).
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as dt
import json
import math
import os
import sqlite3
from pathlib import Path
from typing import Optional

import numpy as np

from .errors import AlmSheetError, InputError
from .settings import DEFAULTED_FIELDS, Settings

UTC = dt.timezone.utc
SCHEMA_VERSION = "1"

# (column, SQL type, header in the report, number format). The order is the report's.
STEP_COLUMNS = (
    ("hour_utc", "TEXT PRIMARY KEY", "Hour start (UTC)", "@"),
    ("hour_local", "TEXT NOT NULL", "Hour start (ISO local time)", "@"),
    ("kind", "TEXT NOT NULL", "Row", "@"),
    ("logged_at", "TEXT NOT NULL", "Logged at (UTC)", "@"),
    ("price_used_per_mwh", "REAL", "Price of the hour used ($/MWh)", "0.00"),
    ("price_source", "TEXT", "Price source", "@"),
    ("price_da_per_mwh", "REAL", "DA price ($/MWh)", "0.00"),
    ("rt_settled_per_mwh", "REAL", "RT price settled ($/MWh)", "0.00"),
    ("window_forecast_h", "INTEGER", "Window hours forecast", "0"),
    ("t_out_f", "REAL", "Outdoor temp. (°F)", "0.0"),
    ("temp_start_f", "REAL", "Room temp. at start, used (°F: measured, else the model's estimate)", "0.00"),
    ("temp_end_f", "REAL", "Room temp. at end (°F, estimate)", "0.00"),
    ("plan_made_utc", "TEXT", "Plan made at (UTC)", "@"),
    ("objective_usd", "REAL", "Window optimum ($)", "0.0000"),
    ("level_planned", "INTEGER", "Level planned (0–20)", "0"),
    ("level_sent", "INTEGER", "Level sent and acknowledged", "0"),
    ("power_sent_kw", "REAL", "Power of the level sent (kW, level/20·Pmax)", "0.00"),
    ("power_est_kw", "REAL", "Power run, estimate (kW: the board's delivery for its level, else the thermostat)",
     "0.00"),
    ("power_basis", "TEXT", "Power estimate from", "@"),
    ("board_ack", "TEXT", "Board", "@"),
    ("board_level", "INTEGER", "Board level (status)", "0"),
    ("board_mode", "TEXT", "Board mode", "@"),
    ("cost_hour_usd", "REAL", "Cost of the hour ($)", "0.0000"),
    ("cost_so_far_usd", "REAL", "Cost at the price used so far, hours run ($)", "0.0000"),
    ("discomfort_hour_f_h", "REAL", "Discomfort (°F·h)", "0.000"),
    ("discomfort_so_far_f_h", "REAL", "Discomfort so far, hours run (°F·h)", "0.000"),
    ("events", "TEXT", "Events", "@"),
    ("plan_levels", "TEXT", "Plan levels (JSON)", "@"),
    ("plan_power_kw", "TEXT", "Plan power (JSON, kW)", "@"),
    ("window_prices", "TEXT", "Window prices (JSON, $/MWh)", "@"),
    ("window_forecast", "TEXT", "Window hours forecast (JSON)", "@"),
    ("board_timeout_min", "INTEGER", "Board link timeout (min)", "0"),
    # State feedback (docs/run.md): the room temperature at the start of the hour as measured
    # (NULL: no usable reading) and as the model predicted it from the hour before; the source
    # of temp_start_f ("board", "file", "command" or "model").
    ("room_temp_measured_f", "REAL", "Room temp. at start, measured (°F)", "0.00"),
    ("room_temp_predicted_f", "REAL", "Room temp. at start, predicted (°F)", "0.00"),
    ("room_temp_source", "TEXT", "Room temp. at start from", "@"),
    # The hour's cost at its settled RT price (NULL until the RT price is known).
    ("cost_settled_usd", "REAL", "Cost at settled RT ($)", "0.0000"),
    # What the board delivers for the level it ran (min on/off times included, alm_sheet.actuation),
    # and that energy at the price used (NULL: fail-safe, or an hour not run).
    ("energy_board_kwh", "REAL", "Energy the board delivers (kWh)", "0.00"),
    ("cost_board_usd", "REAL", "Cost of what the board delivers ($)", "0.0000"),
)
# Columns added after schema 1 was released: an older log gets them (NULL) when opened.
ADDED_COLUMNS = ("room_temp_measured_f", "room_temp_predicted_f", "room_temp_source", "cost_settled_usd",
                 "energy_board_kwh", "cost_board_usd")
ADAPT_TABLE_COLUMNS = ("hour_utc", "accepted", "reason", "epsilon", "gamma_f_per_kw", "outdoor_coupling",
                       "heat_gain_f", "cand_epsilon", "cand_gamma_f_per_kw", "cand_outdoor_coupling",
                       "cand_heat_gain_f", "rmse_candidate_f", "rmse_current_f", "hours")
# The power an hour's cost is counted with: the energy the board delivers for the level it ran
# (the level acknowledged, else its last plan), else the estimate of what the AC's thermostat ran
# -- never $0 for a lost push. A log written before energy_board_kwh existed: the level's power.
COST_POWER_SQL = "coalesce(energy_board_kwh, power_sent_kw, power_est_kw)"
STEP_NAMES = tuple(c[0] for c in STEP_COLUMNS)
JSON_COLUMNS = ("plan_levels", "plan_power_kw", "window_prices", "window_forecast")


class LogBusyError(AlmSheetError):
    """Another ``alm-sheet run`` holds the log."""

    exit_code = 7


def hour_key(when: dt.datetime) -> str:
    """The UTC text key of an hour start: '2023-08-15T18:00:00+00:00'."""
    return when.astimezone(UTC).replace(minute=0, second=0, microsecond=0).isoformat()


def parse_key(key: str) -> dt.datetime:
    return dt.datetime.fromisoformat(key).astimezone(UTC)


def _now_text():
    return dt.datetime.now(UTC).replace(microsecond=0).isoformat()


def _plain(value):
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


class RunLog:
    """The SQLite log. Open with :meth:`open` (takes the single-writer lock)."""

    def __init__(self, path, conn, lock_fd=None):
        self.path = Path(path)
        self.conn = conn
        self._lock_fd = lock_fd  # (fd, lock file) from _lock, or None

    # -- opening ------------------------------------------------------------------------
    @classmethod
    def open(cls, path, lock=True, create=True):
        path = Path(path)
        if not create and not path.is_file():
            raise InputError("no such run log", where=str(path))
        path.parent.mkdir(parents=True, exist_ok=True)
        lock_fd = _lock(path) if lock else None
        try:
            conn = sqlite3.connect(str(path), timeout=30.0, isolation_level=None)
            conn.row_factory = sqlite3.Row
            conn.execute("PRAGMA synchronous=FULL")
            log = cls(path, conn, lock_fd)
            log._schema()
        except sqlite3.DatabaseError as exc:
            _unlock(lock_fd)
            raise InputError(f"is not an alm-sheet run log (SQLite: {exc})", where=str(path)) from None
        return log

    def _schema(self):
        cols = ",\n  ".join(f"{name} {kind}" for name, kind, _, _ in STEP_COLUMNS)
        with self.transaction() as c:
            c.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
            c.execute(f"CREATE TABLE IF NOT EXISTS steps (\n  {cols}\n)")
            c.execute("CREATE TABLE IF NOT EXISTS events (id INTEGER PRIMARY KEY AUTOINCREMENT, hour_utc TEXT, "
                      "logged_at TEXT NOT NULL, kind TEXT NOT NULL, message TEXT NOT NULL)")
            c.execute("CREATE TABLE IF NOT EXISTS prices (market TEXT NOT NULL, hour_utc TEXT NOT NULL, "
                      "price_per_mwh REAL NOT NULL, source TEXT, fetched_at TEXT, PRIMARY KEY (market, hour_utc))")
            c.execute("INSERT OR IGNORE INTO meta VALUES ('schema', ?)", (SCHEMA_VERSION,))
            have = {r[1] for r in c.execute("PRAGMA table_info(steps)")}
            for name, kind, _, _ in STEP_COLUMNS:
                if name in ADDED_COLUMNS and name not in have:
                    c.execute(f"ALTER TABLE steps ADD COLUMN {name} {kind}")
            c.execute("CREATE TABLE IF NOT EXISTS adaptation (id INTEGER PRIMARY KEY AUTOINCREMENT, "
                      + ", ".join(f"{n} {'TEXT' if n in ('hour_utc', 'reason') else 'REAL'}"
                                  for n in ADAPT_TABLE_COLUMNS) + ")")
        version = self.meta().get("schema")
        if version != SCHEMA_VERSION:
            raise InputError(f"run log schema {version!r} is not {SCHEMA_VERSION!r} (written by another version)",
                             where=str(self.path))

    def close(self):
        self.conn.close()
        _unlock(self._lock_fd)
        self._lock_fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    @contextlib.contextmanager
    def transaction(self):
        """BEGIN IMMEDIATE .. COMMIT (ROLLBACK on an exception)."""
        self.conn.execute("BEGIN IMMEDIATE")
        try:
            yield self.conn
        except BaseException:
            self.conn.execute("ROLLBACK")
            raise
        self.conn.execute("COMMIT")

    # -- meta ---------------------------------------------------------------------------
    def meta(self) -> dict:
        return {r["key"]: r["value"] for r in self.conn.execute("SELECT key, value FROM meta")}

    def set_meta(self, **values):
        with self.transaction() as c:
            for key, value in values.items():
                c.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, str(value)))

    def settings(self) -> Optional[Settings]:
        text = self.meta().get("settings")
        if not text:
            return None
        values = json.loads(text)
        values.pop("heat_gain_profile_f", None)  # see heat_gain_profile()
        return Settings(**values)

    def heat_gain_profile(self) -> Optional[list]:
        """The model's heat gain g by local hour of day (24 values, °F) the run used, or None."""
        text = self.meta().get("settings")
        return json.loads(text).get("heat_gain_profile_f") if text else None

    # -- steps --------------------------------------------------------------------------
    def has_hour(self, hour: dt.datetime) -> bool:
        return self.conn.execute("SELECT 1 FROM steps WHERE hour_utc = ?", (hour_key(hour),)).fetchone() is not None

    def last_hour(self) -> Optional[dt.datetime]:
        row = self.conn.execute("SELECT max(hour_utc) AS h FROM steps").fetchone()
        return parse_key(row["h"]) if row and row["h"] else None

    def last_row(self) -> Optional[dict]:
        row = self.conn.execute("SELECT * FROM steps ORDER BY hour_utc DESC LIMIT 1").fetchone()
        return _row_dict(row) if row else None

    def last_acked_row(self) -> Optional[dict]:
        row = self.conn.execute("SELECT * FROM steps WHERE level_sent IS NOT NULL "
                                "ORDER BY hour_utc DESC LIMIT 1").fetchone()
        return _row_dict(row) if row else None

    def last_planned_row(self) -> Optional[dict]:
        row = self.conn.execute("SELECT * FROM steps WHERE plan_levels IS NOT NULL AND plan_made_utc = hour_utc "
                                "ORDER BY hour_utc DESC LIMIT 1").fetchone()
        return _row_dict(row) if row else None

    def rows(self) -> list:
        return [_row_dict(r) for r in self.conn.execute("SELECT * FROM steps ORDER BY hour_utc")]

    def events(self) -> list:
        return [dict(r) for r in self.conn.execute("SELECT * FROM events ORDER BY id")]

    def append(self, row: dict, events=()):
        """Write one hour and its events in one transaction. Returns False (and writes nothing)
        when the hour is already logged."""
        values = {}
        for name in STEP_NAMES:
            v = row.get(name)
            if name in JSON_COLUMNS and v is not None:
                v = json.dumps([_plain(x) for x in v])
            values[name] = _plain(v)
        values["logged_at"] = values["logged_at"] or _now_text()
        with self.transaction() as c:
            if c.execute("SELECT 1 FROM steps WHERE hour_utc = ?", (values["hour_utc"],)).fetchone():
                return False
            c.execute(f"INSERT INTO steps ({', '.join(STEP_NAMES)}) VALUES ({', '.join('?' * len(STEP_NAMES))})",
                      [values[n] for n in STEP_NAMES])
            for kind, message in events:
                c.execute("INSERT INTO events (hour_utc, logged_at, kind, message) VALUES (?, ?, ?, ?)",
                          (values["hour_utc"], values["logged_at"], kind, message))
        return True

    def cost_summary(self) -> dict:
        """The headline's parts over the hours run: settled at RT (cost and hours), the estimate
        at the price used for the hours not settled yet, hours whose power is an estimate (no
        push acknowledged), and hours missed."""
        r = self.conn.execute(
            "SELECT coalesce(sum(CASE WHEN cost_settled_usd IS NOT NULL THEN cost_settled_usd END), 0) AS settled, "
            "coalesce(sum(cost_settled_usd IS NOT NULL), 0) AS settled_h, "
            "coalesce(sum(CASE WHEN cost_settled_usd IS NULL THEN cost_hour_usd END), 0) AS estimate, "
            "coalesce(sum(cost_settled_usd IS NULL), 0) AS estimate_h, "
            "coalesce(sum(power_sent_kw IS NULL), 0) AS power_estimated_h, count(*) AS run_h, "
            "coalesce(sum(cost_hour_usd), 0) AS price_used, "
            "coalesce(sum(cost_settled_usd - cost_hour_usd), 0) AS settle_diff "
            "FROM steps WHERE kind = 'step'").fetchone()
        missed = self.conn.execute("SELECT count(*) FROM steps WHERE kind = 'missed'").fetchone()[0]
        return {**dict(r), "missed_h": missed}

    def add_adaptation(self, hour: dt.datetime, row: dict):
        """One check of the online adapter (:class:`alm_sheet.identification.online.AdaptUpdate`)."""
        values = {**row, "hour_utc": hour_key(hour), "accepted": 1.0 if row["accepted"] else 0.0}
        with self.transaction() as c:
            c.execute(f"INSERT INTO adaptation ({', '.join(ADAPT_TABLE_COLUMNS)}) VALUES "
                      f"({', '.join('?' * len(ADAPT_TABLE_COLUMNS))})",
                      [_plain(values.get(n)) for n in ADAPT_TABLE_COLUMNS])

    def adaptations(self) -> list:
        return [dict(r) for r in self.conn.execute("SELECT * FROM adaptation ORDER BY id")]

    def add_event(self, kind, message, hour: Optional[dt.datetime] = None):
        with self.transaction() as c:
            c.execute("INSERT INTO events (hour_utc, logged_at, kind, message) VALUES (?, ?, ?, ?)",
                      (hour_key(hour) if hour else None, _now_text(), kind, message))

    # -- prices -------------------------------------------------------------------------
    def store_prices(self, market, prices: dict, source=""):
        """Upsert ``{aware hour start: $/MWh}`` of one market and settle logged hours whose RT
        price is now known."""
        fetched = _now_text()
        with self.transaction() as c:
            c.executemany("INSERT OR REPLACE INTO prices VALUES (?, ?, ?, ?, ?)",
                          [(market, hour_key(h), float(p), source, fetched) for h, p in prices.items()])
            if market == "RT":
                c.execute("UPDATE steps SET rt_settled_per_mwh = (SELECT price_per_mwh FROM prices p "
                          "WHERE p.market = 'RT' AND p.hour_utc = steps.hour_utc) "
                          "WHERE rt_settled_per_mwh IS NULL")
                c.execute(f"UPDATE steps SET cost_settled_usd = rt_settled_per_mwh * {COST_POWER_SQL} / 1000.0 "
                          "WHERE cost_settled_usd IS NULL AND kind = 'step' AND rt_settled_per_mwh IS NOT NULL")

    def prices(self, market) -> dict:
        """``{UTC hour start: $/MWh}`` of every hour of ``market`` seen so far."""
        return {parse_key(r["hour_utc"]): r["price_per_mwh"] for r in
                self.conn.execute("SELECT hour_utc, price_per_mwh FROM prices WHERE market = ?", (market,))}


def _row_dict(row):
    d = dict(row)
    for name in JSON_COLUMNS:
        if d.get(name) is not None:
            d[name] = json.loads(d[name])
    return d


def _lock(path: Path):
    """An exclusive lock beside the log so two services never write the same log: (fd, lock path),
    or None where advisory locks do not exist. :func:`_unlock` removes the file again."""
    try:
        import fcntl
    except ImportError:  # Windows: no advisory locks here; one service per log is then up to the user
        return None
    lock_path = path.with_name(path.name + ".lock")
    while True:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise LogBusyError(f"{path} is in use by another 'alm-sheet run' (lock {lock_path})") from None
        # The previous holder removes the file as it lets go: a lock taken on the file it removed
        # (opened just before) guards nothing, so take it again on the file that is there now.
        try:
            if os.fstat(fd).st_ino == os.stat(lock_path).st_ino:
                return fd, lock_path
        except FileNotFoundError:
            pass
        os.close(fd)


def _unlock(lock):
    if lock is not None:
        fd, lock_path = lock
        try:
            lock_path.unlink()  # while still holding it, so no one locks the file being removed
        except OSError:
            pass
        os.close(fd)  # closing the descriptor releases the flock


def settings_json(settings: Settings) -> str:
    values = dataclasses.asdict(settings)
    # β and g at the paper's values and the board's factory actuation are left out: a log begun
    # before they existed resumes without a "settings changed" event.
    for f in dataclasses.fields(settings):
        if f.name in DEFAULTED_FIELDS and values[f.name] == f.default:
            del values[f.name]
    return json.dumps(values, sort_keys=True)


# ------------------------------------------------------------------------------- report

def hours_text(n, what="hour") -> str:
    """'1 hour', '3 hours'."""
    return f"{n} {what}{'' if n == 1 else 's'}"


def so_far_text(cost_usd, hours_run, hours_missed) -> str:
    """'cost at the price used $X over N hours run; M hours missed (cost unknown)' (the last part
    only when some hour was missed): the total never hides the hours it does not cover."""
    text = f"cost at the price used ${cost_usd or 0.0:.4f} over {hours_text(hours_run)} run"
    if hours_missed:
        text += f"; {hours_text(hours_missed)} missed (cost unknown)"
    return text


def headline_text(summary: dict, console: bool = False, previous: Optional[dict] = None) -> str:
    """The run's cost headline. Two totals, each with one name everywhere:

    - **cost settled + estimated**: settled at RT once the RT price is known, the hours not
      settled yet at the price used (the best estimate of the bill; it can go down when an
      hour settles lower than estimated);
    - **cost at the price used**: Σ price used × energy the board delivers (``cost_so_far_usd``,
      the Run sheet's column; it never goes down while the AC runs at non-negative prices).

    ``console=False`` (run-report's "In short"), e.g. 'cost settled + estimated $20.8412 over 24
    hours run: $19.9012 settled at RT (23 h) + $0.9400 estimated at the price used (1 h not
    settled yet); cost at the price used $21.0021; 2 hours missed (cost unknown)'.
    ``console=True`` (each hour's line) leads with the cost at the price used, so the first
    figure of the line never drops, then the settled + estimated total with its parts; with the
    ``previous`` line's summary, hours settled since then are named with how far their RT cost
    came out from the estimate (why the settled + estimated total can go down)."""
    s = summary
    total = s["settled"] + s["estimate"]
    parts = []
    if s["settled_h"]:
        parts.append(f"${s['settled']:.4f} settled at RT ({s['settled_h']} h)")
    if s["estimate_h"]:
        parts.append(f"${s['estimate']:.4f} estimated at the price used ({s['estimate_h']} h not settled yet)")
    run = f"over {hours_text(s['run_h'])} run"
    used = s.get("price_used")
    if console and used is not None:
        text = f"cost at the price used ${used:.4f} {run}; cost settled + estimated ${total:.4f}"
        if parts:
            text += " (" + " + ".join(parts) + ")"
        newly = s["settled_h"] - previous["settled_h"] if previous and "settle_diff" in previous else 0
        if newly > 0:
            delta = s["settle_diff"] - previous["settle_diff"]
            if abs(delta) >= 5e-5:
                text += (f"; {hours_text(newly)} just settled at RT ${abs(delta):.4f} "
                         f"{'below' if delta < 0 else 'above'} the estimate")
    else:
        text = f"cost settled + estimated ${total:.4f} {run}"
        if parts:
            text += ": " + " + ".join(parts)
        if used is not None and s["run_h"]:
            text += f"; cost at the price used ${used:.4f}"
    if s["power_estimated_h"]:
        text += f"; {s['power_estimated_h']} h with no push acknowledged (the power the board ran on its own " \
                "is an estimate)"
    if s["missed_h"]:
        text += f"; {hours_text(s['missed_h'])} missed (cost unknown)"
    return text


def mpc_result_from_log(log: RunLog):
    """The log as an :class:`alm_sheet.mpc.MpcResult`, so the MPC sheet writer (and its charts)
    can show it. Comparison strategies (day-ahead plan, hindsight optimum, thermostat) are
    computed on the logged prices and outdoor temperatures; RT hours not settled yet take the
    price the service used."""
    from .mpc import MpcOptions, MpcResult, calendar, day_ahead_plan
    from .plan import solve_power
    from .thermal import thermostat_schedule

    rows = log.rows()
    if not rows:
        raise InputError("the run log has no hours yet", where=str(log.path))
    meta = log.meta()
    settings = log.settings() or Settings()
    soft = settings.with_values(comfort_mode="soft")  # the comparisons must not fail on a hard zone
    horizon = int(meta.get("horizon_h", 24))
    n = len(rows)
    missed = sum(r["kind"] == "missed" for r in rows)

    def col(name, fallback=None):
        out = np.array([np.nan if r[name] is None else float(r[name]) for r in rows])
        if fallback is not None:
            out = np.where(np.isnan(out), fallback, out)
        return out

    used = col("price_used_per_mwh")
    used = np.where(np.isnan(used), np.nanmean(used) if np.isfinite(used).any() else 0.0, used)
    da = col("price_da_per_mwh", used)
    rt_raw = col("rt_settled_per_mwh")
    rt = np.where(np.isnan(rt_raw), used, rt_raw)
    t_out = col("t_out_f", float(np.nanmean(col("t_out_f"))) if any(r["t_out_f"] is not None for r in rows) else 85.0)
    # What the AC ran: the board's delivery for its level (min on/off included), else the
    # thermostat's estimate; the level column shows the level the board ran, not that power's.
    power = col("power_est_kw", 0.0)
    levels_run = np.array([_level_run(r, settings.p_max_kw, p) for r, p in zip(rows, power)], dtype=int)
    # The room at each hour's end: measured where the next hour started from a measurement,
    # else the model's prediction (the MPC sheet's room column and its discomfort).
    measured = measured_end_f(rows)
    temp = np.where(np.isnan(measured), col("temp_end_f", settings.t_initial_f), measured)
    cmin = np.full(n, settings.comfort_min_f)
    cmax = np.full(n, settings.comfort_max_f)
    hours = [dt.datetime.fromisoformat(r["hour_local"]).replace(tzinfo=None) for r in rows]
    profile = log.heat_gain_profile()
    gain = None if profile is None else np.array([profile[h.hour] for h in hours], dtype=float)
    snap_p = np.full((n, horizon), np.nan)
    snap_price = np.full((n, horizon), np.nan)
    snap_fc = np.zeros((n, horizon), dtype=bool)
    for i, r in enumerate(rows):
        if r["plan_made_utc"] == r["hour_utc"]:
            for matrix, name in ((snap_p, "plan_power_kw"), (snap_price, "window_prices")):
                values = r[name] or []
                matrix[i, :min(horizon, len(values))] = [np.nan if v is None else v for v in values[:horizon]]
            flags = r["window_forecast"] or []
            snap_fc[i, :min(horizon, len(flags))] = flags[:horizon]
    day, _ = calendar(hours)
    t0 = rows[0]["temp_start_f"] if rows[0]["temp_start_f"] is not None else settings.t_initial_f
    adapted = last_adapted_model(log)
    # The comparisons run on the best model of the room there is: the last one adaptation
    # accepted (it was in use from then on), else the workbook's.
    base = soft.with_values(t_initial_f=float(t0), **(adapted or {}))
    p_da, temp_da = day_ahead_plan(base, base, da, t_out, cmin, cmax, day, "highs", heat_gain_f=gain,
                                   plant_heat_gain_f=gain)
    p_hind, _ = solve_power(base, rt, t_out, cmin, cmax, "highs", heat_gain_f=gain)
    from .thermal import simulate_temperature_f
    temp_hind = simulate_temperature_f(base.t_initial_f, t_out, p_hind, base.epsilon, base.gamma_f_per_kw,
                                       **base.drive(gain))
    s = base
    p_in, temp_in = thermostat_schedule(s.t_initial_f, t_out, s.t_set_f, s.epsilon, s.gamma_f_per_kw, s.p_min_kw,
                                        s.p_max_kw, s.ramp_kw_per_h, s.p_initial_kw, s.min_part_load,
                                        **s.drive(gain))
    publish = meta.get("da_publish_hour", "14")
    options = MpcOptions(horizon_h=horizon, da_publish_hour=None if publish == "None" else int(publish),
                         solver="highs", **{f"plant_{k}": v for k, v in (adapted or {}).items()})
    return MpcResult(
        hour_start=hours, price_da=da, price_rt=rt, rt_filled=np.isnan(rt_raw), price_known=used,
        power_kw=power, temp_f=temp, comfort_min_f=cmin, comfort_max_f=cmax, objective=col("objective_usd"),
        n_forecast=np.array([int(r["window_forecast_h"] or 0) for r in rows]), snapshot_power_kw=snap_p,
        snapshot_price=snap_price, snapshot_forecast=snap_fc, power_da_plan_kw=p_da, temp_da_plan_f=temp_da,
        power_perfect_kw=p_hind, temp_perfect_f=temp_hind, power_inelastic_kw=p_in, temp_inelastic_f=temp_in,
        day=day, settings=settings, options=options, solver=meta.get("solver", "highs"), heat_gain_f=gain,
        forecast_name="the service's own (the Run sheet's outdoor temperatures)", levels_run=levels_run,
        notes=([f"{int(np.isnan(rt_raw).sum())} hour(s) not settled at RT yet: priced at the price used"]
               if np.isnan(rt_raw).any() else [])
        + ([f"{int(np.isfinite(measured).sum())} of {n} hour(s) end at a measured room temperature: "
            "the room column and the discomfort use it there, the model's prediction elsewhere"]
           if np.isfinite(measured).any() else [])
        + ([f"the comparisons (day-ahead plan, hindsight, thermostat) run on the model adaptation last accepted "
            f"({', '.join(f'{k} {v:g}' for k, v in adapted.items())}), not the workbook's"] if adapted else [])
        + ([f"{missed} hour(s) missed (service not running): the MPC columns there use the power the board "
            "was assumed to run (its last plan or the thermostat), an estimate; the Run sheet leaves their cost "
            "empty (unknown)"] if missed else []),
    )


def _level_run(row, p_max_kw, power_kw) -> int:
    """The level the board ran in a logged hour: the one sent, else its last plan's (from
    ``power_basis``), else (the thermostat) the level nearest the estimated power."""
    from .levels import power_to_level

    if row.get("level_sent") is not None:
        return int(row["level_sent"])
    basis = row.get("power_basis") or ""
    prefix = "board on its last plan (level "
    if basis.startswith(prefix):
        return int(basis[len(prefix):].rstrip(")"))
    return int(power_to_level(np.array([power_kw]), p_max_kw)[0])


def measured_end_f(rows) -> np.ndarray:
    """Per logged hour k, the room temperature measured at its end — the start of hour k+1 when
    that hour was measured (NaN otherwise, and for the last hour), °F."""
    out = np.full(len(rows), np.nan)
    for k in range(len(rows) - 1):
        value = rows[k + 1].get("room_temp_measured_f") if hasattr(rows[k + 1], "get") else \
            rows[k + 1]["room_temp_measured_f"]
        if value is not None:
            out[k] = float(value)
    return out


def last_adapted_model(log) -> Optional[dict]:
    """{epsilon, gamma_f_per_kw, outdoor_coupling, heat_gain_f} of the last model online adaptation
    accepted (the candidate of its check), or None."""
    try:
        accepted = [a for a in log.adaptations() if a["accepted"]]
    except Exception:  # a log without the adaptation table  # noqa: BLE001
        return None
    if not accepted:
        return None
    a = accepted[-1]
    values = {k: a[f"cand_{k}"] for k in ("epsilon", "gamma_f_per_kw", "outdoor_coupling", "heat_gain_f")}
    return {k: float(v) for k, v in values.items() if v is not None} or None


RUN_SHEET = "Run"
EVENTS_SHEET = "Events"


def write_report(log_path, target, now=None):
    """Write the run log as a workbook (atomically): Run, Events and the MPC sheets."""
    from openpyxl import Workbook
    from openpyxl.styles import Alignment, Font

    from .mpc_sheet import write_mpc_sheets
    from .sheetio import col_letter
    from .workbook import OpenpyxlStore, save_workbook

    with RunLog.open(log_path, lock=False, create=False) as log:
        rows = log.rows()
        events = log.events()
        meta = log.meta()
        result = mpc_result_from_log(log)
        costs = log.cost_summary()
        adaptations = log.adaptations()

    wb = Workbook()
    ws = wb.active
    ws.title = RUN_SHEET
    bold = Font(bold=True)
    ws["A1"] = "Autonomous hourly operation (written by alm-sheet run-report; do not edit)"
    ws["A1"].font = Font(bold=True, size=14)
    steps = [r for r in rows if r["kind"] == "step"]
    missed = len(rows) - len(steps)
    acked = [r for r in rows if r["level_sent"] is not None]
    # Hours run only: a missed hour's cost is unknown (NULL), never counted as $0.
    cost = float(sum(r["cost_hour_usd"] or 0.0 for r in steps))
    # Discomfort of the hours whose end was measured (the next hour's start), from the measurement.
    from .thermal import discomfort_f_h

    settings = result.settings
    ends = measured_end_f(rows)
    is_step = np.array([r["kind"] == "step" for r in rows])
    ok = np.isfinite(ends) & is_step
    measured_h = int(ok.sum())
    measured_disc = float(discomfort_f_h(ends[ok], settings.comfort_min_f, settings.comfort_max_f).sum()) \
        if measured_h else None
    summary = (
        ("ISO / location", f"{meta.get('iso', '')} {meta.get('location', '')}".strip(), ""),
        ("Board port", meta.get("port", ""), ""),
        ("Hours logged", len(rows), "h"),
        ("Hours run by the service", len(steps), "h"),
        ("Hours missed (service not running; cost and discomfort unknown)", missed, "h"),
        ("Hours with the plan acknowledged by the board", len(acked), "h"),
        ("Events (failures and notices)", len(events), ""),
        ("Cost at the price used, hours run (Σ price used × energy the board delivers for its level, else the "
         "thermostat's estimate)", cost, "$"),
        ("Cost settled + estimated, hours run (settled at RT + estimate at the price used)",
         costs["settled"] + costs["estimate"], "$"),
        ("Cost at settled RT prices, hours settled", costs["settled"], "$"),
        ("Hours settled at RT", costs["settled_h"], "h"),
        ("Estimate at the price used, hours not settled yet", costs["estimate"], "$"),
        ("Discomfort so far, hours run (model estimate from each hour's start)",
         float(sum(r["discomfort_hour_f_h"] or 0.0 for r in steps)), "°F·h"),
        (f"Discomfort so far, measured ({measured_h} h end at a measured room temperature)", measured_disc,
         "°F·h"),
        ("In short", headline_text(costs), ""),
        ("First hour", rows[0]["hour_local"], ""),
        ("Last hour", rows[-1]["hour_local"], ""),
        ("Report written", (now or dt.datetime.now()).strftime("%Y-%m-%d %H:%M:%S"), "local time"),
    )
    for i, (label, value, unit) in enumerate(summary, start=3):
        ws.cell(row=i, column=1, value=label)
        cell = ws.cell(row=i, column=2, value=value)
        if isinstance(value, str):
            cell.data_type = "s"
        elif isinstance(value, float):
            cell.number_format = "0.0000"
        ws.cell(row=i, column=3, value=unit)
    ws.column_dimensions["A"].width = 52
    header_row = 3 + len(summary) + 1
    for j, (name, _, header, fmt) in enumerate(STEP_COLUMNS, start=1):
        c = ws.cell(row=header_row, column=j, value=header)
        c.font = bold
        c.alignment = Alignment(wrap_text=True)
        for i, r in enumerate(rows, start=header_row + 1):
            v = r[name]
            if name in JSON_COLUMNS and v is not None:
                v = json.dumps(v)
            cell = ws.cell(row=i, column=j, value=_plain(v))
            if isinstance(cell.value, str):
                cell.data_type = "s"
            cell.number_format = fmt if fmt != "@" else "General"
    ws.freeze_panes = f"C{header_row + 1}"
    for j in range(2, len(STEP_COLUMNS) + 1):
        ws.column_dimensions[col_letter(j)].width = 14
    if any(r.get("room_temp_measured_f") is not None for r in rows):
        # The room as measured against the model's prediction for the same hour start.
        from openpyxl.chart import Reference

        from .charts import line_chart

        col = {c[0]: j for j, c in enumerate(STEP_COLUMNS, start=1)}
        last = header_row + len(rows)
        cats = Reference(ws, min_col=col["hour_local"], min_row=header_row + 1, max_row=last)
        chart = line_chart(ws, "Room temperature at the hour's start: measured and predicted", "°F",
                           [col["room_temp_measured_f"], col["room_temp_predicted_f"]], header_row, last, cats,
                           x_title="Hour", size=(7.5, 16))
        ws.add_chart(chart, "E3")

    es = wb.create_sheet(EVENTS_SHEET)
    es.append(["Hour (UTC)", "Logged at (UTC)", "Kind", "Message"])
    for c in es[1]:
        c.font = bold
    for e in events:
        es.append([e["hour_utc"], e["logged_at"], e["kind"], e["message"]])
    es.column_dimensions["A"].width = 26
    es.column_dimensions["B"].width = 26
    es.column_dimensions["D"].width = 100

    if adaptations:
        ad = wb.create_sheet("Adaptation")
        cols = [c for c in ADAPT_TABLE_COLUMNS]
        ad.append(["Online adaptation: every check of the model (docs/model.md, Adaptation)"])
        ad.append(cols)
        for c in ad[2]:
            c.font = bold
        for a in adaptations:
            ad.append([_plain(a[c]) if c != "accepted" else bool(a[c]) for c in cols])
        ad.column_dimensions["A"].width = 26
        ad.column_dimensions["C"].width = 44

    store = OpenpyxlStore(wb, Path(target).name)
    write_mpc_sheets(store, result, (now or dt.datetime.now()).strftime("%Y-%m-%d %H:%M:%S"))
    save_workbook(wb, target)
    return {"hours": len(rows), "events": len(events), "cost_so_far_usd": cost, "hours_run": len(steps),
            "hours_missed": missed, "so_far": headline_text(costs)}
