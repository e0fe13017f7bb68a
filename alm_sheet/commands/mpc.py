"""Sub-commands `mpc` (receding-horizon loop over a workbook) and `backtest` (a season of real data)."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from ..mpc import HORIZON_MODES, RT_GAP_FILLS, MpcOptions
from ..solvers import SOLVER_CHOICES


def _publish_hour(text):
    if str(text).lower() in ("none", "all"):
        return None
    try:
        return int(text)
    except ValueError:
        raise InputError(f"DA publish hour must be 0..23 or 'none', got {text!r}", where="--da-publish-hour") from None


def _loop_options(p):
    p.add_argument("--horizon", type=int, default=24, help="window length in hours (default 24)")
    p.add_argument("--horizon-mode", choices=HORIZON_MODES, default="fixed",
                   help="fixed: always --horizon hours, forecasting past the known prices (default); "
                        "shrink: the window ends with the table")
    p.add_argument("--da-publish-hour", type=_publish_hour, default=14, metavar="H|none",
                   help="hour of day from which the next day's DA prices are known (default 14); "
                        "'none': every DA price of the table is known")
    p.add_argument("--plant-epsilon", type=float, help="true ε of the room (default: the model's)")
    p.add_argument("--plant-gamma", type=float, help="true γ of the room, °F/kW (default: the model's)")
    p.add_argument("--plant-outdoor-coupling", type=float, metavar="BETA",
                   help="true β of the room, 0..1 (default: the model's)")
    p.add_argument("--plant-heat-gain-f", type=float, metavar="G",
                   help="true heat gain g of the room, °F, one constant (default: the model's, per hour if the "
                        "workbook has a heat_gain_hourly_f column)")
    p.add_argument("--solver", choices=SOLVER_CHOICES, default="auto",
                   help="auto (default): warm-started HiGHS for LPs, PuLP/CBC for part-load MILPs; "
                        "cbc / highs: rebuild the model every hour")
    p.add_argument("--max-gap", type=int, default=3, help="longest RT gap (hours) filled by interpolation (default 3)")
    p.add_argument("--hindsight-time-limit", type=float, default=30.0, metavar="S",
                   help="time limit of the part-load (MILP) hindsight optimum over the whole table (default 30 s)")
    p.add_argument("--rt-gap-fill", choices=RT_GAP_FILLS, default="interpolate",
                   help="longer RT gaps: error (interpolate) or the DA price (da)")
    p.add_argument("--forecast", default="persistence", metavar="perfect|persistence|FILE",
                   help="outdoor temperature the controller plans with: persistence (default: the same clock "
                        "hour of the day before), perfect (the observed future), or a CSV of issued forecasts "
                        "(issued,timestamp,temp_f[,station]; docs/model.md)")
    p.add_argument("--measurement-noise-f", type=float, default=0.0, metavar="SIGMA",
                   help="Gaussian noise (°F, one σ) on the controller's view of the room (default 0)")
    p.add_argument("--seed", type=int, default=0, help="seed of the measurement noise (default 0)")
    add_adapt_options(p, "also run the MPC adapting its model online (recursive least squares; strategy "
                         "mpc_adapt, every check in the adaptation sheet)")


def add_adapt_options(p, what: str):
    """--adapt and its two settings, as mpc, backtest and run take them; ``what``: --adapt's help."""
    p.add_argument("--adapt", action="store_true", help=what)
    p.add_argument("--adapt-forgetting", type=float, default=0.99, metavar="LAMBDA",
                   help="forgetting factor of the adaptation (default 0.99: a memory of about 100 h)")
    p.add_argument("--adapt-min-hours", type=int, default=48,
                   help="hours of data before the first model update (default 48)")


def _options(args):
    return MpcOptions(horizon_h=args.horizon, horizon_mode=args.horizon_mode, da_publish_hour=args.da_publish_hour,
                      plant_epsilon=args.plant_epsilon, plant_gamma_f_per_kw=args.plant_gamma,
                      plant_outdoor_coupling=args.plant_outdoor_coupling, plant_heat_gain_f=args.plant_heat_gain_f,
                      solver=args.solver,
                      max_gap_h=args.max_gap, rt_gap_fill=args.rt_gap_fill,
                      hindsight_time_limit_s=args.hindsight_time_limit, forecast=_forecast(args.forecast),
                      measurement_noise_f=args.measurement_noise_f, noise_seed=args.seed, adapt=args.adapt,
                      adapt_forgetting=args.adapt_forgetting, adapt_min_hours=args.adapt_min_hours)


