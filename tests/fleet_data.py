"""The sample files the fleet tests run on, and the price and weather files cut to a few days
(rows unchanged) so that a test reads kilobytes, not five summers."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PRICES = ROOT / "samples" / "prices" / "ercot_hubs_DA_RT_hourly_2020-2024_JunSep.csv"
WEATHER = ROOT / "samples" / "weather" / "ercot_houston_dallas_temperature_hourly_2020-2024_JunSep_plus_winter_events.csv"
SAMPLE = ROOT / "samples" / "fleet" / "fleet_200.csv"


def cut_data(folder, first_day, last_day):
    """PRICES and WEATHER with only their rows of ``first_day``..``last_day`` (ISO dates,
    inclusive), written into ``folder`` under their own names. Returns (prices, weather)."""
    out = []
    for source in (PRICES, WEATHER):
        lines = source.read_text().splitlines()
        keep = [lines[0]] + [ln for ln in lines[1:] if first_day <= ln[:10] <= last_day]
        (Path(folder) / source.name).write_text("\n".join(keep) + "\n")
        out.append(Path(folder) / source.name)
    return tuple(out)
