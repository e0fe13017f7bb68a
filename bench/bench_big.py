"""Big files: a 122-day backtest, an 8760-h optimize and a 2928-h mpc, each beside a bare openpyxl
load+save of its own output, in the same run.

    python bench/bench_big.py                       # 3 rounds of every part (a few minutes)
    python bench/bench_big.py --quick               # 1 round of backtest, optimize, mpc (about a minute)
    python bench/bench_big.py --against /old/tree   # also time another checkout, side by side

Targets (issue #14): the README's 122-day backtest end to end <= 5 s; an 8760-h optimize <= 2x a
bare ``openpyxl.load_workbook(out).save(...)`` of its output (both as a fresh ``python``: the
command line a user runs against the least any openpyxl tool can do). ``mpc`` on 2928 h is
reported the same way (no target). "optimize 8760 h (fresh)" plans a table never optimized,
"(its output)" re-plans a workbook that already holds a plan. The rounds interleave the compared
things, and the table prints min and median. The machine is shared, so next to wall
seconds each line gives CPU seconds (user + sys, CBC's subprocess included), which load on the
other cores hardly changes; compare ratios, not seconds.

The inputs are built from the sample CSVs: the 2023 summer of HB_HOUSTON (DA + RT, 2928 h) and a
year of 8760 h (that summer's prices and temperatures repeated from 2023-01-01, UTC hours).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PRICES = ROOT / "samples" / "prices" / "ercot_hubs_DA_RT_hourly_2020-2024_JunSep.csv"
WEATHER = ROOT / "samples" / "weather" / "ercot_houston_dallas_temperature_hourly_2020-2024_JunSep_plus_winter_events.csv"
BACKTEST_ARGS = ["backtest", "--prices", str(PRICES), "--weather", str(WEATHER), "--location", "HB_HOUSTON",
                 "--start", "2023-06-01", "--days", "122"]
TARGET_BACKTEST_S = 5.0
TARGET_OPTIMIZE_RATIO = 2.0

BARE = "import openpyxl, sys; openpyxl.load_workbook(sys.argv[1]).save(sys.argv[2])"


def _env(tree: Path):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def _run_timed(cmd, env, cwd):
    """Wall and CPU seconds (user + sys of the process and its children) of one command."""
    before = os.times()
    w0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - w0
    after = os.times()
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd[:4])} ... failed ({proc.returncode}): {proc.stderr.strip()[-400:]}")
    cpu = (after.children_user - before.children_user) + (after.children_system - before.children_system)
    return wall, cpu, proc.stdout


def build_inputs(work: Path, tree: Path):
    """season2928.xlsx (DA + RT) and year8760.xlsx (DA), made by the tree under test."""
    code = r"""
import datetime as dt, sys
import numpy as np
from alm_sheet.backtest import load_season
from alm_sheet.settings import Settings
from alm_sheet.workbook import build_template
prices, weather, work = sys.argv[1:4]
s = load_season(prices, weather, "HB_HOUSTON", dt.date(2023, 6, 1), 122, Settings().with_values(price_unit="$/MWh"))
h = s.hourly
rt = np.where(np.isnan(h.price_rt), h.price_da, h.price_rt)
build_template(list(h.hour_start), [float(v) for v in h.price_da], [float(v) for v in h.t_out_f],
               {"price_unit": "$/MWh", "timezone": "America/Chicago", "location": "HB_HOUSTON"},
               rt_prices=[float(v) for v in rt]).save(work + "/season2928.xlsx")
