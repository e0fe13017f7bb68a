"""What the board actually runs for a schedule of levels: a pure mirror of the firmware's
actuation (firmware/core/board.c, ``update_outputs`` and ``board_tick_second``).

Relay mode (single-stage AC): level n asks for n·180 s of compressor time in the hour,
run from the start of the hour; every run lasts at least ``min_on`` and every pause at
least ``min_off``, across hour boundaries. Taking the AC over from its thermostat counts
as a fresh stop (the thermostat may have just stopped the compressor), so the first run
waits ``min_off``. PWM mode (0-10 V, variable-speed unit): level n is n/20 of full power
all hour.

    on_s[k] = compressor seconds in hour k        (0..3600)
    P_delivered[k] = P_max · on_s[k] / 3600        (kW, the hour's average)

The firmware's own numbers are in its STATUS (``on_s_last_hour``); tests check this
mirror against the host build second by second. :func:`compressor_seconds` jumps from one
switching instant to the next (a year of hours in milliseconds); it gives exactly the seconds of
:func:`compressor_seconds_by_second`, the literal second-by-second transcription of the firmware.

The plan side (:func:`board_delivery`) turns a level schedule into the energy the board
delivers in each hour and the room temperatures that energy leads to, with the thermal model
``T(k+1) = ε·T(k) + (1−ε)·(β·Tout(k) + γ·P_delivered(k) + g(k))``.
"""

import numpy as np

SECONDS_PER_HOUR = 3600
ON_S_PER_LEVEL = 180
N_LEVELS = 20


DEFAULT_MODE = "relay"
DEFAULT_MIN_ON_MIN = 3
DEFAULT_MIN_OFF_MIN = 5
_COMP_S_MAX = 0xFFFF  # the firmware's 16-bit seconds counter saturates


def board_settings(output_mode: str = DEFAULT_MODE, min_on_min: int = DEFAULT_MIN_ON_MIN,
                   min_off_min: int = DEFAULT_MIN_OFF_MIN) -> dict:
    """The actuation keywords of :func:`board_delivery` (the board's factory settings by default)."""
    if output_mode not in ("relay", "pwm"):
        raise ValueError(f"output mode {output_mode!r} is neither 'relay' nor 'pwm'")
    return {"mode": output_mode, "min_on_min": int(min_on_min), "min_off_min": int(min_off_min)}


def describe(mode: str = DEFAULT_MODE, min_on_min: int = DEFAULT_MIN_ON_MIN, min_off_min: int = DEFAULT_MIN_OFF_MIN) -> str:
    """How the Results name the actuation they assume: 'relay, min on 3 min, min off 5 min'."""
    if mode == "pwm":
        return "pwm (0-10 V, level/20 of full power)"
    return f"relay, min on {min_on_min} min, min off {min_off_min} min"


def compressor_seconds(levels, min_on_min: int = DEFAULT_MIN_ON_MIN, min_off_min: int = DEFAULT_MIN_OFF_MIN,
                       mode: str = DEFAULT_MODE) -> np.ndarray:
    """Compressor seconds (relay mode) or full-power seconds (PWM mode) the board delivers in
    each hour of ``levels`` (whole numbers 0..20), the board taking over at the first hour's start.

    Event-driven: the firmware checks its outputs after every second (and at the hour's start
    with the new level); between switches the conditions only grow true, so the next switch is
    at the first second that satisfies them."""
    levels = [int(v) for v in levels]
    n = len(levels)
    out = np.zeros(n, dtype=int)
    if n == 0:
        return out
    if mode == "pwm":
        # level/20 of every second, carried in a fraction < 20: 3600·n/20 = 180·n exactly per hour
        return np.asarray(levels, dtype=int) * ON_S_PER_LEVEL
    min_on, min_off = 60 * int(min_on_min), 60 * int(min_off_min)
    comp_on, comp_s = False, 0  # taking over: a fresh stop
    for h in range(n):
        target = levels[h] * ON_S_PER_LEVEL
        hour_on, tau = 0, 0  # tau: seconds of the hour elapsed at the current check instant
        while True:
            # the check at instant tau (one switch at most per instant)
            if comp_on:
                if hour_on >= target and comp_s >= min_on:
                    comp_on, comp_s = False, 0
            elif target > hour_on and target - hour_on >= min_on and comp_s >= min_off:
                comp_on, comp_s = True, 0
            # the next instant the state could switch, or the end of the hour
            if comp_on:
                d = max(1, target - hour_on, min_on - comp_s)
            elif target > hour_on and target - hour_on >= min_on:
                d = max(1, min_off - comp_s)
            else:
                d = SECONDS_PER_HOUR
            d = min(d, SECONDS_PER_HOUR - tau)
            tau += d
            comp_s = min(comp_s + d, _COMP_S_MAX)
            if comp_on:
                hour_on += d
            if tau >= SECONDS_PER_HOUR:
                break
        out[h] = hour_on
    return out


