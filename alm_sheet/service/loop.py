"""One step (fetch → forecast → estimate → solve → push → log) and the hourly loop."""

from __future__ import annotations

import datetime as dt
import threading
from typing import Optional

from ..errors import AlmSheetError, InputError
from ..levels import level_to_power_kw, power_to_level
from ..plan import hourly_cost
from ..runlog import RunLog, hour_key, settings_json
from ..thermal import discomfort_f_h
from .accounting import _estimate, _state, board_energy_kwh, format_row
from .clock import HOUR, UTC, hour_floor, next_step
from .config import RunConfig, RunSummary, StepFailure, StepOutcome
from .feedback import adapt_step, load_adapter, read_room
from ..identification.online import ThermalModel
from .inputs import FilePrices
from .window import build_window, solve_window

BOARD_MAX_HOURS = 48


def push_levels(cfg: RunConfig, levels, hour: dt.datetime, clock, stop, events):
    """Push with retries and backoff; returns (board Status, None) or (None, StepFailure) with
    the failure reported in ``events``."""
    from ..board.client import BoardClient, BoardError, WrongCodeError
    from ..board.clock import board_time

    factory = cfg.board_client or (lambda port: BoardClient(port, timeout=cfg.board_timeout_s,
                                                            retries=cfg.board_retries))
    local = hour.astimezone(cfg.tz)
    errors = []
    waits = (0.0,) + tuple(cfg.backoff_s)
    for attempt, wait in enumerate(waits):
        if wait and not clock.sleep(wait, stop):
            errors.append("stopped before the next retry")
            break
        # Later attempts happen later in the hour: sync the board to the time it really is.
        now_local = board_time(cfg.tz, max(clock.now().astimezone(UTC), hour))
        try:
            with factory(cfg.port) as board:
                return board.push_schedule(levels, start_hour=local.hour, code=cfg.code, now=now_local), None
        except WrongCodeError as exc:
            # Not retried: the board locks out after repeated wrong codes. A configuration error.
            message = (f"wrong activation code ({exc}); not retried, it would lock the board out: "
                       "check --code or $ALM_SHEET_BOARD_CODE")
            events.append(("board", message))
            return None, StepFailure(WrongCodeError.exit_code, message)
        except BoardError as exc:
            errors.append(str(exc))
    tries = len(errors) - (1 if errors and errors[-1].startswith("stopped") else 0)
    message = f"board unreachable after {tries} attempt(s): {errors[-1] if errors else '?'}"
    events.append(("board", f"{message}; its fail-safe runs the last plan until the link timeout, then the AC's "
                            "thermostat"))
    return None, StepFailure(BoardError.exit_code, message)