n = 8760
hours = [dt.datetime(2023, 1, 1) + dt.timedelta(hours=k) for k in range(n)]
reps = -(-n // len(h.price_da))
build_template(hours, [float(v) for v in np.tile(h.price_da, reps)[:n]], [float(v) for v in np.tile(h.t_out_f, reps)[:n]],
               {"price_unit": "$/MWh", "timezone": "UTC"}).save(work + "/year8760.xlsx")
"""
    subprocess.run([sys.executable, "-c", code, str(PRICES), str(WEATHER), str(work)], env=_env(tree), check=True)


PARTS = {
    "backtest": "backtest 122 d",
    "optimize": "optimize 8760 h (fresh)",
    "reoptimize": "optimize 8760 h (its output)",
    "mpc": "mpc 2928 h",
}


def command(part, work: Path, out_dir: Path):
    """(alm-sheet arguments, the workbook it writes) of one part."""
    if part == "backtest":
        out = out_dir / "bt.xlsx"
        return [*BACKTEST_ARGS, "-o", str(out)], out
    if part == "optimize":
        out = out_dir / "year_opt.xlsx"
        return ["optimize", str(work / "year8760.xlsx"), "-o", str(out)], out
    if part == "reoptimize":  # a workbook optimized before (the usual re-run), written to a copy
        src = work / "year8760_optimized.xlsx"
        out = out_dir / "year_reopt.xlsx"
        return ["optimize", str(src), "-o", str(out)], out
    out = out_dir / "season_mpc.xlsx"
    return ["mpc", str(work / "season2928.xlsx"), "-o", str(out)], out


def stats(values):
    return f"{min(values):6.2f} {statistics.median(values):6.2f}"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="one round instead of --repeat, without the re-run of an optimized workbook")
    parser.add_argument("--repeat", type=int, default=3, help="rounds (default 3)")
    parser.add_argument("--against", type=Path, help="another checkout (its folder holding alm_sheet/) to time too")
    parser.add_argument("--only", choices=tuple(PARTS), action="append",
                        help="run only these parts (repeatable)")
    args = parser.parse_args(argv)
    rounds = 1 if args.quick else args.repeat
    parts = args.only or ([p for p in PARTS if p != "reoptimize"] if args.quick else list(PARTS))
    trees = [("this", ROOT)] + ([("against", args.against.resolve())] if args.against else [])
    work = Path(tempfile.mkdtemp(prefix="bench-big-"))
    results = {(label, part): [] for label, _ in trees for part in parts}
    try:
        build_inputs(work, ROOT)
        if "reoptimize" in parts:
            subprocess.run([sys.executable, "-m", "alm_sheet.cli", "optimize", str(work / "year8760.xlsx"), "-o",
                            str(work / "year8760_optimized.xlsx")], env=_env(ROOT), check=True, capture_output=True)
        for r in range(rounds):
            for part in parts:
                for label, tree in (trees if r % 2 == 0 else trees[::-1]):
                    out_dir = work / label
                    out_dir.mkdir(exist_ok=True)
                    cmd, out = command(part, work, out_dir)
                    wall, cpu, _ = _run_timed([sys.executable, "-m", "alm_sheet.cli", *cmd], _env(tree), out_dir)
                    bare = _run_timed([sys.executable, "-c", BARE, str(out), str(out_dir / "bare.xlsx")],
                                      _env(tree), out_dir)
                    row = {"wall": wall, "cpu": cpu, "bare_wall": bare[0], "bare_cpu": bare[1]}
                    results[(label, part)].append(row)
                    print(f"  round {r + 1} {label:7s} {part:8s} {row['wall']:6.2f} s wall {row['cpu']:6.2f} s cpu"
                          f" | bare load+save {row['bare_wall']:5.2f} s wall {row['bare_cpu']:5.2f} s cpu",
                          file=sys.stderr)
        print(f"\n{rounds} round(s); seconds as min / median; ratio = command / bare load+save of its output")
        print(f"{'tree':8s} {'what':29s} {'wall s':>13s} {'cpu s':>13s} {'bare wall':>13s} {'ratio wall':>13s} "
              f"{'ratio cpu':>13s}")
        names = PARTS
        for part in parts:
            for label, _ in trees:
                rows = results[(label, part)]
                wall = [x["wall"] for x in rows]
                cpu = [x["cpu"] for x in rows]
                ratio_wall = [x["wall"] / x["bare_wall"] for x in rows]
                ratio_cpu = [x["cpu"] / x["bare_cpu"] for x in rows]
                print(f"{label:8s} {names[part]:29s} {stats(wall)} {stats(cpu)} {stats([x['bare_wall'] for x in rows])}"
                      f" {stats(ratio_wall)} {stats(ratio_cpu)}")
        if args.against:
            print("\nspeed-up this vs against (median wall, median cpu):")
            for part in parts:
                a, b = results[("against", part)], results[("this", part)]
                print(f"  {names[part]:29s} {statistics.median(x['wall'] for x in a) / statistics.median(x['wall'] for x in b):5.2f}x"
                      f" {statistics.median(x['cpu'] for x in a) / statistics.median(x['cpu'] for x in b):5.2f}x")
        print("\ntargets (this tree):")
        if "backtest" in parts:
            rows = results[("this", "backtest")]
            print(f"  backtest 122 d <= {TARGET_BACKTEST_S:g} s: median wall {statistics.median(x['wall'] for x in rows):.2f} s,"
                  f" median cpu {statistics.median(x['cpu'] for x in rows):.2f} s")
        for part in ("optimize", "reoptimize"):
            if part in parts:
                rows = results[("this", part)]
                print(f"  {PARTS[part]} <= {TARGET_OPTIMIZE_RATIO:g}x bare load+save: median ratio wall "
                      f"{statistics.median(x['wall'] / x['bare_wall'] for x in rows):.2f}, cpu "
                      f"{statistics.median(x['cpu'] / x['bare_cpu'] for x in rows):.2f}")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