def compressor_seconds_by_second(levels, min_on_min: int = DEFAULT_MIN_ON_MIN,
                                 min_off_min: int = DEFAULT_MIN_OFF_MIN, mode: str = DEFAULT_MODE) -> np.ndarray:
    """:func:`compressor_seconds`, one loop pass per second as the firmware runs it (reference)."""
    levels = [int(v) for v in levels]
    n = len(levels)
    out = np.zeros(n, dtype=int)
    if n == 0:
        return out
    min_on, min_off = 60 * int(min_on_min), 60 * int(min_off_min)
    pwm = mode == "pwm"
    engaged = comp_on = False
    comp_s = hour_on = pwm_frac = 0

    def update(level, active):
        nonlocal engaged, comp_on, comp_s
        if active and not engaged:
            engaged, comp_on, comp_s = True, False, 0
        elif not active and engaged:
            if pwm or (comp_s >= min_on if comp_on else comp_s >= min_off):
                engaged, comp_on, comp_s = False, False, 0
        if engaged and not pwm:
            target = level * ON_S_PER_LEVEL
            if comp_on:
                if hour_on >= target and comp_s >= min_on:
                    comp_on, comp_s = False, 0
            elif active and target > hour_on and target - hour_on >= min_on and comp_s >= min_off:
                comp_on, comp_s = True, 0

    update(levels[0], True)
    for h in range(n):
        level = levels[h]
        for t in range(SECONDS_PER_HOUR):
            comp_s = min(comp_s + 1, 0xFFFF)
            if engaged:
                if pwm:
                    pwm_frac += level
                    if pwm_frac >= N_LEVELS:
                        pwm_frac -= N_LEVELS
                        hour_on += 1
                elif comp_on:
                    hour_on += 1
            if t == SECONDS_PER_HOUR - 1:
                out[h] = hour_on
                hour_on = 0
                nxt = h + 1 < n
                update(levels[h + 1] if nxt else 0, nxt)
            else:
                update(level, True)
    return out


def delivered_power_kw(levels, p_max_kw: float, min_on_min: int = DEFAULT_MIN_ON_MIN,
                       min_off_min: int = DEFAULT_MIN_OFF_MIN, mode: str = DEFAULT_MODE) -> np.ndarray:
    """Average power (kW) the board delivers in each hour: P_max · on_s / 3600."""
    on_s = compressor_seconds(levels, min_on_min, min_off_min, mode)
    return on_s.astype(float) * float(p_max_kw) / SECONDS_PER_HOUR


def board_delivery(levels, p_max_kw, t_initial_f, t_out_f, epsilon, gamma_f_per_kw, outdoor_coupling=1.0,
                   heat_gain_f=0.0, min_on_min: int = DEFAULT_MIN_ON_MIN, min_off_min: int = DEFAULT_MIN_OFF_MIN,
                   mode: str = DEFAULT_MODE):
    """(energy kWh, temperature °F at the end of each hour) of what the board runs for ``levels``.

        E[k] = P_max · on_s[k] / 3600                                   (kWh in hour k)
        T(k+1) = ε·T(k) + (1−ε)·(β·Tout(k) + γ·E[k]/1 h + g(k)),  T(0) = t_initial_f

    ``heat_gain_f``: g in °F, one value or one per hour."""
    from .thermal import simulate_temperature_f

    energy_kwh = delivered_power_kw(levels, p_max_kw, min_on_min, min_off_min, mode)
    temp_f = simulate_temperature_f(t_initial_f, t_out_f, energy_kwh, epsilon, gamma_f_per_kw,
                                    outdoor_coupling, heat_gain_f)
    return energy_kwh, np.asarray(temp_f, dtype=float)
