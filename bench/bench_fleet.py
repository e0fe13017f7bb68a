"""Fleet throughput, scaling, memory and coordination, side by side in one run.

    python bench/bench_fleet.py            # full: 1,000 home-days at 1 and 2 workers, 10,000 home-days,
                                           # peak memory 1,000 vs 10,000 home-days, the cap on 1,000 homes × 24 h
    python bench/bench_fleet.py --quick    # 10× smaller (scaling on 200 home-days; about a minute)

Each measurement runs `run_fleet` in a fresh child process (so its peak RSS is its own) on a
fleet drawn by samples/fleet/build_fleet.py (seeded) with the real ERCOT samples, day-ahead
strategy, chunks of 20 homes, a LocalCluster of N worker processes (started before the clock).
Throughput: home-days per second of the homes' tasks (reading the price and weather files in
the client is timed apart), min and median of --repeat runs; scaling = 2-worker / 1-worker
rate (target ≥ 1.8 on 2 free cores). Memory: the client's peak RSS (ru_maxrss; the workers are
other processes and hold one chunk each) for 1,000 vs 10,000 home-days, through the run and the
three outputs (scorecard CSV, hourly Parquet, workbook) (target within 20 %).
"""

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
PRICES = ROOT / "samples" / "prices" / "ercot_hubs_DA_RT_hourly_2020-2024_JunSep.csv"
WEATHER = ROOT / "samples" / "weather" / "ercot_houston_dallas_temperature_hourly_2020-2024_JunSep_plus_winter_events.csv"
START = "2023-08-01"