def run_step(cfg: RunConfig, log: RunLog, hour: dt.datetime, clock, stop: threading.Event,
             adapter=None) -> StepOutcome:
    """One hour: fetch → forecast → measure or estimate → (adapt) → solve → push → log row."""
    s = cfg.settings
    events = []
    # 1. prices
    try:
        fetched = cfg.prices.fetch(clock.now())
        for market, series in fetched.items():
            log.store_prices(market, series, source=cfg.prices.iso)
        price_failed = None
    except AlmSheetError as exc:
        price_failed = exc
        what = "price file unusable" if isinstance(cfg.prices, FilePrices) else "price download failed"
        events.append(("price", f"{what}: {exc}; using the prices fetched before and the last forecast"))
    da, rt = log.prices("DA"), log.prices("RT")
    temp_pred, p_prev, cost0, disc0, last = _state(cfg, log)
    # 3. state: the measured room temperature when there is a usable reading, else the prediction
    measured, room_source = read_room(cfg, hour, clock, events)
    temp0 = measured if measured is not None else temp_pred
    model = adapt_step(adapter, log, last, hour, measured, events, ThermalModel.from_settings(s))
    previous_plan = log.last_planned_row()
    last_acked = log.last_acked_row()
    # 2. forecast
    window = build_window(hour, cfg.horizon_h, da, rt, cfg.outdoor, previous_plan)
    # 4. solve
    plan_power = plan_levels = None
    objective = None
    plan_made = hour
    if window.price is None:
        events.append(("price", "no price for some hour of the window (nothing fetched yet); "
                                "keeping the previous plan"))
        solved = None
    else:
        solved = solve_window(cfg, window, temp0, p_prev, events, model)
    if solved is not None:
        plan_power, objective = solved
        plan_levels = [int(v) for v in power_to_level(plan_power, s.p_max_kw)]
    elif previous_plan is not None:
        made = dt.datetime.fromisoformat(previous_plan["plan_made_utc"]).astimezone(UTC)
        j = int((hour - made) / HOUR)
        if j < len(previous_plan["plan_levels"]):
            plan_levels = previous_plan["plan_levels"][j:]
            plan_power = previous_plan["plan_power_kw"][j:]
            plan_made = made
    # 5. push
    status = failure = None
    if plan_levels:
        status, failure = push_levels(cfg, plan_levels[:BOARD_MAX_HOURS], hour, clock, stop, events)
    else:
        events.append(("plan", "no plan to push: the board stays on its fail-safe"))
        if window.price is None:
            failure = StepFailure(getattr(price_failed, "exit_code", 5), "no plan to push: "
                                  + (str(price_failed) if price_failed else "no price for some hour of the window"))
        else:
            failure = StepFailure(4, "no plan to push: the solver failed and there is no earlier plan")
    level_sent = int(status.level) if status is not None else None
    # 6. accounting: what the board delivers for the level it runs (sent, else its last plan's;
    # min on/off times included) is the power the room estimate and the cost count, not level·Pmax/20
    # (power_sent_kw, logged beside it). In its fail-safe the AC runs its thermostat (estimated).
    # The board's own actuation (output mode and minimum on/off times from its STATUS); the settings'
    # only when it did not answer (or its firmware, 2.0, does not report the minimum times).
    from ..board.actuation import mismatch, runs  # the board package (pyserial) only when a run steps

    board = runs(status, s.board) if status is not None else None
    differs = mismatch(status, s, cfg.port) if status is not None else None
    if differs is not None:
        events.append(("board", f"the board runs {differs.board} but the settings (board_output, min_on_min, "
                                f"min_off_min) say {differs.settings}: accounting the board's; make them agree "
                                f"('{differs.command}', or the settings' {differs.inputs})"))
    energy_board = board_energy_kwh(cfg, log, hour, level_sent, last_acked, board)
    t_out = float(window.t_out[0])
    p_est, basis, temp_end = _estimate(cfg, hour, temp0, t_out, level_sent, last_acked, events, model, energy_board)
    keep = plan_made != hour
    kept_prices = previous_plan["window_prices"][int((hour - plan_made) / HOUR):] if keep else None
    if window.price is not None:
        price_used, price_source = float(window.price[0]), window.price_source
    elif kept_prices:
        price_used, price_source = float(kept_prices[0]), "last forecast"
    else:
        price_used, price_source = da.get(hour), ("DA" if hour in da else None)
    if price_failed and price_source:
        price_source += " (cached)"
    power_sent = float(level_to_power_kw(level_sent, s.p_max_kw)) if level_sent is not None else None
    power_cost = p_est  # the board's energy for its level (kWh in one hour = kW), else the thermostat's
    cost_hour = float(hourly_cost(price_used, power_cost)) if price_used is not None else None
    settled = rt.get(hour)
    disc = float(discomfort_f_h(temp_end, s.comfort_min_f, s.comfort_max_f))
    disc = 0.0 if disc < 1e-6 else disc
    row = {
        "hour_utc": hour_key(hour),
        "hour_local": hour.astimezone(cfg.tz).isoformat(),
        "kind": "step",
        "price_used_per_mwh": price_used,
        "price_source": price_source,
        "price_da_per_mwh": window.price_da_now,
        "rt_settled_per_mwh": rt.get(hour),
        "window_forecast_h": int(window.forecast.sum()) if window.price is not None else None,
        "t_out_f": t_out,
        "temp_start_f": temp0,
        "temp_end_f": temp_end,
        "plan_made_utc": hour_key(plan_made) if plan_levels else None,
        "objective_usd": objective,
        "level_planned": plan_levels[0] if plan_levels else None,
        "level_sent": level_sent,
        "power_sent_kw": power_sent,
        "power_est_kw": p_est,
        "power_basis": basis,
        "board_ack": ("ack" if status is not None else "no ack") if plan_levels else "nothing to send",
        "board_level": int(status.output_level) if status is not None else None,
        "board_mode": status.mode if status is not None else None,
        "board_timeout_min": int(status.timeout_min) if status is not None else None,
        "cost_hour_usd": cost_hour,
        "cost_so_far_usd": cost0 + (cost_hour or 0.0),
        "cost_settled_usd": float(hourly_cost(settled, power_cost)) if settled is not None else None,
        "energy_board_kwh": energy_board,
        "cost_board_usd": float(hourly_cost(price_used, energy_board))
        if energy_board is not None and price_used is not None else None,
        "room_temp_measured_f": measured,
        "room_temp_predicted_f": temp_pred,
        "room_temp_source": room_source,
        "discomfort_hour_f_h": disc,
        "discomfort_so_far_f_h": disc0 + disc,
        "events": "; ".join(f"{k}: {m}" for k, m in events) or None,
        # A kept plan stores the rest of the plan and prices it was made with, from this hour.
        "plan_levels": plan_levels or None,
        "plan_power_kw": [float(v) for v in plan_power] if plan_power is not None else None,
        "window_prices": kept_prices if keep else [float(v) for v in window.price] if window.price is not None
        else None,
        "window_forecast": None if keep or window.price is None else [bool(v) for v in window.forecast],
    }
    return StepOutcome(row, events, failure)


