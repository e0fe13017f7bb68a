"""The board's actuation mirror: the switch-by-switch ``compressor_seconds`` (what optimize/mpc/run
use) against the second-by-second transcription of the firmware, side by side in one process on
the same random level schedules (min and median of alternating repeats), plus the optimize-side
cost of ``board_delivery`` for a full year of hours.

    python bench/bench_actuation.py           # 168 h per repeat, 5 repeats
    python bench/bench_actuation.py --quick   # 48 h, 3 repeats (CI-sized)

Target: the whole board delivery of 8784 hours (a leap year, the workbook's maximum) well under
optimize's own time, <= 0.1 s. Exit status 1 when missed (times depend on the machine).
"""

from __future__ import annotations

import argparse
import random
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from alm_sheet.actuation import board_delivery, compressor_seconds, compressor_seconds_by_second  # noqa: E402

YEAR_TARGET_S = 0.1


def timed(fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - t0, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    hours, repeats = (48, 3) if args.quick else (168, 5)
    rng = random.Random(3)
    fast_t, slow_t = [], []
    for _ in range(repeats):
        levels = [rng.randrange(21) for _ in range(hours)]
        tf, a = timed(compressor_seconds, levels)
        ts, b = timed(compressor_seconds_by_second, levels)
        assert a.tolist() == b.tolist()
        fast_t.append(tf)
        slow_t.append(ts)
    year = [rng.randrange(21) for _ in range(8784)]
    year_t = min(timed(board_delivery, year, 20.0, 74.0, [95.0] * 8784, 0.8, -1.5)[0] for _ in range(3))
    print(f"{hours} h schedules, {repeats} repeats (s):")
    print(f"  switch by switch: min {min(fast_t):.5f}  median {statistics.median(fast_t):.5f}")
    print(f"  second by second: min {min(slow_t):.5f}  median {statistics.median(slow_t):.5f}")
    print(f"  ratio (second by second / switch by switch): min {min(slow_t) / min(fast_t):.0f}x  "
          f"median {statistics.median(slow_t) / statistics.median(fast_t):.0f}x")
    print(f"board_delivery of 8784 h (energy + temperatures): {year_t:.4f} s (target <= {YEAR_TARGET_S} s)")
    return 0 if year_t <= YEAR_TARGET_S else 1


if __name__ == "__main__":
    sys.exit(main())