def _forecast(text):
    """perfect | persistence | a file of issued forecasts (checked here: exit 2 before any work)."""
    from ..forecast import FORECAST_KINDS

    if text in FORECAST_KINDS:
        return text
    if not Path(text).is_file():
        raise InputError("expected perfect, persistence or a forecast CSV file (no such file)",
                         where=f"--forecast {text!r}")
    return text


def register(subparsers):
    p = subparsers.add_parser("mpc", help="run the hourly receding-horizon loop over a workbook's DA/RT table")
    p.add_argument("path", help="workbook with day-ahead and real-time prices (.xlsx/.xlsm)")
    p.add_argument("-o", "--output", help="write the result to this file instead of into the input")
    _loop_options(p)
    p.set_defaults(func=cmd_mpc)

    p = subparsers.add_parser("backtest", help="run the MPC over a season of real prices and weather; "
                                                "write a scorecard (workbook and CSV)")
    p.add_argument("--prices", action="append", required=True, metavar="FILE.csv",
                   help="tidy price CSV (repeat for several files; 15-min RT is averaged to hours)")
    p.add_argument("--weather", required=True, metavar="FILE.csv", help="tidy weather CSV (timestamp,station,temp_F)")
    p.add_argument("--location", required=True, help="price location, e.g. HB_HOUSTON")
    p.add_argument("--rt-location", help="take RT prices from this location instead (default: --location)")
    p.add_argument("--station", help="weather station (default: the usual one for the location, e.g. KIAH)")
    p.add_argument("--start", required=True, help="first day, YYYY-MM-DD (local)")
    p.add_argument("--days", type=int, required=True, help="number of days")
    p.add_argument("--timezone", help="IANA zone of the days (default: the UTC offset of the price file)")
    p.add_argument("--settings", metavar="WORKBOOK",
                   help="take ε, γ, β, g, limits and comfort from this workbook's Inputs; its per-hour comfort "
                        "and heat gain cells are applied by hour of day (a 24-row profile)")
    p.add_argument("-o", "--output", help="scorecard workbook (default: backtest_<location>_<start>_<days>d.xlsx)")
    p.add_argument("--csv", help="scorecard CSV (default: next to the workbook, .csv)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _loop_options(p)
    p.set_defaults(func=cmd_backtest)


def cmd_mpc(args):
    from ..atomic import check_output
    from ..mpc_sheet import mpc_workbook

    if args.output:
        from ..atomic import refuse_in_place_copy

        refuse_in_place_copy(args.path, args.output, "-o")
        # The copy keeps the input's kind: an .xlsm's macros in a file named .xlsx will not open.
        kind = Path(args.path).suffix.lower()
        check_output(args.output, suffixes=(kind,) if kind in (".xlsx", ".xlsm") else (".xlsx", ".xlsm"),
                     what="output workbook")
    result = mpc_workbook(args.path, args.output, _options(args))
    from ..money import money

    print(f"{args.path}: MPC over {result.n_hours} h: projected at DA {money(result.cost_projected_da)}, "
          f"realized at RT {money(result.cost_realized_rt)}, hindsight {money(result.cost_perfect_rt)}, "
          f"inelastic {money(result.cost_inelastic_rt)}, discomfort {result.discomfort_mpc_f_h:.3f} °F·h "
          f"-> {args.output or args.path}")
    _print_compare(result)
    for note in result.notes:
        print(f"  note: {note}")
    return 0


def cmd_backtest(args):
    from ..atomic import atomic_path
    from ..backtest import (read_comfort_profile, read_heat_gain_profile, run_backtest, write_scorecard_csv,
                            write_scorecard_workbook)
    from ..settings import Settings

    target, csv_target = _backtest_outputs(args)
    settings, profile, gain_profile = Settings(), None, None
    if args.settings:
        from ..sheetio import read_settings
        from ..workbook import _store

        store = _store(args.settings)
        settings, _timezone, _location, per_hour = read_settings(store)
        profile = read_comfort_profile(store, settings, per_hour)
        gain_profile = read_heat_gain_profile(store, settings)
    options = _options(args)
    options.validate(settings)
    season, result, rows = run_backtest(args.prices, args.weather, args.location, args.start, args.days, settings,
                                        options, args.station, args.timezone, progress=not args.no_progress,
                                        rt_location=args.rt_location, comfort_profile=profile,
                                        heat_gain_profile=gain_profile)
    info = {
        "title": f"{args.location} from {args.start}, {args.days} days",
        "location": args.location,
        "rt_location": args.rt_location or args.location,
        "station": season.station,
        "files": "; ".join(list(season.sources) + ([f"forecast {args.forecast}"] if args.forecast not in
                                                   (None, "perfect", "persistence") else [])),
        "rt_hours_missing": season.rt_missing,
        "weather_hours_filled": season.weather_filled,
        "settings_from": args.settings or "defaults",
        "comfort_profile": f"by hour of day from {profile.source}" if profile else "constant",
        "heat_gain_profile": f"by hour of day from {gain_profile.source}" if gain_profile else "constant",
        "_t_out": season.hourly.t_out_f,
    }
    # Both files or neither: the CSV's temp file is made (its folder proved writable) before the
    # workbook is written, and renamed only after it.
    with atomic_path(csv_target) as csv_tmp:
        write_scorecard_csv(rows, csv_tmp)
        write_scorecard_workbook(result, rows, target, info)
    total = rows[-1]
    # Every strategy with its discomfort: a cheaper one may simply have let the room out of the zone.
    def both(name):
        return f"${total[f'{name}_cost_usd']:,.2f} / {total[f'{name}_discomfort_f_h']:.2f} °F·h"

    print(f"{args.location} {args.start} +{args.days} d ({result.n_hours} h): cost at RT / discomfort — inelastic "
          f"{both('inelastic')}, day-ahead plan {both('da_plan')}, MPC {both('mpc')} "
          f"({total['mpc_savings_pct']:.1f} % saved), hindsight {both('hindsight')}")
    _print_compare(result, total)
    if profile:
        print(f"  comfort by hour of day from {profile.source}")
    if season.rt_missing:
        print(f"  note: {season.rt_missing} RT hour(s) missing in the data were filled")
    for note in result.notes:
        if "real-time hour(s) were missing" not in note:  # said just above
            print(f"  note: {note}")
    where = "" if args.output else f" (in {Path.cwd()})"  # the default names land in the current folder
    print(f"wrote {target} and {csv_target}{where}")
    return 0


def _print_compare(result, total=None):
    """One line for the MPC on the workbook's model against adapting / knowing the true plant."""
    if not result.compare:
        return
    parts = []
    for name in ("mpc", *result.compare):
        power, _ = result.strategy_series()[name]
        cost = total[f"{name}_cost_usd"] if total else float((result.price_rt * power).sum() / 1000.0)
        parts.append(f"{name} ${cost:,.2f} / {result.discomfort_of(name):.2f} °F·h")
    print(f"  forecast {result.forecast_name}; cost / discomfort: " + ", ".join(parts))


def _backtest_outputs(args):
    """(workbook, CSV) paths of the scorecard, refused before any work when one is a folder, has
    the wrong ending, is one of the input files, or both are the same file."""
    from ..atomic import check_output

    safe_loc = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in args.location).strip("_")
    target = Path(args.output or f"backtest_{safe_loc}_{args.start}_{args.days}d.xlsx")
    csv_target = Path(args.csv) if args.csv else target.with_suffix(".csv")
    inputs = [*args.prices, args.weather] + ([args.settings] if args.settings else [])
    check_output(target, inputs=inputs, suffixes=(".xlsx",), what="scorecard workbook (-o)")
    check_output(csv_target, inputs=[*inputs, target], suffixes=(".csv",), what="scorecard CSV (--csv)")
    return target, csv_target
