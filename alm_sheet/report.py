"""One-page report (PNG or PDF) with the charts of the Results sheet, for people without Excel."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .atomic import atomic_path
from .errors import InputError
from .plan import Plan

FORMATS = ("png", "pdf")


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
    x = np.arange(plan.n_hours)
    labels = [f"{h:%H:%M}" if hasattr(h, "strftime") else f"{h:g}" for h in hours]
    fig, axes = plt.subplots(4, 1, figsize=(8.27, 11.69), gridspec_kw={"height_ratios": [0.55, 1, 1, 1]})
    head, ax_power, ax_temp, ax_price = axes
    head.axis("off")
    summary = (
        f"{title}\n\n"
        f"Elastic cost ${plan.cost_elastic:,.2f}   Inelastic cost ${plan.cost_inelastic:,.2f}   "
        f"Savings {plan.savings_pct:.1f} %\n"
        f"Energy {plan.energy_elastic_kwh:,.1f} kWh vs {plan.energy_inelastic_kwh:,.1f} kWh   "
        f"Discomfort {plan.discomfort_f_h:.2f} °F·h (baseline {plan.discomfort_inelastic_f_h:.2f})   "
        f"Solver {plan.solver}: {plan.solver_status}"
        + (f"\nRoom model: {model}" if model else "")
    )
    head.text(0, 0.5, summary, va="center", fontsize=10, parse_math=False)
    edges = np.arange(plan.n_hours + 1)  # hour k is drawn from k to k+1, the last one too

    def hourly(values):
        return np.append(values, values[-1])

    ax_power.step(edges, hourly(plan.power_elastic_kw), where="post", label="elastic")
    ax_power.step(edges, hourly(plan.power_inelastic_kw), where="post", label="inelastic")
    ax_power.set_ylim(bottom=0)
    ax_power.set_title("AC power: elastic vs inelastic (Fig. 3)")
    ax_power.set_ylabel("kW")
    ax_temp.plot(x + 1, plan.temp_elastic_f, label="elastic")
    ax_temp.plot(x + 1, plan.temp_inelastic_f, label="inelastic")
    ax_temp.fill_between(x + 1, plan.comfort_min_f, plan.comfort_max_f, color="green", alpha=0.12,
                         label="comfort zone")
    ax_temp.set_title("Room temperature (Fig. 4)")
    ax_temp.set_ylabel("°F")
    ax_price.step(edges, hourly(plan.power_elastic_kw), where="post", color="C0", label="elastic power")
    ax_price.set_ylabel("kW")
    ax_price.set_ylim(bottom=0)
    twin = ax_price.twinx()
    twin.step(edges, hourly(plan.price_per_mwh), where="post", color="C3", label="price ($/MWh)")
    twin.set_ylabel("$/MWh")
    ax_price.set_title("Elastic power against price (Fig. 5)")
    step = max(1, plan.n_hours // 12)
    for ax in (ax_power, ax_temp, ax_price):
        ax.set_xticks(x[::step])
        ax.set_xticklabels(labels[::step], rotation=0, fontsize=8)
        ax.grid(alpha=0.3)
        handles, names = ax.get_legend_handles_labels()
        if ax is ax_price:  # the price line lives on the twin axis
            more = twin.get_legend_handles_labels()
            handles, names = handles + more[0], names + more[1]
        ax.legend(handles, names, loc="upper left", fontsize=8)
    fig.tight_layout()
    with atomic_path(target) as tmp:
        fig.savefig(tmp, format=fmt, dpi=110)
    plt.close(fig)
    return target
