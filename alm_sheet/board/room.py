"""A simulated room for the virtual board (``board-sim --room``): what the board's sensor reads.

The room follows the model of :mod:`alm_sheet.thermal` in continuous time, so it can advance by
any span, not only whole hours: over Δ hours at constant power P and outdoor temperature,

    T(t+Δ) = ε^Δ·T(t) + (1−ε^Δ)·(β·Tout + γ·P + g)

which is exactly Eq. 1 for Δ = 1 h (°F, kW, γ °F/kW). Spans are cut at clock-hour boundaries
(Tout is hourly).

It plugs into the virtual board's room hook (:class:`alm_sheet.board.sim.VirtualBoard` ``room=``):
the board calls :meth:`RoomModel.advance` with the board seconds that passed and the fraction of
full power the AC ran — 1.0/0.0 for the compressor called or not (relay output), level/20 (PWM
output), or None while the relay is released and the AC runs on its own thermostat, modelled as a
thermostat that holds ``t_set_f`` (the power that brings the room to it by the end of each piece,
within 0..Pmax) — and :meth:`RoomModel.read_f` becomes the board's AN0 reading. The room keeps its
own clock (``start`` plus the seconds it was advanced), so it runs at the board's ``--speed``.
Pure Python.
"""

from __future__ import annotations

import datetime as dt
import threading
from dataclasses import dataclass
from typing import Callable, Optional

UTC = dt.timezone.utc
HOUR_S = 3600.0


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
    """The room's state (°F) at its own time (aware UTC). ``t_out_at(hour_start_utc)`` gives Tout (°F).

    ``on_hour(text)``, when set, is called at each clock hour the room passes, with a line saying
    the time, the temperature, the mean power of the hour and how the AC ran (``board-sim --room``
    prints it)."""

    def __init__(self, params: RoomParams, t_out_at: Callable[[dt.datetime], float], start: dt.datetime,
                 t_initial_f: float = 74.0, tz=None, on_hour: Optional[Callable[[str], None]] = None):
        self.params = params.check()
        self.t_out_at = t_out_at
        self.now = start.astimezone(UTC)
        self.tz = tz or start.tzinfo
        self.temp_f = float(t_initial_f)
        self.energy_kwh = 0.0
        self.on_hour = on_hour
        self.lock = threading.Lock()
        self._hour_kwh = 0.0
        self._hour_modes = set()

    def advance(self, seconds: float, power_fraction: Optional[float]) -> float:
        """Run the AC for ``seconds`` at ``power_fraction`` of Pmax (0..1), or on its own thermostat
        (None). Returns the temperature after it, °F."""
        p = self.params
        left = max(0.0, float(seconds))
        with self.lock:
            while left > 0.0:
                hour_start = self.now.replace(minute=0, second=0, microsecond=0)
                to_boundary = (hour_start + dt.timedelta(hours=1) - self.now).total_seconds()
                step_s = min(left, to_boundary)
                hours = step_s / HOUR_S
                drive = p.outdoor_coupling * float(self.t_out_at(hour_start)) + p.heat_gain_f
                if power_fraction is None:
                    power = thermostat_kw(self.temp_f, drive, p, hours)
                    self._hour_modes.add("thermostat")
                else:
                    power = min(max(float(power_fraction), 0.0), 1.0) * p.p_max_kw
                    self._hour_modes.add("board")
                self.temp_f = relax_f(self.temp_f, drive, power, p, hours)
                self.energy_kwh += power * hours
                self._hour_kwh += power * hours
                self.now += dt.timedelta(seconds=step_s)
                left -= step_s
                if step_s == to_boundary:
                    self._hour_done()
            return self.temp_f

    def _hour_done(self):
        if self.on_hour is not None:
            local = self.now.astimezone(self.tz) if self.tz else self.now
            how = " and ".join(sorted(self._hour_modes)) or "idle"
            self.on_hour(f"room {local:%Y-%m-%d %H:%M:%S} {self.temp_f:.2f} °F; the hour before: "
                         f"{self._hour_kwh:.2f} kWh ({how})")
        self._hour_kwh = 0.0
        self._hour_modes = set()

    def read_f(self) -> float:
        """The sensor reading: the room's temperature now (°F)."""
        with self.lock:
            return self.temp_f
