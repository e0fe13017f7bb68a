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
mirror against the host build second by second.
"""

import numpy as np

SECONDS_PER_HOUR = 3600
ON_S_PER_LEVEL = 180
N_LEVELS = 20


def compressor_seconds(levels, min_on_min: int = 3, min_off_min: int = 5, mode: str = "relay") -> np.ndarray:
    """Compressor seconds (relay mode) or full-power seconds (PWM mode) the board delivers in
    each hour of ``levels`` (whole numbers 0..20), the board taking over at the first hour's start."""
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


def delivered_power_kw(levels, p_max_kw: float, min_on_min: int = 3, min_off_min: int = 5,
                       mode: str = "relay") -> np.ndarray:
    """Average power (kW) the board delivers in each hour: P_max · on_s / 3600."""
    on_s = compressor_seconds(levels, min_on_min, min_off_min, mode)
    return on_s.astype(float) * float(p_max_kw) / SECONDS_PER_HOUR
