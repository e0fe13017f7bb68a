"""Fleet throughput, scaling, memory and coordination, side by side in one run.

    python bench/bench_fleet.py            # full: scaling on 10,000 home-days at 1 and 2 workers (3 runs
                                           # each), peak memory 1,000 vs 10,000 home-days, the cap on 1,000 homes × 24 h
    python bench/bench_fleet.py --quick    # 10× smaller (about a minute; a smoke test, not a measurement)
    python bench/bench_fleet.py --chunk-size 20   # the same with a fixed chunk size (the old default)

Each measurement runs `run_fleet` in a fresh child process (so its peak RSS is its own) on a
fleet drawn by samples/fleet/build_fleet.py (seeded) with the real ERCOT samples, day-ahead
strategy, the default chunking (about 100 home-days per task, see
`alm_sheet.fleet.run.auto_chunk_size`), a LocalCluster of N worker processes.

Throughput: home-days per second of the homes' tasks, min and median of --repeat runs; scaling
= 2-worker / 1-worker median rate (target ≥ 1.8 on 2 free cores). Both worker counts get the
same workload and the same warm-up: the cluster is started and a 200-home fleet is run on it
before the clock (worker imports, the first HiGHS solves), then the measured fleet. Reading the
price and weather files in the client is timed apart (not counted). The scaling fleet is
10,000 home-days (1,000 in --quick): a run's fixed costs (the workers' last tasks ending at
different times, ~half a 0.15 s task; the first tasks' start) weigh half as much there as on
5,000 and a tenth as much as on 1,000 home-days, where they hid the workers' scaling.

CPU (much less noisy than wall time on a shared machine): the client process's CPU per
home-day during the homes' tasks (this includes the LocalCluster's scheduler and nannies, which
run in the client process and share the workers' cores) and the worker processes' CPU per
home-day (psutil); "busy" = worker CPU / (workers × wall time). With 1 worker the client has
the other core to itself; with 2 it takes its CPU from the workers, so the best scaling is about
2 / (1 + client / workers CPU).

Memory: the client's peak RSS (ru_maxrss; the workers are other processes and hold one chunk
each) for 1,000 vs 10,000 home-days, through the run and the three outputs (scorecard CSV,
hourly Parquet, workbook) (target within 20 %); the 10,000 home-day figure is the largest of the
2-worker scaling runs.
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
WARM_UP_HOMES = 200


def child(args):
    import psutil

    from alm_sheet.fleet.engine import make_engine
    from alm_sheet.fleet.run import FleetOptions, run_fleet

    options = FleetOptions(fleet_peak_kw=args.cap, chunk_size=args.chunk_size)
    me = psutil.Process()

    def workers_cpu_s():
        total = 0.0
        for p in me.children(recursive=True):
            try:
                t = p.cpu_times()
                total += t.user + t.system
            except psutil.Error:
                pass
        return total

    with tempfile.TemporaryDirectory() as spool, make_engine(None, args.workers) as engine:
        # Warm-up, not measured (the same for every worker count).
        run_fleet(args.warm_up, [str(PRICES)], str(WEATHER), START, 1, FleetOptions(chunk_size=args.chunk_size),
                  engine, Path(spool) / "warm", progress=False)
        w0 = workers_cpu_s()
        t0 = time.perf_counter()
        result = run_fleet(args.fleet, [str(PRICES)], str(WEATHER), START, args.days, options, engine,
                           Path(spool) / "run", progress=False)
        elapsed = time.perf_counter() - t0
        cpu_workers = workers_cpu_s() - w0  # the data reading is client-only: this is the homes' tasks
        rows = sum(1 for _ in result.rows())
        # The outputs too: the client's memory must stay flat through them as well.
        from alm_sheet.fleet.outputs import write_hourly, write_scorecard_csv, write_workbook

        t1 = time.perf_counter()
        write_scorecard_csv(result, Path(spool) / "out_homes.csv")
        write_hourly(result, Path(spool) / "out_hourly.parquet")
        write_workbook(result, Path(spool) / "out.xlsx")
        seconds_outputs = time.perf_counter() - t1
    t = result.totals
    out = {"seconds": t["seconds_homes"], "seconds_total": elapsed, "seconds_data": t["seconds_data"],
           "seconds_outputs": seconds_outputs, "home_days": t["home_days"], "rows": rows, "chunk_size": t["chunk_size"],
           "tasks": result.n_chunks, "peak_program": float(result.load_program_kw.max()),
           "cpu_client_s": t["cpu_client_homes_s"], "cpu_workers_s": cpu_workers,
           "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}
    if args.cap:
        out.update(iterations=t["coordination_iterations"], seconds_coordination=t["seconds_coordination"],
                   converged=t["coordination_converged"],
                   peak_before=float(result.load_uncoordinated_kw.max()), peak_after=float(result.load_program_kw.max()))
    print(json.dumps(out))


def run_child(fleet, warm_up, days, workers, cap=None, chunk_size=None):
    cmd = [sys.executable, __file__, "--child", "--fleet", str(fleet), "--warm-up", str(warm_up), "--days", str(days),
           "--workers", str(workers)]
    if cap:
        cmd += ["--cap", str(cap)]
    if chunk_size:
        cmd += ["--chunk-size", str(chunk_size)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def make_fleet(folder, homes, seed=13):
    sys.path.insert(0, str(ROOT / "samples" / "fleet"))
    import build_fleet

    path = Path(folder) / f"fleet_{homes}_{seed}.csv"
    build_fleet.write(path, build_fleet.draw(homes, seed))
    return path


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeat", type=int, default=None)
    ap.add_argument("--chunk-size", type=int, default=None, help="homes per task (default: the run's auto chunking)")
    ap.add_argument("--child", action="store_true")
    ap.add_argument("--fleet")
    ap.add_argument("--warm-up")
    ap.add_argument("--days", type=int)
    ap.add_argument("--workers", type=int)
    ap.add_argument("--cap", type=float)
    args = ap.parse_args()
    if args.child:
        return child(args)
    scale = 10 if args.quick else 1
    repeat = args.repeat or (2 if args.quick else 3)
    chunk = args.chunk_size
    print(f"bench_fleet ({'quick' if args.quick else 'full'}): {os.cpu_count()} CPUs, load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())} at start"
          + (f", chunk size {chunk}" if chunk else ""))
    with tempfile.TemporaryDirectory() as folder:
        small = make_fleet(folder, 1000 // scale)  # 1,000 home-days in one day
        big = make_fleet(folder, 10000 // scale)  # 10,000 home-days in one day
        warm = make_fleet(folder, WARM_UP_HOMES, seed=7)

        runs = {}
        rates = {}
        for workers in (1, 2):
            runs[workers] = [run_child(big, warm, 1, workers, chunk_size=chunk) for _ in range(repeat)]
            rs = runs[workers]
            rates[workers] = [r["home_days"] / r["seconds"] for r in rs]
            busy = statistics.median(r["cpu_workers_s"] / r["seconds"] / workers for r in rs)
            client = statistics.median(r["cpu_client_s"] / r["home_days"] * 1000 for r in rs)
            per = statistics.median(r["cpu_workers_s"] / r["home_days"] * 1000 for r in rs)
            print(f"  {rs[0]['home_days']:>6} home-days, {workers} worker(s): "
                  f"min {min(rates[workers]):7.1f}  median {statistics.median(rates[workers]):7.1f}  "
                  f"max {max(rates[workers]):7.1f} home-days/s "
                  f"({rs[0]['tasks']} tasks of {rs[0]['chunk_size']} homes); CPU per home-day: client {client:.3f} ms, "
                  f"workers {per:.3f} ms (busy {busy:.0%}); runs: "
                  + ", ".join(f"{x:.0f} ({r['cpu_workers_s'] / r['seconds'] / workers:.0%})" for x, r in zip(rates[workers], rs)))
        ratio = statistics.median(rates[2]) / statistics.median(rates[1])
        ratio_min = min(rates[2]) / min(rates[1])
        ratio_max = max(rates[2]) / max(rates[1])
        # Other load only slows a run down: the fastest runs are the nearest to free cores.
        print(f"  scaling 2 vs 1 workers: {ratio:.2f}× on the medians ({ratio_min:.2f}× on the minima, "
              f"{ratio_max:.2f}× on the maxima) (target >= 1.8× on 2 free cores)")
        # What the CPU alone allows on 2 cores shared by the client and 2 workers (no other load):
        # 2 / (1 + client CPU / worker CPU), from the 2-worker runs; "busy" well under 100 % above
        # means other processes took the cores, not that the client could not feed the workers.
        c2 = statistics.median(r["cpu_client_s"] for r in runs[2])
        w2 = statistics.median(r["cpu_workers_s"] for r in runs[2])
        print(f"  CPU-bound ceiling of the scaling with the client on the same 2 cores: 2 / (1 + {c2 / w2:.3f}) = "
              f"{2 / (1 + c2 / w2):.2f}×")

        m_small = run_child(small, warm, 1, 2, chunk_size=chunk)
        m_big = max(runs[2], key=lambda r: r["rss_mb"])
        seconds_big = statistics.median(r["seconds"] for r in runs[2])
        print(f"  loading prices and weather (2 locations, client): {m_big['seconds_data']:.1f} s, not counted above")
        print(f"  {m_big['home_days']} home-days on 2 workers: {seconds_big:.1f} s median "
              f"({m_big['home_days'] / seconds_big:.1f} home-days/s), {m_big['rows']} scorecard rows; "
              f"writing the outputs {m_big['seconds_outputs']:.1f} s")
        print(f"  client peak RSS: {m_small['home_days']} home-days {m_small['rss_mb']:.1f} MB, "
              f"{m_big['home_days']} home-days {m_big['rss_mb']:.1f} MB: ratio {m_big['rss_mb'] / m_small['rss_mb']:.3f} "
              f"(target <= 1.20)")

        homes = 1000 // scale
        # A cap at 85 % of the uncoordinated program's peak (the day's rebound).
        cap = 0.85 * m_small["peak_program"]
        c = run_child(small, warm, 1, 2, cap=cap, chunk_size=chunk)
        print(f"  cap on {homes} homes × 24 h at {cap:,.0f} kW (85 % of the {m_small['peak_program']:,.0f} kW peak): "
              f"{c['iterations']} price rounds, {c['seconds_coordination']:.1f} s on 2 workers, converged {c['converged']}, "
              f"peak after {c['peak_after']:,.1f} kW (the uncoordinated homes: {m_small['seconds']:.1f} s)")
    print(f"  load average at end {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
