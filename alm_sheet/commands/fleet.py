"""Sub-command `fleet`: a fleet of homes (FLEET.csv) on a Dask cluster, with a fleet peak limit."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from ..errors import InputError
from ..solvers import SOLVER_CHOICES


COMFORT_GIVEN_UP_F_H = 0.01  # °F·h the cap may add over the fleet before it is "held by leaving comfort"


def _usd(value):
    """$1,234.56, −$434.52, $0.0034: cents-sized amounts keep 4 decimals."""
    sign = "-" if value < 0 else ""
    return f"{sign}${abs(value):,.4f}" if abs(value) < 1 else f"{sign}${abs(value):,.2f}"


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
                   help="keep the aggregate load at or below CAP kW in every hour (hourly prices coordinate the homes)")
    p.add_argument("--coordination-tol", type=float, default=DEFAULT_TOL,
                   help=f"stop when the coordination cost is within TOL x itself (+ 1e-6 $ a home) of the optimum "
                        f"(default {DEFAULT_TOL:g})")
    p.add_argument("--max-iterations", type=int, default=DEFAULT_MAX_ITER,
                   help=f"price rounds per day at most (default {DEFAULT_MAX_ITER})")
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


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the run is so that it unwinds as a Ctrl-C does (temp files and the
    local cluster cleaned up, no output written)."""


def _kill_workers():
    """Kill this process's worker processes (those multiprocessing spawned; not its resource
    tracker, which cleans up after them, nor any other child): one still being spawned would otherwise die printing a traceback, its
    bootstrap's semaphore gone with this process's clean-up. They hold no result worth keeping."""
    if "distributed" not in sys.modules:
        return
    import contextlib

    import psutil  # a dependency of Dask distributed

    with contextlib.suppress(Exception):
        for child in psutil.Process().children(recursive=True):
            with contextlib.suppress(Exception):
                line = " ".join(child.cmdline())
                if "spawn_main" in line and "resource_tracker" not in line:  # multiprocessing's workers only
                    child.kill()


def _close_half_started_clusters():
    """A LocalCluster interrupted while it starts is left in distributed's registry with status
    'init'; its atexit hook would then print a 25-line AssertionError. Close what can be closed
    and drop the rest from the registry."""
    if "distributed" not in sys.modules:
        return
    import contextlib
    import multiprocessing

    from distributed.deploy.spec import SpecCluster

    for child in multiprocessing.active_children():
        with contextlib.suppress(BaseException):
            child.kill()

    for cluster in list(SpecCluster._instances):
        with contextlib.suppress(BaseException):
            cluster.close(timeout=5)
        SpecCluster._instances.discard(cluster)


def cmd_fleet(args):
    """The fleet (see :func:`_fleet`); Ctrl-C and SIGTERM: one line, exit 130/143, nothing written.

    On the signal the worker processes are killed at once (a worker still being spawned would die
    printing a traceback once this process's clean-up removed its bootstrap semaphore), and
    standard error is silenced until the local cluster is taken down (Dask logs the workers it
    lost); then the one line is printed."""
    import os
    import signal

    quiet = {}

    def interrupted(exc_type):
        def handler(signum, frame):
            for sig in (signal.SIGINT, signal.SIGTERM):  # a second signal must not cut the clean-up short
                signal.signal(sig, signal.SIG_IGN)
            if "fd" not in quiet:
                sys.stderr.flush()
                quiet["fd"] = os.dup(2)
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, 2)
                os.close(devnull)
            _kill_workers()
            raise exc_type()
        return handler

    try:
        old = {sig: signal.signal(sig, interrupted(kind))
               for sig, kind in ((signal.SIGINT, KeyboardInterrupt), (signal.SIGTERM, _Terminated))}
    except ValueError:  # not the main thread (an embedding program): its own handlers stay
        old = {}
    try:
        return _fleet(args)
    except KeyboardInterrupt as exc:
        import gc
        import logging

        # What Dask's event loop says while it loses its half-started workers and tasks (now or
        # when they are freed at exit) is noise after the one line: its loggers and the
        # "Exception ignored" hook are silenced for the rest of this (ending) run.
        for name in ("asyncio", "distributed", "tornado"):
            logging.getLogger(name).setLevel(logging.CRITICAL + 1)
        sys.unraisablehook = lambda unraisable: None
        _kill_workers()
        _close_half_started_clusters()
        term = isinstance(exc, _Terminated)
        del exc
        gc.collect()  # objects the signal cut off half-made (a Dask Future) complain when freed
        _restore_stderr(quiet)
        print(f"alm-sheet: {'terminated (SIGTERM)' if term else 'interrupted (Ctrl-C)'} before the fleet was done; "
              f"no output written", file=sys.stderr)
        return 143 if term else 130
    finally:
        _restore_stderr(quiet)
        for sig, handler in old.items():
            signal.signal(sig, handler)


