"""Time `fit` on 20,000 five-minute rows (about 69 days) against a bare CSV read of the same file.

    python bench/bench_fit.py [--repeat 7] [--rows 20000] [--quick]

Side by side in one run, interleaved, for a tidy logger CSV and the same data in the ecobee
export layout:

* ``csv read``: ``list(csv.reader(file))`` — the floor any reader pays;
* ``fit``: read + check + aggregate to hours (three times: plain, then effect-weighted) + the
  constrained fit + held-out scoring (``alm_sheet.identification.fit.fit_logs``);
* ``fit -o``: the whole command in-process, including a fresh model workbook (template, Inputs,
  Model sheet with its chart) written atomically.

Target: ``fit`` ≤ 1 s (interpreter start-up excluded). Prints min and median over the repeats
and the ratio of the median to the target and to the bare read.
"""

import argparse
import contextlib
import csv
import io
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from alm_sheet.cli import main as cli_main  # noqa: E402
from alm_sheet.identification.fit import fit_logs  # noqa: E402
from fit_sim import RATED_KW, simulate, write_ecobee, write_tidy  # noqa: E402

TARGET_S = 1.0


def _time(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--rows", type=int, default=20000)
    parser.add_argument("--quick", action="store_true", help="3 repeats")
    args = parser.parse_args(argv)
    repeat = 3 if args.quick else args.repeat
    work = Path(tempfile.mkdtemp(prefix="bench-fit-"))
    days = args.rows * 5 // (24 * 60) + 1
    times, measured, t_out, power, runtime = (v[:args.rows] for v in simulate(days=days, seed=3))
    tidy = write_tidy(work / "logger.csv", times, measured, t_out, power)
    eco = write_ecobee(work / "ecobee.csv", times, measured, t_out, runtime)
    cases = {
        "tidy CSV": (tidy, []),
        "ecobee export": (eco, ["--rated-kw", str(RATED_KW), "--tz", "America/Chicago"]),
    }
    print(f"{args.rows} five-minute rows, {repeat} repeats; times in ms (min / median)")
    print(f"{'log':16s} {'csv read':>15s} {'fit':>15s} {'fit -o xlsx':>15s} {'fit/target':>10s} {'fit/read':>9s}")
    worst = 0.0
    for label, (path, extra) in cases.items():
        kw = {"tz": "America/Chicago", "rated_kw": RATED_KW} if extra else {}
        read_t, fit_t, cli_t = [], [], []
        out = work / "model.xlsx"
        for _ in range(repeat):
            read_t.append(_time(lambda: list(csv.reader(open(path, newline="")))))
            fit_t.append(_time(lambda: fit_logs([path], **kw)))
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
                cli_t.append(_time(lambda: cli_main(["fit", str(path), "-o", str(out), *extra])))
        med = statistics.median(fit_t)
        worst = max(worst, med / TARGET_S)

        def mm(v):
            return f"{min(v) * 1e3:6.0f} / {statistics.median(v) * 1e3:6.0f}"

        print(f"{label:16s} {mm(read_t):>15s} {mm(fit_t):>15s} {mm(cli_t):>15s} {med / TARGET_S:10.2f} "
              f"{med / statistics.median(read_t):9.1f}")
    print(f"target: fit <= {TARGET_S:g} s; worst median/target {worst:.2f} -> {'met' if worst <= 1 else 'NOT met'}")
    return 0 if worst <= 1 else 1


if __name__ == "__main__":
    sys.exit(main())