def child(args):
    from alm_sheet.fleet.engine import make_engine
    from alm_sheet.fleet.run import FleetOptions, run_fleet

    import contextlib

    options = FleetOptions(fleet_peak_kw=args.cap)
    with tempfile.TemporaryDirectory() as spool, make_engine(None, args.workers) as engine:
        # The workers' own compute time per task (Dask's task stream), to tell a busy machine
        # (tasks take longer) from a client that cannot feed the workers (workers idle).
        if hasattr(engine, "client"):
            from distributed import get_task_stream

            stream = get_task_stream(client=engine.client)
        else:
            stream = contextlib.nullcontext()
        with stream as ts:
            t0 = time.perf_counter()
            result = run_fleet(args.fleet, [str(PRICES)], str(WEATHER), START, args.days, options, engine, spool,
                               progress=False)
            elapsed = time.perf_counter() - t0
        compute = 0.0
        if ts is not None:
            for task in ts.data:
                compute += sum(s["stop"] - s["start"] for s in task.get("startstops", ()) if s["action"] == "compute")
        rows = sum(1 for _ in result.rows())
        # The outputs too: the client's memory must stay flat through them as well.
        from alm_sheet.fleet.outputs import write_hourly, write_scorecard_csv, write_workbook

        t1 = time.perf_counter()
        write_scorecard_csv(result, Path(spool) / "out_homes.csv")
        write_hourly(result, Path(spool) / "out_hourly.parquet")
        write_workbook(result, Path(spool) / "out.xlsx")
        seconds_outputs = time.perf_counter() - t1
    out = {"seconds": result.totals["seconds_homes"], "seconds_total": elapsed,
           "seconds_data": result.totals["seconds_data"], "seconds_outputs": seconds_outputs, "home_days": result.totals["home_days"], "rows": rows,
           "peak_program": float(result.load_program_kw.max()), "compute_s": compute,
           "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}
    if args.cap:
        out.update(iterations=result.totals["coordination_iterations"],
                   seconds_coordination=result.totals["seconds_coordination"],
                   converged=result.totals["coordination_converged"],
                   peak_before=float(result.load_uncoordinated_kw.max()), peak_after=float(result.load_program_kw.max()))
    print(json.dumps(out))


def run_child(fleet, days, workers, cap=None):
    cmd = [sys.executable, __file__, "--child", "--fleet", str(fleet), "--days", str(days), "--workers", str(workers)]
    if cap:
        cmd += ["--cap", str(cap)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def make_fleet(folder, homes):
    sys.path.insert(0, str(ROOT / "samples" / "fleet"))
    import build_fleet

    path = Path(folder) / f"fleet_{homes}.csv"
    build_fleet.write(path, build_fleet.draw(homes, 13))
    return path


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeat", type=int, default=None)
    ap.add_argument("--child", action="store_true")
    ap.add_argument("--fleet")
    ap.add_argument("--days", type=int)
    ap.add_argument("--workers", type=int)
    ap.add_argument("--cap", type=float)
    args = ap.parse_args()
    if args.child:
        return child(args)
    scale = 10 if args.quick else 1
    repeat = args.repeat or (2 if args.quick else 3)
    print(f"bench_fleet ({'quick' if args.quick else 'full'}): {os.cpu_count()} CPUs, load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())} at start")
    with tempfile.TemporaryDirectory() as folder:
        small = make_fleet(folder, 1000 // scale)  # 1,000 home-days in one day
        big = make_fleet(folder, 10000 // scale)  # 10,000 home-days in one day

        # Scaling on 5,000 home-days (about 5-10 s a run): on 1,000 the first tasks' warm-up and the
        # client's share of the 2 cores weigh enough to hide the workers' scaling.
        scaling = make_fleet(folder, 200) if args.quick else make_fleet(folder, 5000)
        rates = {}
        for workers in (1, 2):
            runs = [run_child(scaling, 1, workers) for _ in range(repeat)]
            rates[workers] = [r["home_days"] / r["seconds"] for r in runs]
            busy = statistics.median(r["compute_s"] / r["seconds"] / workers for r in runs)
            per = statistics.median(r["compute_s"] / r["home_days"] * 1000 for r in runs)
            print(f"  {runs[0]['home_days']:>6} home-days, {workers} worker(s): "
                  f"min {min(rates[workers]):7.1f}  median {statistics.median(rates[workers]):7.1f} home-days/s; "
                  f"workers busy {busy:.0%} of the time, {per:.2f} ms of task time per home-day")
        ratio = statistics.median(rates[2]) / statistics.median(rates[1])
        print(f"  scaling 2 vs 1 workers: {ratio:.2f}× (target >= 1.8× on 2 free cores)")

        m_small = run_child(small, 1, 2)
        m_big = run_child(big, 1, 2)
        print(f"  loading prices and weather (2 locations, client): {m_big['seconds_data']:.1f} s, not counted above")
        print(f"  {m_big['home_days']} home-days on 2 workers: {m_big['seconds']:.1f} s "
              f"({m_big['home_days'] / m_big['seconds']:.1f} home-days/s), {m_big['rows']} scorecard rows; "
              f"writing the outputs {m_big['seconds_outputs']:.1f} s")
        print(f"  client peak RSS: {m_small['home_days']} home-days {m_small['rss_mb']:.1f} MB, "
              f"{m_big['home_days']} home-days {m_big['rss_mb']:.1f} MB: ratio {m_big['rss_mb'] / m_small['rss_mb']:.3f} "
              f"(target <= 1.20)")

        homes = 1000 // scale
        free = m_small
        # A cap at 85 % of the uncoordinated program's peak (the day's rebound).
        cap = 0.85 * m_small["peak_program"]
        c = run_child(small, 1, 2, cap=cap)
        print(f"  cap on {homes} homes × 24 h at {cap:,.0f} kW (85 % of the {m_small['peak_program']:,.0f} kW peak): "
              f"{c['iterations']} ADMM iterations, {c['seconds_coordination']:.1f} s on 2 workers, converged {c['converged']}, "
              f"peak after {c['peak_after']:,.1f} kW (the uncoordinated homes: {free['seconds']:.1f} s)")
    print(f"  load average at end {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
