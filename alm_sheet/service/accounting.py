"""Accounting of an hour: the power the AC is estimated to run (level sent, the board's last plan,
or its thermostat), the room temperature it leads to, and the readable log line."""

from __future__ import annotations

import datetime as dt
from typing import Optional

from .. import actuation
from ..levels import level_to_power_kw
from ..runlog import RunLog, headline_text, hour_key, so_far_text
from ..settings import Settings
from ..thermal import next_temperature_f, power_to_reach_kw
from .clock import HOUR, UTC, day_position
from .config import RunConfig


def _thermostat_power(settings: Settings, temp_f, t_out_f, model=None, heat_gain_f=None):
    """What the AC's own thermostat runs for one hour (the board's fail-safe); ``model`` (a
    ThermalModel, default the settings' with ``heat_gain_f``, g of the hour or None for the
    constant) is the room the thermostat acts on."""
    if model is None:
        want = power_to_reach_kw(temp_f, settings.t_set_f, t_out_f, settings.epsilon, settings.gamma_f_per_kw,
                                 **settings.drive(heat_gain_f))
    else:
        want = power_to_reach_kw(temp_f, settings.t_set_f, t_out_f, model.epsilon, model.gamma_f_per_kw,
                                 model.outdoor_coupling, model.heat_gain_f)
    return float(min(max(want, settings.p_min_kw), settings.p_max_kw))


def assumed_level(last_acked: Optional[dict], hour: dt.datetime):
    """The level the board runs at ``hour`` on its own: the last acknowledged plan, as long as
    its link timeout has not fired (no contact since that push) and the plan reaches the hour."""
    if not last_acked or not last_acked.get("plan_levels"):
        return None
    made = dt.datetime.fromisoformat(last_acked["hour_utc"]).astimezone(UTC)
    idle = hour - made
    timeout = dt.timedelta(minutes=last_acked.get("board_timeout_min") or 90)
    j = int(idle / HOUR)
    if idle >= timeout or j >= len(last_acked["plan_levels"]):
        return None
    return int(last_acked["plan_levels"][j])


# Hours of the board's past levels replayed before an hour: its compressor state (running or
# paused, for how long) at the hour's start depends on them; the min on/off times are minutes.
BOARD_HISTORY_H = 6
_LAST_PLAN = "board on its last plan (level "


def board_levels_before(log: RunLog, hour: dt.datetime, n_hours: int = BOARD_HISTORY_H) -> list:
    """Levels the board ran in the hours just before ``hour`` (oldest first): back to the last hour
    it did not run one (fail-safe, or not logged), where it took the AC over afresh."""
    rows = log.conn.execute("SELECT hour_utc, level_sent, power_basis FROM steps WHERE hour_utc < ? "
                            "ORDER BY hour_utc DESC LIMIT ?", (hour_key(hour), n_hours)).fetchall()
    levels, expect = [], hour - HOUR
    for r in rows:
        basis = r["power_basis"] or ""
        if r["hour_utc"] != hour_key(expect):
            break
        if r["level_sent"] is not None:
            levels.append(int(r["level_sent"]))
        elif basis.startswith(_LAST_PLAN):
            levels.append(int(basis[len(_LAST_PLAN):].rstrip(")")))
        else:
            break
        expect -= HOUR
    return levels[::-1]


def board_power_kw(settings: Settings, level: int, before=(), board: Optional[dict] = None) -> float:
    """Average power (kW) the board delivers in an hour at ``level`` after the levels ``before``
    (min on/off times included, :func:`alm_sheet.actuation.delivered_power_kw`); ``board``: the
    actuation keywords the board runs (its STATUS, :func:`alm_sheet.board.actuation.runs`), None:
    the settings' ``board_output``, ``min_on_min``, ``min_off_min``."""
    keywords = settings.board if board is None else board
    return float(actuation.delivered_power_kw(list(before) + [int(level)], settings.p_max_kw, **keywords)[-1])


def board_energy_kwh(cfg: RunConfig, log: RunLog, hour: dt.datetime, level_sent, last_acked,
                     board: Optional[dict] = None) -> Optional[float]:
    """Energy (kWh) the board delivers in ``hour``: for the level sent, else for the level of its
    last plan; None while it is in its fail-safe (the AC's thermostat runs, nothing says what).
    ``board``: the actuation it reported (None: the settings')."""
    level = level_sent if level_sent is not None else assumed_level(last_acked, hour)
    if level is None:
        return None
    return board_power_kw(cfg.settings, level, board_levels_before(log, hour), board)  # kW for 1 h


