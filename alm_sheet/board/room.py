"""A simulated room for the virtual board (``board-sim --room``): the plant of the closed-loop twin.

The room follows the model of :mod:`alm_sheet.thermal` in continuous time, so it can advance by
any span, not only whole hours: over Δ hours at constant power P and outdoor temperature,

    T(t+Δ) = ε^Δ·T(t) + (1−ε^Δ)·(β·Tout + γ·P + g)

which is exactly Eq. 1 for Δ = 1 h (°F, kW, γ °F/kW). Spans are cut at clock-hour boundaries
(Tout is hourly). With the board's relay off (default mode), the AC runs on its own thermostat:
the power that brings the room to ``t_set_f`` by the end of the piece, within 0..Pmax.

The interface the simulator calls is small and knows nothing of the wire protocol:
:meth:`RoomModel.advance_to` (a time, the level running until then, relay on/off) and
:meth:`RoomModel.read_f`, and :meth:`RoomModel.set_clock` for a clock the PC sets. A room made
with ``start=None`` waits for that first clock set: it starts there, at ``t_initial_f``.
Pure Python + numpy.
"""

from __future__ import annotations

import datetime as dt
import threading
from dataclasses import dataclass
from typing import Callable, Optional

UTC = dt.timezone.utc
HOUR_S = 3600.0
MAX_LEVEL = 20


@dataclass(frozen=True)
class RoomParams:
    """The true plant: ε, γ (°F/kW), β, g (°F), the unit's Pmax (kW) and the AC thermostat's set point."""

    epsilon: float = 0.8
    gamma_f_per_kw: float = -1.5
    outdoor_coupling: float = 1.0
    heat_gain_f: float = 0.0
    p_max_kw: float = 20.0
    t_set_f: float = 72.0

    def check(self):
        if not 0.0 < self.epsilon < 1.0:
            raise ValueError(f"room epsilon must be in (0, 1), got {self.epsilon}")
        if not self.gamma_f_per_kw < 0.0:
            raise ValueError(f"room gamma must be < 0 °F/kW, got {self.gamma_f_per_kw}")
        if not 0.0 <= self.outdoor_coupling <= 1.0:
            raise ValueError(f"room outdoor coupling must be in [0, 1], got {self.outdoor_coupling}")
        if not self.p_max_kw > 0.0:
            raise ValueError(f"room Pmax must be > 0 kW, got {self.p_max_kw}")
        return self


def relax_f(temp_f, drive_f, power_kw, params: RoomParams, hours: float) -> float:
    """T after ``hours`` at constant power and driving temperature β·Tout + g (``drive_f``), °F."""
    decay = params.epsilon ** hours
    return decay * temp_f + (1.0 - decay) * (drive_f + params.gamma_f_per_kw * power_kw)


def thermostat_kw(temp_f, drive_f, params: RoomParams, hours: float) -> float:
    """Power that brings the room to the set point after ``hours``, within 0..Pmax (kW)."""
    decay = params.epsilon ** hours
    want = ((params.t_set_f - decay * temp_f) / (1.0 - decay) - drive_f) / params.gamma_f_per_kw
    return min(max(want, 0.0), params.p_max_kw)


class RoomModel:
    """The room's state (°F) at a time (aware UTC). ``t_out_at(hour_start_utc)`` gives Tout (°F).

    ``start=None``: the room has no time yet (``now`` is None) and does not advance until
    :meth:`set_clock` gives it one (board-sim with a constant outdoor temperature: the room
    starts at the first clock the PC sets, whatever the wall clock says)."""

    def __init__(self, params: RoomParams, t_out_at: Callable[[dt.datetime], float], start: Optional[dt.datetime],
                 t_initial_f: float = 74.0):
        self.params = params.check()
        self.t_out_at = t_out_at
        self.now = start.astimezone(UTC) if start is not None else None
        self.temp_f = float(t_initial_f)
        self.energy_kwh = 0.0
        self.lock = threading.Lock()

    def advance_to(self, when: dt.datetime, level: Optional[int], relay_on: bool) -> float:
        """Run the AC at ``level`` (relay on) or on its thermostat (relay off) until ``when``;
        a time before the room's own is ignored (the state is not rewound). Returns °F."""
        when = when.astimezone(UTC)
        p = self.params
        with self.lock:
            while self.now is not None and self.now < when:
                hour_start = self.now.replace(minute=0, second=0, microsecond=0)
                piece_end = min(when, hour_start + dt.timedelta(hours=1))
                hours = (piece_end - self.now).total_seconds() / HOUR_S
                drive = p.outdoor_coupling * float(self.t_out_at(hour_start)) + p.heat_gain_f
                if relay_on and level is not None:
                    power = min(max(int(level), 0), MAX_LEVEL) / MAX_LEVEL * p.p_max_kw
                else:
                    power = thermostat_kw(self.temp_f, drive, p, hours)
                self.temp_f = relax_f(self.temp_f, drive, power, p, hours)
                self.energy_kwh += power * hours
                self.now = piece_end
            return self.temp_f

    def set_clock(self, when: dt.datetime) -> Optional[dt.datetime]:
        """The clock was set to ``when`` (not time passing): the room's time becomes ``when`` and
        its temperature stays. Returns the room's time before (None: it had none yet)."""
        with self.lock:
            before, self.now = self.now, when.astimezone(UTC)
            return before

    def read_f(self) -> float:
        """The sensor reading: the room's temperature now (°F)."""
        with self.lock:
            return self.temp_f
