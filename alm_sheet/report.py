"""One-page report (PNG or PDF) with the charts of the Results sheet, for people without Excel.

Hourly for up to 16 days (power and price as steps over each hour, temperatures at the end of
each hour, as the workbook's charts draw them), with dates on the axis when the plan spans days.
Longer plans (a season, a year) are drawn day by day: daily energy, the daily range of the room
temperature against the comfort zone, and the daily mean price, so 8760 hours stay readable.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np

from .atomic import atomic_path
from .errors import InputError
from .money import money, savings_text
from .plan import Plan

FORMATS = ("png", "pdf")
HOURLY_VIEW_MAX_H = 24 * 16  # longer plans are drawn by day


def summary_text(plan: Plan, title: str, model: str = "") -> str:
    """The report's heading: costs as −$2.62, savings as % only against a baseline that costs something;
    ``model``: the room model in one line (Settings.model_text), shown when given."""
    return (
        f"{title}\n\n"
        f"Elastic cost {money(plan.cost_elastic)}   Inelastic cost {money(plan.cost_inelastic)}   "
        f"Savings {savings_text(plan.cost_inelastic, plan.cost_elastic)}\n"
        f"Energy {plan.energy_elastic_kwh:,.1f} kWh vs {plan.energy_inelastic_kwh:,.1f} kWh   "
        f"Discomfort {plan.discomfort_f_h:.2f} °F·h (baseline {plan.discomfort_inelastic_f_h:.2f})   "
        f"Solver {plan.solver}: {plan.solver_status}"
        + (f"\nRoom model: {model}" if model else "")
    )


def daily_view(plan: Plan, hours):
    """(days, {series: one value per day}) of a plan whose hour starts are date-times (hour
    numbers: blocks of 24, day h // 24). Energy in kWh, temperatures min/max °F, mean price $/MWh."""
    if hours and isinstance(hours[0], dt.datetime):
        keys = [h.date() for h in hours]
    else:
        keys = [int(float(h)) // 24 for h in hours]
    days = sorted(set(keys))
    index = {d: i for i, d in enumerate(days)}
    day = np.array([index[d] for d in keys])

    def per_day(values, how):
        values = np.asarray(values, dtype=float)
        out = np.full(len(days), np.nan)
        for i in range(len(days)):
            out[i] = how(values[day == i])
        return out

    series = {
        "energy_elastic_kwh": per_day(plan.power_elastic_kw, np.sum),
        "energy_inelastic_kwh": per_day(plan.power_inelastic_kw, np.sum),
        "temp_elastic_min_f": per_day(plan.temp_elastic_f, np.min),
        "temp_elastic_max_f": per_day(plan.temp_elastic_f, np.max),
        "temp_inelastic_max_f": per_day(plan.temp_inelastic_f, np.max),
        "comfort_min_f": per_day(plan.comfort_min_f, np.min),
        "comfort_max_f": per_day(plan.comfort_max_f, np.max),
        "price_mean_per_mwh": per_day(plan.price_per_mwh, np.mean),
        "cost_elastic_usd": per_day(plan.cost_elastic_hour, np.sum),
    }
    return days, series


def _hour_labels(hours, positions):
    """Tick labels: hh:mm within one day, the date (and hour when not midnight) across days."""
    dated = [h for h in hours if hasattr(h, "strftime")]
    multi_day = len(dated) == len(hours) and dated and dated[-1].date() != dated[0].date()
    out = []
    for k in positions:
        h = hours[k] if k < len(hours) else None
        if h is None and dated:
            h = dated[-1] + dt.timedelta(hours=1)
        if hasattr(h, "strftime"):
            out.append((f"{h:%m-%d}" if h.hour == 0 else f"{h:%m-%d %H:%M}") if multi_day else f"{h:%H:%M}")
        else:
            out.append("" if h is None else f"{h:g}")
    return out


def render_report(plan: Plan, hours, title: str, target, fmt: str | None = None, model: str = ""):
    """Draw Figs. 3-5 and the cost summary for ``plan`` into ``target`` (PNG or PDF);
    ``model`` is the room model in one line (Settings.model_text)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    target = Path(target)
    fmt = (fmt or target.suffix.lstrip(".") or "png").lower()
    if fmt not in FORMATS:
        raise InputError(f"report format {fmt!r} is not one of {', '.join(FORMATS)}", where=str(target))
    fig, axes = plt.subplots(4, 1, figsize=(8.27, 11.69), gridspec_kw={"height_ratios": [0.55, 1, 1, 1]})
    head, ax_power, ax_temp, ax_price = axes
    head.axis("off")
    head.text(0, 0.5, summary_text(plan, title, model), va="center", fontsize=10, parse_math=False)
    if plan.n_hours > HOURLY_VIEW_MAX_H:
        twin = _draw_daily(plan, hours, ax_power, ax_temp, ax_price)
    else:
        twin = _draw_hourly(plan, hours, ax_power, ax_temp, ax_price)
    for ax in (ax_power, ax_temp, ax_price):
        ax.grid(alpha=0.3)
        handles, names = ax.get_legend_handles_labels()
        if ax is ax_price:  # the price line lives on the twin axis
            more = twin.get_legend_handles_labels()
            handles, names = handles + more[0], names + more[1]
        ax.legend(handles, names, loc="upper left", fontsize=8)
    fig.tight_layout()
    # Drawn in memory, written in one go: matplotlib's PDF writer fails twice over on a full disk.
    import io

    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt, dpi=110)
    plt.close(fig)
    with atomic_path(target) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(buffer.getbuffer())
    return target


def _draw_hourly(plan, hours, ax_power, ax_temp, ax_price):
    n = plan.n_hours
    edges = np.arange(n + 1)  # hour k is drawn from k to k+1, the last one too

    def hourly(values):
        return np.append(values, values[-1])

    ax_power.step(edges, hourly(plan.power_elastic_kw), where="post", label="elastic")
    ax_power.step(edges, hourly(plan.power_inelastic_kw), where="post", label="inelastic")
    ax_power.set_ylim(bottom=0)
    ax_power.set_title("AC power: elastic vs inelastic (Fig. 3)")
    ax_power.set_ylabel("kW")
    ends = np.arange(n) + 1  # T(k+1): the temperature at the end of hour k, where the workbook draws it
    ax_temp.plot(ends, plan.temp_elastic_f, label="elastic")
    ax_temp.plot(ends, plan.temp_inelastic_f, label="inelastic")
    ax_temp.fill_between(ends, plan.comfort_min_f, plan.comfort_max_f, color="green", alpha=0.12,
                         label="comfort zone")
    ax_temp.set_title("Room temperature at the end of each hour (Fig. 4)")
    ax_temp.set_ylabel("°F")
    ax_price.step(edges, hourly(plan.power_elastic_kw), where="post", color="C0", label="elastic power")
    ax_price.set_ylabel("kW")
    ax_price.set_ylim(bottom=0)
    twin = ax_price.twinx()
    twin.step(edges, hourly(plan.price_per_mwh), where="post", color="C3", label="price ($/MWh)")
    twin.set_ylabel("price ($/MWh)")
    ax_price.set_title("Elastic power against price (Fig. 5)")
    multi_day = hasattr(hours[0], "strftime") and hours[-1] - hours[0] >= dt.timedelta(hours=36)
    if multi_day:  # a label a day, at midnight
        ticks = [k for k in range(n + 1) if k == n or hours[k].hour == 0] or [0]
    else:
        step = max(1, n // 12)
        ticks = list(range(0, n + 1, step))
    labels = _hour_labels(hours, ticks)
    for ax in (ax_power, ax_temp, ax_price):
        ax.set_xticks(ticks)
        ax.set_xticklabels(labels, rotation=0, fontsize=8)
        ax.set_xlim(0, n)
    return twin


def _draw_daily(plan, hours, ax_power, ax_temp, ax_price):
    days, s = daily_view(plan, hours)
    x = np.arange(len(days))
    ax_power.plot(x, s["energy_elastic_kwh"], label="elastic")
    ax_power.plot(x, s["energy_inelastic_kwh"], label="inelastic")
    ax_power.set_ylim(bottom=0)
    ax_power.set_title("AC energy per day: elastic vs inelastic (Fig. 3, daily)")
    ax_power.set_ylabel("kWh/day")
    ax_temp.fill_between(x, s["temp_elastic_min_f"], s["temp_elastic_max_f"], alpha=0.5, label="elastic, daily range")
    ax_temp.plot(x, s["temp_inelastic_max_f"], color="C1", lw=0.8, label="inelastic, daily max")
    ax_temp.plot(x, s["comfort_min_f"], color="green", lw=0.8, ls="--", label="comfort zone")
    ax_temp.plot(x, s["comfort_max_f"], color="green", lw=0.8, ls="--")
    ax_temp.set_title("Room temperature per day (Fig. 4, daily)")
    ax_temp.set_ylabel("°F")
    ax_price.plot(x, s["energy_elastic_kwh"], color="C0", label="elastic energy (kWh/day)")
    ax_price.set_ylabel("kWh/day")
    ax_price.set_ylim(bottom=0)
    twin = ax_price.twinx()
    twin.plot(x, s["price_mean_per_mwh"], color="C3", lw=0.8, label="mean price ($/MWh)")
    twin.set_ylabel("mean price ($/MWh)")
    ax_price.set_title("Elastic energy against the day's mean price (Fig. 5, daily)")
    if isinstance(days[0], dt.date):
        ticks = [i for i, d in enumerate(days) if d.day == 1] if len(days) > 60 else list(x[::7])
        labels = [f"{days[i]:%Y-%m-%d}" if len(days) <= 60 else
                  (f"{days[i]:%b %Y}" if j == 0 or days[i].month == 1 else f"{days[i]:%b}") for j, i in enumerate(ticks)]
    else:
        ticks = list(x[:: max(1, len(days) // 12)])
        labels = [f"day {days[i]}" for i in ticks]
    for ax in (ax_power, ax_temp, ax_price):
        ax.set_xticks(ticks)
        ax.set_xticklabels(labels, rotation=0, fontsize=8)
        ax.set_xlim(-0.5, len(days) - 0.5)
    return twin