def missed_row(cfg: RunConfig, log: RunLog, hour: dt.datetime, adapter=None) -> StepOutcome:
    """A row for an hour the service was not running: what the board did on its own. Its cost
    and discomfort are unknown (NULL): nothing says what the AC really drew."""
    temp0, _, cost0, disc0, _ = _state(cfg, log)
    last_acked = log.last_acked_row()
    t_out = cfg.outdoor.at(hour)
    model = adapter.model if adapter is not None else None
    # On its last plan the board delivered this (an estimate, like power_est_kw); its cost is unknown.
    energy_board = board_energy_kwh(cfg, log, hour, None, last_acked)
    p_est, basis, temp_end = _estimate(cfg, hour, temp0, t_out, None, last_acked, [], model, energy_board)
    da = log.prices("DA")
    rt = log.prices("RT")
    message = f"the service was not running at this hour; estimate: {basis}"
    row = {
        "hour_utc": hour_key(hour), "hour_local": hour.astimezone(cfg.tz).isoformat(), "kind": "missed",
        "price_used_per_mwh": da.get(hour), "price_source": "DA" if hour in da else None,
        "price_da_per_mwh": da.get(hour), "rt_settled_per_mwh": rt.get(hour), "t_out_f": t_out,
        "temp_start_f": temp0, "temp_end_f": temp_end, "power_est_kw": p_est, "power_basis": basis,
        # Unknown, not 0: the "so far" totals stay those of the hours run (they say how many were missed).
        "board_ack": "not run", "cost_hour_usd": None, "cost_so_far_usd": cost0, "discomfort_hour_f_h": None,
        "discomfort_so_far_f_h": disc0, "events": f"missed: {message} (cost and discomfort unknown)",
        "room_temp_predicted_f": temp0, "room_temp_source": "model",
        "energy_board_kwh": energy_board,
    }
    return StepOutcome(row, [("missed", message)])


