"""Money and savings as people read them: −$2.62 (not $-2.62), and savings in % only against a
baseline that costs something (against a zero or negative baseline a percentage says nothing)."""

from __future__ import annotations

import math

MINUS = "\u2212"  # the minus sign, as typeset money uses it


def money(value_usd: float, digits: int = 2) -> str:
    """'$1,234.50', '−$2.62'; a rounded −0.00 is '$0.00'."""
    text = f"${abs(value_usd):,.{digits}f}"
    return f"{MINUS}{text}" if value_usd < 0 and text.strip("$0.,") else text


def savings_text(cost_inelastic_usd: float, cost_elastic_usd: float) -> str:
    """Savings of the elastic plan: '16.6 %' when the baseline costs something, else the amount
    with the reason there is no percentage ('saves $3.10; no % against a baseline of −$1.20')."""
    saved = cost_inelastic_usd - cost_elastic_usd
    if cost_inelastic_usd > 0 and math.isfinite(cost_inelastic_usd):
        return f"{saved / cost_inelastic_usd * 100.0:.1f} %"
    verb = "saves" if saved >= 0 else "costs"
    return f"{verb} {money(abs(saved))}; no % against a baseline of {money(cost_inelastic_usd)}"
