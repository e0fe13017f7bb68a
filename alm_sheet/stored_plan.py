"""The plan a workbook's Results sheet holds, read back as a :class:`alm_sheet.plan.Plan`.

``report`` draws this plan (what the workbook says) rather than solving again; it solves only
when there is no current plan, and then says so.
"""

from __future__ import annotations

import numpy as np

from .plan import Plan, hourly_cost
from .settings import HourlyInputs, Settings
from .thermal import discomfort_f_h


def stored_plan_status(store, price_factor: float = 1.0) -> tuple[str | None, str | None]:
    """(None, None) when the Results hold a current optimal plan, else (why not, the cost the
    Results show or None; ``price_factor``: the Inputs price unit in $/MWh per unit)."""
    from .prices.into import results_status
    from .sheetio import read_output_column

    if store.name_ref("power_elastic_kw") is None or store.name_ref("solver_status") is None:
        return "it has no plan yet (never optimized)", None
    status = results_status(store)
    if status == "Optimal":
        return None, None
    shown = None
    try:
        power = [float(v) for v in read_output_column(store, "power_elastic_kw")]
        prices = [float(v) for v in read_output_column(store, "result_price")]
        from .money import money

        shown = money(sum(p * q for p, q in zip(prices, power)) * price_factor / 1000.0)
    except (TypeError, ValueError):
        pass
    return (status or "its Results have no solver status"), shown


def read_stored_plan(store, settings: Settings, hourly: HourlyInputs) -> Plan:
    """The current plan of the Results sheet (check :func:`stored_plan_status` first)."""
    from .sheetio import read_output_column

    def column(name):
        return np.array([np.nan if v is None else float(v) for v in read_output_column(store, name)], dtype=float)

    price = np.asarray(hourly.price_da, dtype=float) * settings.price_factor
    power_el, power_in = column("power_elastic_kw"), column("power_inelastic_kw")
    temp_el, temp_in = column("temp_elastic_f"), column("temp_inelastic_f")
    lo, hi = column("result_comfort_min_f"), column("result_comfort_max_f")
    notes = ["" if v is None else str(v) for v in read_output_column(store, "comfort_note")]
    status = read_output_column(store, "solver_status")[0]
    solver = read_output_column(store, "solver_name")[0] if store.name_ref("solver_name") else ""
    return Plan(
        price_per_mwh=price, power_elastic_kw=power_el, temp_elastic_f=temp_el,
        level_elastic=column("level_elastic").astype(int), power_inelastic_kw=power_in, temp_inelastic_f=temp_in,
        cost_elastic_hour=hourly_cost(price, power_el), cost_inelastic_hour=hourly_cost(price, power_in),
        discomfort_elastic_hour=column("discomfort_elastic_hour"),
        discomfort_inelastic_hour=discomfort_f_h(temp_in, lo, hi),
        comfort_min_f=lo, comfort_max_f=hi, solver_status=str(status), solver=str(solver or ""),
        objective=float("nan"), notes=(notes + [""] * len(power_el))[:len(power_el)],
    )
