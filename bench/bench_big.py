"""Big files, side by side in one run: a 122-day backtest end to end, and an 8760-h optimize
against a bare openpyxl load+save of its own output.

    python bench/bench_big.py [--repeat 3] [--quick]

Prints min and median of wall-clock and CPU seconds for each, and the ratios the targets are
about: backtest end to end <= 5 s; 8760-h optimize <= 2 x (load + save of its output). The
machine is shared, so wall-clock varies a lot between runs; CPU time is steadier (both shown).
"""

import argparse
import datetime as dt
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import openpyxl

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from alm_sheet.cli import main as cli  # noqa: E402
from alm_sheet.workbook import optimize_workbook, write_template  # noqa: E402

PRICES = ROOT / "samples" / "prices" / "ercot_hubs_DA_RT_hourly_2020-2024_JunSep.csv"
WEATHER = ROOT / "samples" / "weather" / "ercot_houston_dallas_temperature_hourly_2020-2024_JunSep_plus_winter_events.csv"


def timed(fn):
    w, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w, time.process_time() - c


def year_workbook(path):
    """8760 hours: the 2023 summer's real HB_HOUSTON DA prices and KIAH temperatures, repeated."""
    from alm_sheet.backtest import load_season
    from alm_sheet.settings import Settings

    season = load_season([PRICES], WEATHER, "HB_HOUSTON", dt.date(2023, 6, 1), 122, Settings(), "KIAH",
                         "America/Chicago")
    n = 8760
    da = np.resize(season.hourly.price_da, n)
    t_out = np.resize(season.hourly.t_out_f, n)
    hours = [dt.datetime(2023, 1, 1) + dt.timedelta(hours=k) for k in range(n)]
    write_template(path, hours=hours, prices=[float(v) for v in da], t_out=[float(v) for v in t_out],
                   settings_overrides={"timezone": ""})  # one wall-clock hour per step, no DST gaps


def stats(label, runs, unit="s"):
    walls, cpus = [r[0] for r in runs], [r[1] for r in runs]
    print(f"{label:44s} wall min {min(walls):6.2f} median {statistics.median(walls):6.2f}   "
          f"cpu min {min(cpus):6.2f} median {statistics.median(cpus):6.2f} {unit}")
    return min(walls), statistics.median(walls), min(cpus), statistics.median(cpus)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="one run of each")
    args = parser.parse_args(argv)
    repeat = 1 if args.quick else args.repeat
    work = Path(tempfile.mkdtemp(prefix="bench-big-"))
    try:
        backtest = ["backtest", "--prices", str(PRICES), "--weather", str(WEATHER), "--location", "HB_HOUSTON",
                    "--start", "2023-06-01", "--days", "122", "-o", str(work / "bt.xlsx")]
        bt = [timed(lambda: cli(backtest)) for _ in range(repeat)]
        # The same from a shell: interpreter start-up and imports included (wall only).
        shell = [(timed(lambda: subprocess.run([sys.executable, "-m", "alm_sheet.cli", *backtest], check=True,
                                               capture_output=True, cwd=ROOT))[0], float("nan"))
                 for _ in range(repeat)]
        year = work / "year.xlsx"
        year_workbook(year)
        opt, cbc, bare = [], [], []
        for _ in range(repeat):  # interleaved: all see the same machine load
            opt.append(timed(lambda: optimize_workbook(year, work / "out.xlsx", solver="highs")))
            cbc.append(timed(lambda: optimize_workbook(year, work / "out_cbc.xlsx", solver="cbc")))
            bare.append(timed(lambda: openpyxl.load_workbook(work / "out.xlsx").save(work / "bare.xlsx")))
        print()
        b = stats("backtest 122 d end to end (in process)", bt)
        sh = stats("backtest 122 d from the shell", shell)
        o = stats("optimize 8760 h (highs)", opt)
        c = stats("optimize 8760 h (cbc, the default)", cbc)
        s = stats("bare openpyxl load+save of its output", bare)
        print(f"backtest: median wall {b[1]:.2f} s in process, {sh[1]:.2f} s from the shell, cpu {b[3]:.2f} s "
              f"(target <= 5 s)")
        for name, r in (("highs", o), ("cbc", c)):
            print(f"optimize ({name}) / (load+save): wall min {r[0] / s[0]:.2f} median {r[1] / s[1]:.2f}, "
                  f"cpu min {r[2] / s[2]:.2f} median {r[3] / s[3]:.2f} (target <= 2)")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
