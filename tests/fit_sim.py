"""A simulated home for the fit tests and bench: the generalized room model run every five
minutes (its exact continuous-time equivalent), an on/off thermostat with a set-point schedule,
sensor noise and 0.1 °F rounding, written as a tidy logger CSV or in the ecobee export layout."""

from __future__ import annotations

import datetime as dt
from zoneinfo import ZoneInfo

import numpy as np

TRUE = dict(epsilon=0.8, outdoor_coupling=0.25, gamma_f_per_kw=-4.0, heat_gain_f=55.0)
RATED_KW = 3.5
ZONE = ZoneInfo("America/Chicago")
START_LOCAL = dt.datetime(2023, 7, 1, 0, 0)


def simulate(days=28, seed=3, step_min=5, sensor_noise_f=0.02, process_noise_f=0.02, band_f=1.0, params=TRUE,
             hold=False):
    """(times as aware local datetimes, measured room °F, outdoor °F, power kW per row, runtime s).

    The thermostat cools to 74 °F at night, 78 °F by day, 75 °F in the evening, switching the
    compressor on above set + band and off below set − band (on the *measured* temperature).
    ``hold``: instead, an ideal continuous thermostat holds 74 °F exactly (a constant room).
    """
    rng = np.random.default_rng(seed)
    n = int(days * 24 * 60 / step_min)
    start = START_LOCAL.replace(tzinfo=ZONE)
    times = [start + dt.timedelta(minutes=step_min * j) for j in range(n)]
    hod = np.array([t.hour + t.minute / 60 for t in times])
    day = np.arange(n) * step_min // (24 * 60)
    level = 82 + rng.normal(0, 4, days + 1)[day]
    t_out = np.round(level + 10 * np.sin(2 * np.pi * (hod - 9) / 24) + rng.normal(0, 0.3, n), 1)
    set_f = np.where((hod >= 7) & (hod < 17), 78.0, np.where((hod >= 17) & (hod < 22), 75.0, 74.0))
    eps, beta, gamma, g = (params[k] for k in ("epsilon", "outdoor_coupling", "gamma_f_per_kw", "heat_gain_f"))
    e_step = eps ** (step_min / 60)
    temp = np.empty(n)
    measured = np.empty(n)
    power = np.empty(n)
    t, on = 76.0, False
    for j in range(n):
        temp[j] = t
        measured[j] = round(t + rng.normal(0, sensor_noise_f), 1)
        drive = beta * t_out[j] + g
        if hold:
            # the power that lands exactly on 74 °F at the end of the step, within 0..rated
            p = ((74.0 - e_step * t) / (1 - e_step) - drive) / gamma
            p = min(max(p, 0.0), RATED_KW)
        else:
            if measured[j] > set_f[j] + band_f:
                on = True
            elif measured[j] < set_f[j] - band_f:
                on = False
            p = RATED_KW if on else 0.0
        power[j] = p
        t = e_step * t + (1 - e_step) * (drive + gamma * p) + rng.normal(0, process_noise_f)
    runtime = np.round(power / RATED_KW * step_min * 60)
    return times, measured, t_out, power, runtime


def write_tidy(path, times, measured, t_out, power, runtime=None, power_column="ac_power_kw"):
    lines = [f"timestamp,t_in_f,t_out_f,{power_column}"]
    values = power if power_column == "ac_power_kw" else runtime
    for t, m, o, v in zip(times, measured, t_out, values):
        lines.append(f"{t.isoformat()},{m:.1f},{o:.1f},{v:g}")
    path.write_text("\n".join(lines) + "\n")
    return path


ECOBEE_HEADER = ("Date,Time,System Setting,System Mode,Calendar Event,Program Mode,Cool Set Temp (F),"
                 "Heat Set Temp (F),Current Temp (F),Current Humidity (%RH),Outdoor Temp (F),Wind Speed (km/h),"
                 "Cool Stage 1 (sec),Heat Stage 1 (sec),Fan (sec),DM Offset,Thermostat Temperature (F),"
                 "Thermostat Humidity (%RH),Thermostat Motion,Bedroom (F),Bedroom2")


def write_ecobee(path, times, measured, t_out, runtime, empty_rows=()):
    """The ecobee portal layout: metadata lines, bare commas, header, M/D/YYYY and H:MM:SS local
    time, rows with only the outdoor values where ``empty_rows``, trailing bare-comma rows."""
    width = ECOBEE_HEADER.count(",")
    first, last = times[0], times[-1]
    lines = [f"#,Thermostat,identifier,3.15696E+11{',' * (width - 3)}",
             f"#,Thermostat,name,Test home{',' * (width - 3)}",
             f"#,Start,date,{first.month}/{first.day}/{first.year}{',' * (width - 3)}",
             f"#,End,date,{last.month}/{last.day}/{last.year}{',' * (width - 3)}",
             "," * width, ECOBEE_HEADER]
    empty = set(empty_rows)
    for j, (t, m, o, r) in enumerate(zip(times, measured, t_out, runtime)):
        date = f"{t.month}/{t.day}/{t.year}"
        clock = f"{t.hour}:{t.minute:02d}:00"
        if j in empty:
            lines.append(f"{date},{clock},,,,,,,,,{o:g},5,,,,,,,,,")
            continue
        mode = "compressorCoolStage1On" if r > 0 else "compressorCoolOff"
        lines.append(f"{date},{clock},cool,{mode},,Home,76,64,{m:g},50,{o:g},5,{r:g},0,{r:g},,{m - 1:g},50,0,"
                     f"{m:g},0")
    lines += ["," * width] * 5
    path.write_text("\n".join(lines) + "\n")
    return path
