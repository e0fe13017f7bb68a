"""Online adaptation: the time of one update, and `backtest --adapt` against the same backtest
without it, side by side in one process (min and median of alternating repeats).

    python bench/bench_adapt.py            # 14 days of HB_HOUSTON from 2023-08-01 (the issue's case)
    python bench/bench_adapt.py --quick    # 3 days, fewer repeats (CI-sized, < 1 min)

Targets (issue #10): one adaptation update <= 1 ms; `backtest --adapt` <= 2x the same backtest
without it. Both are reported with their ratios; exit status 1 when a target is missed (times
depend on the machine: read the numbers).

"The same backtest" is measured two ways: with a wrong plant (--plant-gamma -1.1, where the
scorecard already runs mpc and mpc_true, and --adapt adds mpc_adapt), and with the plant equal to
the model (mpc alone, and --adapt adds mpc_adapt: the worst case for the ratio). The end-to-end
times include reading the season's CSVs, the day-ahead plans and the hindsight LP, as the CLI
command does; writing the scorecard files is left out (the same in both).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from alm_sheet.backtest import run_backtest  # noqa: E402
from alm_sheet.identification.online import OnlineAdapter, ThermalModel, rls_update  # noqa: E402
from alm_sheet.mpc import MpcOptions  # noqa: E402
from alm_sheet.settings import Settings  # noqa: E402

PRICES = ROOT / "samples" / "prices" / "ercot_hubs_DA_RT_hourly_2020-2024_JunSep.csv"
WEATHER = ROOT / "samples" / "weather" / "ercot_houston_dallas_temperature_hourly_2020-2024_JunSep_plus_winter_events.csv"
UPDATE_TARGET_S = 1e-3
RATIO_TARGET = 2.0


def _stats(values):
    return min(values), statistics.median(values)


def bench_update(n_obs: int, repeats: int):
    """Seconds per observe() (RLS step + the accept/reject check on the last 48 h) and per bare
    RLS step, over ``n_obs`` hours of a simulated room."""
    rng = np.random.default_rng(0)
    true = ThermalModel(0.8, -1.1)
    rows, temp = [], 74.0
    for k in range(n_obs):
        t_out, p = 85 + 8 * np.sin(2 * np.pi * k / 24), rng.uniform(0, 15)
        nxt = float(true.predict(temp, t_out, p)) + rng.normal(0, 0.05)
        rows.append((temp, t_out, p, nxt))
        temp = nxt if 68 < nxt < 80 else 74.0
    per_update, per_rls = [], []
    for _ in range(repeats):
        ad = OnlineAdapter(ThermalModel(0.8, -1.5), min_hours=1)  # a check every hour: the worst case
        t0 = time.perf_counter()
        for r in rows:
            ad.observe(*r)
        per_update.append((time.perf_counter() - t0) / n_obs)
        theta, cov = np.zeros(4), np.eye(4) * 1e3
        phis = [np.array([r[0], r[1], r[2], 1.0]) for r in rows]
        t0 = time.perf_counter()
        for phi, r in zip(phis, rows):
            rls_update(theta, cov, phi, r[3], 0.99, 1e4)
        per_rls.append((time.perf_counter() - t0) / n_obs)
    return per_update, per_rls


def bench_backtest(days: int, repeats: int, plant_gamma):
    settings = Settings()
    base = MpcOptions(plant_gamma_f_per_kw=plant_gamma, forecast="persistence")
    options = {"without": base, "with --adapt": MpcOptions(**{**base.__dict__, "adapt": True})}
    times = {k: [] for k in options}
    results = {}
    run_backtest([PRICES], WEATHER, "HB_HOUSTON", "2023-08-01", 1, settings, base, progress=False)  # warm-up
    for _ in range(repeats):
        for key, opt in options.items():  # alternating: drifts of the machine hit both alike
            t0 = time.perf_counter()
            _, result, rows = run_backtest([PRICES], WEATHER, "HB_HOUSTON", "2023-08-01", days, settings, opt,
                                           progress=False)
            times[key].append(time.perf_counter() - t0)
            results[key] = rows[-1]
    return times, results


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="3 days, 2 repeats (CI-sized)")
    ap.add_argument("--days", type=int, help="days of the backtest (default 14; --quick: 3)")
    ap.add_argument("--repeats", type=int, help="repeats of each backtest (default 3; --quick: 2)")
    a = ap.parse_args(argv)
    days = a.days or (3 if a.quick else 14)
    repeats = a.repeats or (2 if a.quick else 3)
    ok = True

    upd, rls = bench_update(2000 if a.quick else 10000, 3 if a.quick else 5)
    (u_min, u_med), (r_min, r_med) = _stats(upd), _stats(rls)
    print("one adaptation update (RLS step + accept/reject check on the last 48 h), per hour:")
    print(f"  observe():  min {u_min * 1e6:8.1f} us   median {u_med * 1e6:8.1f} us   "
          f"target <= {UPDATE_TARGET_S * 1e6:.0f} us  ratio to target {u_med / UPDATE_TARGET_S:.3f}")
    print(f"  RLS alone:  min {r_min * 1e6:8.1f} us   median {r_med * 1e6:8.1f} us")
    ok &= u_med <= UPDATE_TARGET_S

    for plant_gamma, label in ((-1.1, "plant γ -1.1 (mpc + mpc_true; --adapt adds mpc_adapt)"),
                               (None, "plant = model (mpc; --adapt adds mpc_adapt)")):
        times, results = bench_backtest(days, repeats, plant_gamma)
        (w_min, w_med), (a_min, a_med) = _stats(times["without"]), _stats(times["with --adapt"])
        print(f"backtest HB_HOUSTON 2023-08-01 +{days} d, {label}:")
        print(f"  without --adapt: min {w_min:6.2f} s  median {w_med:6.2f} s")
        print(f"  with --adapt:    min {a_min:6.2f} s  median {a_med:6.2f} s")
        print(f"  ratio (with/without): min {a_min / w_min:.2f}  median {a_med / w_med:.2f}  target <= {RATIO_TARGET:g}")
        total = results["with --adapt"]
        kinds = [k for k in ("mpc", "mpc_adapt", "mpc_true") if f"{k}_discomfort_f_h" in total]
        print("  discomfort °F·h: " + ", ".join(f"{k} {total[f'{k}_discomfort_f_h']:.1f}" for k in kinds))
        ok &= a_med / w_med <= RATIO_TARGET
    print("OK" if ok else "TARGET MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