def check_meta(cfg: RunConfig, log: RunLog, clock_name: str):
    """A log belongs to one ISO and location; settings changes are recorded as an event."""
    meta = log.meta()
    iso = cfg.prices.iso
    loc = cfg.prices.location
    if "iso" in meta and (meta["iso"], meta["location"]) != (iso, loc):
        raise InputError(f"this log was written for {meta['iso']} {meta['location']}, not {iso} {loc}; "
                         "use another --log", where=str(log.path))
    new = settings_json(cfg.settings)
    if cfg.heat_gain_profile_f is not None:  # part of the model: a changed profile is a settings change
        import json

        new = json.dumps({**json.loads(new), "heat_gain_profile_f": [float(v) for v in cfg.heat_gain_profile_f]},
                         sort_keys=True)
    changed = "settings" in meta and meta["settings"] != new
    log.set_meta(iso=iso, location=loc, port=cfg.port, horizon_h=cfg.horizon_h,
                 da_publish_hour=getattr(cfg.prices, "da_publish_hour", None), settings=new,
                 solver=cfg.backend, clock=clock_name)
    return changed


def run(cfg: RunConfig, clock, until: Optional[dt.datetime] = None, once: bool = False,
        stop: Optional[threading.Event] = None) -> RunSummary:
    """Run hourly steps until ``stop`` is set (SIGTERM/Ctrl-C), ``until`` (exclusive hour) is
    reached, or — with ``once`` — after one step. A wrong activation code on the first step
    stops at once (a configuration error; retrying every hour would lock the board out);
    every other failure is logged and the next hour runs."""
    stop = stop or threading.Event()
    say = cfg.say
    summary = RunSummary()
    with RunLog.open(cfg.log_path) as log:
        if check_meta(cfg, log, clock.name):
            log.add_event("settings", "settings changed since the last run", hour_floor(clock.now()))
        resumed = log.last_hour()
        say(f"alm-sheet run: {cfg.prices.describe()} -> board {cfg.port}; log {cfg.log_path}"
            + (f" (resuming after {resumed.astimezone(cfg.tz):%Y-%m-%d %H:%M %Z})" if resumed else ""))
        log.add_event("start", f"service started ({clock.name} clock)", hour_floor(clock.now()))
        adapter = load_adapter(cfg, log)
        reason = None
        previous = log.cost_summary()  # the line before (hours settled since are named)
        while not stop.is_set():
            now = clock.now().astimezone(UTC)
            last = log.last_hour()
            step = next_step(now, cfg.tz, last)
            hour = step.hour
            if until is not None and hour >= until:
                break
            if step.due > now:  # this hour is logged already
                if once:
                    say(f"hour {hour_floor(now).astimezone(cfg.tz):%Y-%m-%d %H:%M %Z} is already logged; "
                        "nothing to do")
                    break
                if not clock.wait_until(step.due, stop):
                    break
                continue
            if last is not None and hour > last + HOUR:
                gap = last + HOUR
                while gap < hour:
                    out = missed_row(cfg, log, gap, adapter)
                    if log.append(out.row, out.events):
                        counts = log.cost_summary()
                        say(format_row(out.row, cfg.tz, counts, previous))
                        previous = counts
                        summary.hours += 1
                    gap += HOUR
            out = run_step(cfg, log, hour, clock, stop, adapter)
            if log.append(out.row, out.events):
                counts = log.cost_summary()
                say(format_row(out.row, cfg.tz, counts, previous))
                previous = counts
                summary.hours += 1
            summary.steps += 1
            summary.last_failure = out.failure
            if summary.steps == 1 and out.failure is not None and out.failure.exit_code == 6:
                summary.wrong_code = True
                reason = "wrong activation code"
                break
            if once:
                break
        if reason is None and stop.is_set() and not (once and summary.steps):
            # A stop during the last step of a bounded run left nothing to do: that run is done.
            left = None if until is None else max(0, (until - next_step(clock.now(), cfg.tz, log.last_hour()).hour)
                                                  // HOUR)
            summary.hours_left = left
            reason = "stop requested" if left is None or left > 0 else None
        reason = reason or "done"
        summary.reason = reason
        log.add_event("stop", f"service stopped ({reason}) after {summary.hours} hour(s)", hour_floor(clock.now()))
    say(f"alm-sheet run: stopped ({reason}); {summary.hours} hour(s) logged")
    return summary
