"""State feedback and online adaptation of ``alm-sheet run``.

Each step starts from the room temperature at the start of its hour:

- **measured**, from ``--room-temp FILE|CMD`` when given, else from the board's sensor when it
  has one (:attr:`alm_sheet.board.protocol.Status.room_temp_f`, the MCP9700 on AN0; current when
  the STATUS reply is);
- otherwise **predicted**: the model's prediction from the hour before (Eq. 1 with the power the
  AC was estimated to run), as before state feedback existed.

A reading that is missing, older than ``room_max_age_s``, from the future or outside
40..110 °F is not used; the model's prediction is, and the hour's events say why. The log keeps
both, ``room_temp_measured_f`` and ``room_temp_predicted_f``, and ``room_temp_source`` says which
one started the hour ("board", "file", "command" or "model").

With ``--adapt`` two consecutive measured hours whose power is known (the level acknowledged, or
the board's last plan; not a fail-safe hour on the AC's thermostat, whose power is the model's
own guess) make one observation (T(k), Tout(k), P(k)) → T(k+1) of :class:`alm_sheet.identification.online.OnlineAdapter`; its
state lives in the log (meta ``adapt_state``), so ``run --once`` from a timer adapts too, and
every check is a row of the log's ``adaptation`` table.
"""

from __future__ import annotations

import datetime as dt
import json
from typing import Optional

from ..identification.online import OnlineAdapter, ThermalModel
from ..runlog import RunLog, hour_key
from .clock import HOUR, UTC
from .config import RunConfig
from .inputs import RoomReadError, RoomReading, check_reading

ADAPT_META = "adapt_state"


def read_room(cfg: RunConfig, hour: dt.datetime, clock, events) -> tuple:
    """(°F or None, source) of the room at the start of ``hour``; a reading not used is reported
    in ``events`` (kind "room"), except a board that has no sensor or does not answer (the push
    reports the board)."""
    now = max(clock.now().astimezone(UTC), hour)
    if cfg.room_temp is not None:
        try:
            reading = cfg.room_temp.read(now)
        except RoomReadError as exc:
            events.append(("room", f"no reading ({exc}); the model's prediction is used"))
            return None, "model"
    elif cfg.room_from_board:
        reading = _board_reading(cfg, now)
        if reading is None:
            return None, "model"
    else:
        return None, "model"
    why = check_reading(reading, now, cfg.room_max_age_s)
    if why:
        events.append(("room", f"{why}; the model's prediction is used"))
        return None, "model"
    return float(reading.temp_f), reading.source


def _board_reading(cfg: RunConfig, now: dt.datetime) -> Optional[RoomReading]:
    """The board's room sensor (STATUS ``room_temp_f``, the board's averaged AN0 reading): it has
    no age of its own, so a reading is taken as current when its STATUS reply is; None without a
    sensor or a reply. STATUS needs no login (a wrong code would count toward the lockout)."""
    from ..board.client import BoardClient, BoardError

    factory = cfg.board_client or (lambda port: BoardClient(port, timeout=cfg.board_timeout_s,
                                                            retries=cfg.board_retries))
    try:
        with factory(cfg.port) as board:
            temp_f = getattr(board.status(), "room_temp_f", None)
    except BoardError:
        return None
    if temp_f is None:
        return None
    return RoomReading(float(temp_f), now, "board")


# ------------------------------------------------------------------------------- adaptation

def load_adapter(cfg: RunConfig, log: RunLog) -> Optional[OnlineAdapter]:
    """The adapter of this log (its saved state, unless the settings changed since), or None
    without ``--adapt``."""
    if not cfg.adapt:
        return None
    adapter = OnlineAdapter(ThermalModel.from_settings(cfg.settings), cfg.adapt_forgetting, cfg.adapt_min_hours,
                            cfg.adapt_window_h)
    text = log.meta().get(ADAPT_META)
    if text:
        state = json.loads(text)
        if state.get("initial") == list(adapter.model.regression()):
            adapter.restore(state)
            adapter.last_hour = state.get("last_hour")
    return adapter


def _power_known(row: dict) -> bool:
    """The hour's power is known (a level the board acknowledged, or its last plan within the link
    timeout), not the model's guess of the AC's own thermostat: a guess would teach the model itself."""
    return row.get("power_sent_kw") is not None or str(row.get("power_basis") or "").startswith("board on its")


def adapt_step(adapter: Optional[OnlineAdapter], log: RunLog, last: Optional[dict], hour: dt.datetime,
               measured_f: Optional[float], events, initial: ThermalModel) -> Optional[ThermalModel]:
    """Feed the hour that just ended (its start measured, its end = ``measured_f``) and return
    the model to use now (None without adaptation)."""
    if adapter is None:
        return None
    key = hour_key(hour)
    usable = (last is not None and measured_f is not None and last.get("room_temp_measured_f") is not None
              and last["hour_utc"] == hour_key(hour - HOUR) and last.get("power_est_kw") is not None
              and _power_known(last) and getattr(adapter, "last_hour", None) != key)  # a re-run hour: not twice
    if usable:
        update = adapter.observe(last["room_temp_measured_f"], last["t_out_f"], last["power_est_kw"], measured_f,
                                 when=key)
        adapter.last_hour = key
        if update is not None:
            log.add_adaptation(hour, update.as_row())
            if update.accepted:
                events.append(("adapt", f"new model {update.model.text()} ({update.reason})"))
        state = adapter.state()
        state.update(initial=list(initial.regression()), last_hour=key)
        log.set_meta(**{ADAPT_META: json.dumps(state)})
    return adapter.model