def _state(cfg: RunConfig, log: RunLog):
    last = log.last_row()
    s = cfg.settings
    if last is None:
        return float(s.t_initial_f), s.p_initial_kw, 0.0, 0.0, last
    return (float(last["temp_end_f"]), last["power_est_kw"], float(last["cost_so_far_usd"] or 0.0),
            float(last["discomfort_so_far_f_h"] or 0.0), last)


def _estimate(cfg, hour, temp0, t_out, level_sent, last_acked, events, model=None, board_kw=None):
    """(power estimate kW, basis, temp at end); ``model`` (ThermalModel) predicts the room, default
    the settings' ε and γ. ``board_kw``: the average power the board delivers for the level it runs
    (:func:`board_energy_kwh`, min on/off times included), the estimate while it runs a level;
    None: the level's level/20·Pmax."""
    s = cfg.settings
    gain = cfg.heat_gain_f([hour])
    gain = None if gain is None else float(gain[0])
    if level_sent is not None:
        p = float(level_to_power_kw(level_sent, s.p_max_kw)) if board_kw is None else float(board_kw)
        basis = "level sent"
    else:
        lvl = assumed_level(last_acked, hour)
        if lvl is not None:
            p = float(level_to_power_kw(lvl, s.p_max_kw)) if board_kw is None else float(board_kw)
            basis = f"{_LAST_PLAN}{lvl})"
        else:
            p, basis = _thermostat_power(s, temp0, t_out, model, gain), "thermostat (board in its fail-safe)"
    if model is None:
        return p, basis, float(next_temperature_f(temp0, t_out, p, s.epsilon, s.gamma_f_per_kw, **s.drive(gain)))
    return p, basis, float(next_temperature_f(temp0, t_out, p, model.epsilon, model.gamma_f_per_kw,
                                              model.outdoor_coupling, model.heat_gain_f))


def format_row(row: dict, tz=None, counts=None, previous=None) -> str:
    """One readable log line per hour (on a DST change day, which hour of how many);
    ``counts`` = :meth:`RunLog.cost_summary` (the headline: settled cost and the estimate), or
    (hours run, hours missed) for the older total at the price used; ``previous`` = the summary
    of the line before (names hours settled since then)."""
    local = dt.datetime.fromisoformat(row["hour_local"])
    price = row["price_used_per_mwh"]
    when = local.isoformat(" ", "minutes")
    if tz is not None:
        index, n = day_position(local, tz)
        if n != 24:
            when += f" (hour {index} of a {n}-hour day)"
    parts = [when,
             f"price {price:.2f} $/MWh ({row['price_source']})" if price is not None else "price -"]
    if row["kind"] == "missed":
        parts.append("MISSED (service not running)")
    else:
        levels = row.get("plan_levels") or []
        parts.append(f"plan {','.join(str(v) for v in levels[:12])}{'…' if len(levels) > 12 else ''}"
                     if levels else "no plan")
        parts.append(f"sent level {row['level_sent']} (board {row['board_mode']})" if row["level_sent"] is not None
                     else f"not sent ({row['board_ack']})")
    source = row.get("room_temp_source")
    if row.get("room_temp_measured_f") is not None:
        parts.append(f"room {row['room_temp_measured_f']:.2f} °F measured ({source}) -> {row['temp_end_f']:.2f} °F")
    elif row.get("temp_start_f") is not None:  # start -> end, as for a measured hour
        parts.append(f"room {row['temp_start_f']:.2f} °F predicted (model) -> {row['temp_end_f']:.2f} °F")
    else:
        parts.append(f"room {row['temp_end_f']:.2f} °F")
    if isinstance(counts, dict):
        parts.append(headline_text(counts, console=True, previous=previous))
    else:
        parts.append(so_far_text(row["cost_so_far_usd"], *counts) if counts is not None
                     else f"cost at the price used ${row['cost_so_far_usd']:.4f}")
    parts.append(f"discomfort {row['discomfort_so_far_f_h']:.2f} °F·h")
    line = "  ".join(parts)
    if row.get("events"):
        line += f"  [{row['events']}]"
    return line
