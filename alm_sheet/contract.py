"""The workbook contract: which defined name holds which input or output, and where the
template puts it. Shared by every spreadsheet path (openpyxl, xlwings, LibreOffice UNO), so
that only cell access differs between them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from .settings import MAX_HOURS

INPUTS_SHEET = "Inputs"
HOURLY_SHEET = "Hourly"
RESULTS_SHEET = "Results"

HOURLY_HEADER_ROW = 3
HOURLY_FIRST_ROW = 4
HOURLY_LAST_ROW = HOURLY_FIRST_ROW + MAX_HOURS - 1

RESULTS_HEADER_ROW = 18
RESULTS_FIRST_ROW = 19


@dataclass(frozen=True)
class Scalar:
    name: str
    label: str
    unit: str
    default: object
    help: str
    kind: str = "number"  # "number", "optional", "text"


# Inputs sheet, column B, from row INPUTS_FIRST_ROW in this order.
INPUTS_FIRST_ROW = 4
SCALARS = (
    Scalar("epsilon", "Factor of inertia ε", "–", 0.8,
           "How much of the room temperature carries over to the next hour (0 < ε < 1). Paper Table I: 0.8."),
    Scalar("gamma_f_per_kw", "Thermal gain γ", "°F/kW", -1.5,
           "Temperature effect of 1 kW of AC power; negative because the AC cools."),
    Scalar("p_min_kw", "Minimum power Pmin", "kW", 0.0, "Lowest power the plan may use."),
    Scalar("p_max_kw", "Maximum power Pmax", "kW", 20.0, "Rated power (paper: 80,000 Btu/h ≈ 20 kW)."),
    Scalar("ramp_kw_per_h", "Ramp limit R", "kW/h", None,
           "Largest change of power from one hour to the next. Empty: no limit.", "optional"),
    Scalar("min_part_load", "Minimum part load", "fraction of Pmax", 0.0,
           "Unloading steps: 0.5 means the unit is off or runs at 50–100 % of Pmax. 0: any power."),
    Scalar("p_initial_kw", "Power before hour 0", "kW", None,
           "The power running now (used by the ramp limit for the first hour). Empty: unknown.", "optional"),
    Scalar("t_initial_f", "Room temperature now T(0)", "°F", 72.0, "Indoor temperature at the start of hour 0."),
    Scalar("t_set_f", "Thermostat set point", "°F", 72.0,
           "Set point of the inelastic baseline (a thermostat holding this temperature)."),
    Scalar("comfort_min_f", "Comfort zone, lowest", "°F", 70.0,
           "Lowest comfortable room temperature (per-hour values in the Hourly sheet override it)."),
    Scalar("comfort_max_f", "Comfort zone, highest", "°F", 75.0,
           "Highest comfortable room temperature (per-hour values in the Hourly sheet override it)."),
    Scalar("discomfort_penalty_per_f_h", "Discomfort penalty", "$/°F·h", 1000.0,
           "Cost of one °F·h outside the zone. High: the zone acts as a hard limit; lower it to trade comfort for money."),
    Scalar("comfort_mode", "Comfort mode", "soft / hard", "soft",
           "soft: violations allowed at the penalty and explained; hard: a day that cannot be kept is an error.", "text"),
    Scalar("price_unit", "Price unit", "$/MWh or ¢/kWh", "$/MWh",
           "Unit of the price columns: $/MWh (what ISOs publish) or ¢/kWh (retail tariffs).", "text"),
    Scalar("timezone", "Time zone of the hours", "IANA name", "America/Chicago",
           "Used to check the hourly steps across daylight-saving changes (e.g. America/New_York). "
           "Empty: every step must be one wall-clock hour.", "text"),
    Scalar("location", "Price location", "text", "",
           "Where the prices are from (e.g. HB_HOUSTON). Information only.", "text"),
    # The generalized model T(k+1) = ε·T(k) + (1−ε)·(β·Tout(k) + γ·P(k) + g(k)); the defaults are
    # the paper's. Last in the sheet, so the cells of the older inputs keep their addresses.
    Scalar("outdoor_coupling", "Outdoor coupling β", "0..1", 1.0,
           "Weight of outdoor air in the model T(k+1) = ε·T(k) + (1−ε)·(β·Tout(k) + γ·P(k) + g). "
           "1: the paper's model; a well-insulated home can be far lower (0.05–0.5)."),
    Scalar("heat_gain_f", "Heat gain g", "°F", 0.0,
           "Balance offset of the model: with the AC off the room relaxes toward β·Tout + g. 0: the paper's "
           "model; with a small β it is tens of °F (sun, people, appliances; e.g. 68 °F with β = 0.06). "
           "Per-hour values in the Hourly sheet override it."),
    # The board's actuation (issue #11): what the Results' board columns, mpc and run account.
    Scalar("board_output", "Board output", "relay / pwm", "relay",
           "relay: a single-stage AC, level n = n·3 min of compressor per hour, runs and pauses at least the "
           "minimum times below; pwm: the 0-10 V input of a variable-speed unit, level n = n/20 of Pmax all hour. "
           "Set the board the same: alm-sheet board actuation.", "text"),
    Scalar("min_on_min", "Compressor minimum on time", "min", 3,
           "Shortest compressor run the board allows (relay output), whole minutes 1..15. A level shorter than it "
           "is not run at all (level 1 = 3 min)."),
    Scalar("min_off_min", "Compressor minimum off time", "min", 5,
           "Shortest compressor pause the board allows (relay output), whole minutes 1..15; also waited after the "
           "board takes the AC over from its thermostat."),
)
# Names an older workbook may lack (then the default applies).
OPTIONAL_SCALARS = ("timezone", "location", "outdoor_coupling", "heat_gain_f", "board_output", "min_on_min",
                    "min_off_min")
MODEL_SCALARS = ("outdoor_coupling", "heat_gain_f")
SCALAR_BY_NAME = {s.name: s for s in SCALARS}
SETTINGS_FIELDS = tuple(s.name for s in SCALARS if s.name not in ("timezone", "location"))


@dataclass(frozen=True)
class Column:
    name: str
    header: str
    letter: str
    required: bool
    kind: str = "number"  # "number" or "hour"


HOURLY_COLUMNS = (
    Column("hour_start", "Hour start (local)", "A", True, "hour"),
    Column("price_da_per_mwh", "Day-ahead price", "B", True),
    Column("price_rt_per_mwh", "Real-time price (optional)", "C", False),
    Column("t_out_f", "Outdoor temperature (°F)", "D", True),
    Column("comfort_min_hourly_f", "Comfort lowest (°F, optional)", "E", False),
    Column("comfort_max_hourly_f", "Comfort highest (°F, optional)", "F", False),
    Column("heat_gain_hourly_f", "Heat gain g (°F, optional)", "G", False),
)
HOURLY_BY_NAME = {c.name: c for c in HOURLY_COLUMNS}


@dataclass(frozen=True)
class Output:
    name: Optional[str]  # defined name (None: a helper column without a name)
    header: str
    letter: str
    number_format: str = "0.00"


# Results table, from RESULTS_FIRST_ROW; one row per hour.
RESULT_COLUMNS = (
    Output("result_hour_start", "Hour start", "A", "yyyy-mm-dd hh:mm"),
    Output("result_price", "Price (planned)", "B", "0.00"),
    Output("power_elastic_kw", "Elastic power (kW)", "C", "0.00"),
    Output("temp_elastic_f", "Elastic temp. (°F)", "D", "0.00"),
    Output("level_elastic", "Level (0–20)", "E", "0"),
    Output("cost_elastic_hour", "Elastic cost ($)", "F", "0.00"),
    Output("power_inelastic_kw", "Inelastic power (kW)", "G", "0.00"),
    Output("temp_inelastic_f", "Inelastic temp. (°F)", "H", "0.00"),
    Output("cost_inelastic_hour", "Inelastic cost ($)", "I", "0.00"),
    Output("result_comfort_min_f", "Comfort lowest (°F)", "J", "0.0"),
    Output("result_comfort_max_f", "Comfort highest (°F)", "K", "0.0"),
    Output("discomfort_elastic_hour", "Discomfort (°F·h)", "L", "0.000"),
    Output("comfort_note", "Why outside the zone", "M", "@"),
    # What the board runs for the levels (min on/off times included; alm_sheet.board.actuation),
    # right of the plan so the plan's columns keep their letters.
    Output("energy_board_hour", "Board delivers (kWh)", "N", "0.00"),
    Output("temp_board_f", "Board temp. (°F)", "O", "0.00"),
    Output("cost_board_hour", "Board cost ($)", "P", "0.00"),
    Output("discomfort_board_hour", "Board discomfort (°F·h)", "Q", "0.000"),
)
RESULT_BY_NAME = {o.name: o for o in RESULT_COLUMNS}

# Summary cells on the Results sheet, column B from row 3. Formulas reference the table.
SUMMARY_FIRST_ROW = 3
SUMMARY = (
    ("cost_elastic", "Elastic cost", "$"),
    ("cost_inelastic", "Inelastic cost", "$"),
    ("savings_pct", "Savings", "%"),
    ("energy_elastic_kwh", "Elastic energy", "kWh"),
    ("energy_inelastic_kwh", "Inelastic energy", "kWh"),
    ("peak_elastic_kw", "Elastic peak", "kW"),
    ("peak_inelastic_kw", "Inelastic peak", "kW"),
    ("discomfort_f_h", "Discomfort, elastic", "°F·h"),
    ("discomfort_inelastic_f_h", "Discomfort, inelastic", "°F·h"),
    ("price_to_dollars", "Price × kWh → $", "factor"),
    ("solver_status", "Solver status", ""),
    ("solver_name", "Solver", ""),
    ("solved_at", "Solved at", "local time"),
    ("n_hours", "Hours", "h"),
    ("inputs_digest", "Inputs digest", "fingerprint"),  # short: a long unit would run under the charts
)
SUMMARY_ROW = {name: SUMMARY_FIRST_ROW + i for i, (name, _, _) in enumerate(SUMMARY)}

# Totals of what the board runs, above its columns (label N, value O, unit P): column B's
# summary fills every row up to the table's header.
BOARD_SUMMARY_LETTERS = ("N", "O", "P")
BOARD_SUMMARY = (
    ("energy_board_kwh", "Board energy", "kWh"),
    ("cost_board", "Board cost", "$"),
    ("discomfort_board_f_h", "Board discomfort", "°F·h"),
    ("board_actuation", "Board actuation", ""),
)
BOARD_SUMMARY_ROW = {name: SUMMARY_FIRST_ROW + i for i, (name, _, _) in enumerate(BOARD_SUMMARY)}

OUTPUT_NAMES = tuple(o.name for o in RESULT_COLUMNS) + tuple(name for name, _, _ in SUMMARY) + \
    tuple(name for name, _, _ in BOARD_SUMMARY)


def absolute(sheet: str, letter: str, first_row: int, last_row: Optional[int] = None) -> str:
    """Reference text for a defined name, e.g. Inputs!$B$4 or Hourly!$B$4:$B$8787."""
    ref = f"{sheet}!${letter}${first_row}"
    return ref if last_row is None or last_row == first_row else f"{ref}:${letter}${last_row}"


def scalar_ref(name: str) -> str:
    row = INPUTS_FIRST_ROW + [s.name for s in SCALARS].index(name)
    return absolute(INPUTS_SHEET, "B", row)


def hourly_ref(name: str) -> str:
    return absolute(HOURLY_SHEET, HOURLY_BY_NAME[name].letter, HOURLY_FIRST_ROW, HOURLY_LAST_ROW)


def result_ref(name: str, n_hours: int) -> str:
    return absolute(RESULTS_SHEET, RESULT_BY_NAME[name].letter, RESULTS_FIRST_ROW, RESULTS_FIRST_ROW + n_hours - 1)


def summary_ref(name: str) -> str:
    if name in BOARD_SUMMARY_ROW:
        return absolute(RESULTS_SHEET, BOARD_SUMMARY_LETTERS[1], BOARD_SUMMARY_ROW[name])
    return absolute(RESULTS_SHEET, "B", SUMMARY_ROW[name])


def summary_formulas(n_hours: int) -> dict:
    """Spreadsheet formulas of the summary cells for a table of ``n_hours`` rows."""
    first, last = RESULTS_FIRST_ROW, RESULTS_FIRST_ROW + n_hours - 1

    def col(name):
        letter = RESULT_BY_NAME[name].letter
        return f"{letter}{first}:{letter}{last}"

    return {
        "cost_elastic": f"=SUM({col('cost_elastic_hour')})",
        "cost_inelastic": f"=SUM({col('cost_inelastic_hour')})",
        "savings_pct": f"=IF(B{SUMMARY_ROW['cost_inelastic']}=0,0,"
                       f"(B{SUMMARY_ROW['cost_inelastic']}-B{SUMMARY_ROW['cost_elastic']})"
                       f"/ABS(B{SUMMARY_ROW['cost_inelastic']})*100)",
        "energy_elastic_kwh": f"=SUM({col('power_elastic_kw')})",
        "energy_inelastic_kwh": f"=SUM({col('power_inelastic_kw')})",
        "peak_elastic_kw": f"=MAX({col('power_elastic_kw')})",
        "peak_inelastic_kw": f"=MAX({col('power_inelastic_kw')})",
        "discomfort_f_h": f"=SUM({col('discomfort_elastic_hour')})",
        "energy_board_kwh": f"=SUM({col('energy_board_hour')})",
        "cost_board": f"=SUM({col('cost_board_hour')})",
        "discomfort_board_f_h": f"=SUM({col('discomfort_board_hour')})",
        # 1 ¢/kWh = $0.01 per kWh; $/MWh ÷ 1000 = $ per kWh.
        "price_to_dollars": '=IF(OR(SUBSTITUTE(LOWER(price_unit)," ","")="¢/kwh",'
                            'SUBSTITUTE(LOWER(price_unit)," ","")="c/kwh",'
                            'SUBSTITUTE(LOWER(price_unit)," ","")="cents/kwh"),1/100,1/1000)',
    }


def hour_cost_formula(row: int, power_letter: str) -> str:
    price = RESULT_BY_NAME["result_price"].letter
    return f"={price}{row}*{power_letter}{row}*$B${SUMMARY_ROW['price_to_dollars']}"