def _restore_stderr(quiet):
    import os

    if "fd" in quiet:
        os.dup2(quiet["fd"], 2)
        os.close(quiet.pop("fd"))


def _fleet(args):
    from ..atomic import atomic_path
    from ..fleet.engine import make_engine
    from ..fleet.outputs import summary_values, write_hourly_file, write_scorecard_file, write_workbook
    from ..fleet.run import FleetOptions, run_fleet
    from ..fleet.series import check_period

    if args.workers is not None and args.workers < 0:
        raise InputError(f"--workers must be 0 or more, got {args.workers}", where="--workers")
    target, hourly_target, homes_target = _outputs(args)
    options = FleetOptions(strategy=args.strategy, solver=args.solver, fleet_peak_kw=args.fleet_peak_kw,
                           tol=args.coordination_tol, max_iter=args.max_iterations,
                           chunk_size=args.chunk_size).validate()
    check_period(args.start, args.days, args.timezone)  # before the cluster starts or any file is read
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
          f"discomfort {values['fleet_discomfort_f_h']:.2f} °F·h "
          f"(baseline {values['fleet_discomfort_baseline_f_h']:.2f})")
    code = 0
    for note in result.notes:  # hard zones planned soft (as optimize would refuse them, exit 3)
        print(f"alm-sheet: warning: {note}", file=sys.stderr)
    if args.fleet_peak_kw is not None:
        added = t["coordination_discomfort_f_h"]
        print(f"  cap {args.fleet_peak_kw:g} kW: {t['coordination_iterations']} price rounds over "
              f"{len(result.coordination)} day(s) (within {_usd(t['coordination_gap_usd'])} of the optimum); "
              f"coordination costs {_usd(t['coordination_cost_usd'])}: "
              f"energy {_usd(t['coordination_energy_cost_usd'])} "
              f"against the uncoordinated {_usd(t['cost_uncoordinated_usd'])}, discomfort {added:+,.2f} °F·h")
        # Only a converged day's discomfort belongs to the cap: a day stopped at --max-iterations
        # has a half-made combination whose discomfort the optimum may not have at all.
        if added > COMFORT_GIVEN_UP_F_H and t["coordination_converged"]:
            print(f"alm-sheet: warning: the cap {args.fleet_peak_kw:g} kW is held only by leaving the comfort zones: "
                  f"+{added:,.1f} °F·h of discomfort ({t['discomfort_uncoordinated_f_h']:,.1f} -> "
                  f"{t['discomfort_program_f_h']:,.1f} °F·h)", file=sys.stderr)
            code = 3
        for c in result.coordination:
            if c.get("infeasible"):
                print(f"alm-sheet: day {c['day']}: {c['infeasible']}; that day runs the schedules nearest the cap "
                      f"(peak {c['peak_kw']:,.2f} kW), the other days are coordinated as usual", file=sys.stderr)
                code = 4
            elif not c["converged"]:
                print(f"alm-sheet: day {c['day']}: the cap did not converge in {c['iterations']} price rounds "
                      f"(the coordination cost may be up to {_usd(c['gap_usd'])} above the optimum)", file=sys.stderr)
                code = 4
    for row in bad:
        print(f"alm-sheet: home {row['home_id'] or '?'} not run: {row['status'][len('error: '):]}", file=sys.stderr)
    if bad:
        print(f"alm-sheet: {len(bad)} of {t['homes_in_file']} homes did not run (listed in {homes_target})",
              file=sys.stderr)
        code = code or 2
    print(f"wrote {target}, {hourly_target} and {homes_target}")
    return code
