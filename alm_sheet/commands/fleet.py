"""Sub-command `fleet`: a fleet of homes (FLEET.csv) on a Dask cluster, with a fleet peak limit."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from ..errors import InputError
from ..solvers import SOLVER_CHOICES


def register(subparsers):
    from ..fleet.coordinate import DEFAULT_MAX_ITER, DEFAULT_TOL
    from ..fleet.simulate import STRATEGIES

    p = subparsers.add_parser("fleet", help="run a fleet of homes (FLEET.csv) on a Dask cluster; "
                                            "scorecard, aggregate hourly load, optional fleet peak cap")
    p.add_argument("fleet", metavar="FLEET.csv", help="one row per home (see docs/fleet.md)")
    p.add_argument("--prices", action="append", required=True, metavar="FILE.csv", help="tidy price CSV (repeatable)")
    p.add_argument("--weather", required=True, metavar="FILE.csv", help="tidy weather CSV (timestamp,station,temp_F)")
    p.add_argument("--start", required=True, help="first day, YYYY-MM-DD (local)")
    p.add_argument("--days", type=int, required=True, help="number of days")
    p.add_argument("--timezone", help="IANA zone of the days (default: the UTC offset of the price file)")
    p.add_argument("--strategy", choices=STRATEGIES, default="day-ahead",
                   help="day-ahead: each day planned at midnight on DA prices (default); mpc: hourly receding horizon")
    p.add_argument("--solver", choices=SOLVER_CHOICES, default="auto",
                   help="back-end of the day-ahead LPs (auto: HiGHS for LPs, CBC for part-load MILPs; the MPC always uses warm HiGHS)")
    p.add_argument("--fleet-peak-kw", type=float, metavar="CAP",
                   help="keep the aggregate load at or below CAP kW in every hour (ADMM coordination)")
    p.add_argument("--coordination-tol", type=float, default=DEFAULT_TOL,
                   help=f"ADMM stops when both residuals are <= TOL x CAP kW (default {DEFAULT_TOL:g})")
    p.add_argument("--max-iterations", type=int, default=DEFAULT_MAX_ITER,
                   help=f"ADMM iteration limit per day (default {DEFAULT_MAX_ITER})")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="tcp://HOST:8786", help="run on this running Dask scheduler")
    where.add_argument("--workers", type=int, help="local cluster of N worker processes (default: CPU count; "
                                                   "0: in this process)")
    p.add_argument("--chunk-size", type=int, help="homes per task (default: about 100 home-days per task, at least "
                                                  "32 tasks; never depends on the workers)")
    p.add_argument("-o", "--output", required=True, metavar="fleet.xlsx", help="summary workbook")
    p.add_argument("--hourly", metavar="fleet_hourly.parquet",
                   help="aggregate hourly load (Parquet; CSV when it ends in .csv; default: next to -o, .parquet)")
    p.add_argument("--homes-csv", metavar="homes.csv", help="per-home scorecard CSV (default: next to -o, _homes.csv)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_fleet)


def _outputs(args):
    from ..atomic import check_output

    target = Path(args.output)
    hourly = Path(args.hourly) if args.hourly else target.with_name(target.stem + "_hourly.parquet")
    homes = Path(args.homes_csv) if args.homes_csv else target.with_name(target.stem + "_homes.csv")
    inputs = [args.fleet, *args.prices, args.weather]
    check_output(target, inputs=inputs, suffixes=(".xlsx",), what="fleet workbook (-o)")
    check_output(hourly, inputs=inputs + [target], suffixes=(".parquet", ".csv"), what="hourly file (--hourly)")
    check_output(homes, inputs=inputs + [target, hourly], suffixes=(".csv",), what="scorecard CSV (--homes-csv)")
    return target, hourly, homes


def cmd_fleet(args):
    from ..atomic import atomic_path
    from ..fleet.engine import make_engine
    from ..fleet.outputs import summary_values, write_hourly_file, write_scorecard_file, write_workbook
    from ..fleet.run import FleetOptions, run_fleet

    if args.workers is not None and args.workers < 0:
        raise InputError(f"--workers must be 0 or more, got {args.workers}", where="--workers")
    target, hourly_target, homes_target = _outputs(args)
    options = FleetOptions(strategy=args.strategy, solver=args.solver, fleet_peak_kw=args.fleet_peak_kw,
                           tol=args.coordination_tol, max_iter=args.max_iterations,
                           chunk_size=args.chunk_size).validate()
    with tempfile.TemporaryDirectory(prefix="alm-sheet-fleet-") as spool, \
            make_engine(args.scheduler, args.workers) as engine:
        result = run_fleet(args.fleet, args.prices, args.weather, args.start, args.days, options, engine, spool,
                           timezone=args.timezone, progress=not args.no_progress)
        info = {"fleet": args.fleet, "prices": "; ".join(args.prices), "weather": args.weather,
                "start": args.start, "days": args.days, "strategy": args.strategy, "engine": result.engine,
                "chunk_size": result.totals["chunk_size"]}
        # All three outputs or none: the temp files of two are made before the third is written.
        with atomic_path(homes_target) as homes_tmp, atomic_path(hourly_target) as hourly_tmp:
            write_scorecard_file(result, homes_tmp)
            write_hourly_file(result, hourly_tmp, as_csv=hourly_target.suffix.lower() == ".csv")
            write_workbook(result, target, info)
        bad = [row for row in result.rows() if row["status"] != "ok"]
    values = {k: v for k, _, v, _ in summary_values(result)}
    t = result.totals
    print(f"{t['homes']} homes × {args.days} d ({result.engine}): cost baseline ${values['fleet_cost_baseline']:,.2f}, "
          f"program ${values['fleet_cost_program']:,.2f} ({values['fleet_savings_pct']:.1f} % saved); aggregate peak "
          f"{values['fleet_peak_baseline_kw']:,.1f} kW at {values['fleet_peak_baseline_hour']:%m-%d %H:%M} -> "
          f"{values['fleet_peak_program_kw']:,.1f} kW at {values['fleet_peak_program_hour']:%m-%d %H:%M}; "
          f"discomfort {values['fleet_discomfort_f_h']:.2f} °F·h")
    code = 0
    if args.fleet_peak_kw is not None:
        print(f"  cap {args.fleet_peak_kw:g} kW: {t['coordination_iterations']} ADMM iterations over "
              f"{len(result.coordination)} day(s) (tolerance {args.coordination_tol:g} × cap), coordination costs "
              f"${t['coordination_cost_usd']:,.2f} against the uncoordinated ${t['cost_uncoordinated_usd']:,.2f}")
        for c in result.coordination:
            if not c["converged"]:
                print(f"alm-sheet: day {c['day']}: the cap did not converge in {c['iterations']} iterations "
                      f"(residual {max(c['primal_residual_kw'], c['dual_residual_kw']):.3g} kW); is it feasible?",
                      file=sys.stderr)
                code = 4
    for row in bad:
        print(f"alm-sheet: home {row['home_id'] or '?'} not run: {row['status'][len('error: '):]}", file=sys.stderr)
    if bad:
        print(f"alm-sheet: {len(bad)} of {t['homes_in_file']} homes did not run (listed in {homes_target})",
              file=sys.stderr)
        code = code or 2
    print(f"wrote {target}, {hourly_target} and {homes_target}")
    return code
