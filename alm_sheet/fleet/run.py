"""The ``alm-sheet fleet`` pipeline: read the fleet, load the data, run the chunks, coordinate the
cap, and hand the outputs what they need — with the client's memory flat in the fleet's size.

1. FLEET.csv (:mod:`.homes`); bad rows become reported homes.
2. One series per (location, station) (:mod:`.series`); homes whose data cannot be loaded are
   reported the same way.
3. The good homes in chunks of ``chunk_size`` homes (given, or :func:`auto_chunk_size` of the
   number of good homes and days: never tied to the number of workers, so an in-process, a local
   and a cluster run compute exactly the same tasks) run on the engine; each chunk's
   result is pickled into the spool folder as it completes (:class:`Spool`), keyed by chunk index,
   so a chunk run twice (a worker lost mid-task) is stored once.
4. The aggregate is summed from the spool in chunk order (the same bits whatever order the tasks
   completed in), one chunk in memory at a time.
5. With a cap, each day is coordinated by :func:`.coordinate.coordinate_day` (price-directed
   column generation); each round's home LPs are tasks too, and a day keeps each home's few
   proposed schedules (N × 24 numbers a round) in the client.
"""

from __future__ import annotations

import math
import pickle
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Optional

import numpy as np

from ..errors import InputError
from ..plan import hourly_cost
from .coordinate import (DEFAULT_MAX_ITER, DEFAULT_TOL, HomeDay, coordinate_day, lowest_load_kw, price_ceiling_per_mwh,
                         priced_chunk)
from .homes import BadHome, read_fleet
from .series import check_period, load_fleet_series
from .simulate import STRATEGIES, comfort, discomfort, driving_temperature, failed_row, run_chunk, simulate_day

# Homes per task when none is given (see auto_chunk_size).
TASK_HOME_DAYS = 100
MIN_TASKS = 32


def auto_chunk_size(n_homes: int, days: int) -> int:
    """Homes per task: about ``TASK_HOME_DAYS`` home-days per task, fewer homes when the fleet
    would give fewer than ``MIN_TASKS`` tasks.

    Why: Dask costs a few ms of client + scheduler CPU per task (graph, scheduler transitions,
    messages, result transfer: ~3-7 ms measured on the 2-core development machine) and, on a
    LocalCluster, that CPU is taken from the cores the workers use. A day-ahead home-day is
    ~1.3-2 ms of LP. With 20-home tasks the client burnt ~0.5 ms per home-day (~25 % of the
    workers' CPU, which capped 2 workers at ~1.6× one); with ~100 home-days per task (~0.15-0.2
    s) ~0.09 ms (~5 %), while ≥ 32 tasks still spread a small fleet over the workers. It
    depends on the fleet and the days only, never on the workers: every engine runs the same
    tasks, so the numbers are the same bits.
    """
    per_task = math.ceil(TASK_HOME_DAYS / max(1, int(days)))
    return max(1, min(per_task, math.ceil(n_homes / MIN_TASKS)))


@dataclass(frozen=True)
class FleetOptions:
    strategy: str = "day-ahead"
    solver: str = "highs"  # back-end of the day-ahead LPs (cbc or highs); the MPC uses its warm HiGHS
    fleet_peak_kw: Optional[float] = None
    tol: float = DEFAULT_TOL  # the coordination's duality gap, relative to its cost
    max_iter: int = DEFAULT_MAX_ITER
    chunk_size: Optional[int] = None  # homes per task; None: auto_chunk_size(homes, days)

    def validate(self):
        if self.strategy not in STRATEGIES:
            raise InputError(f"strategy must be one of {', '.join(STRATEGIES)}, got {self.strategy!r}",
                             where="--strategy")
        if self.fleet_peak_kw is not None:
            if not self.fleet_peak_kw > 0:
                raise InputError(f"the fleet peak must be > 0 kW, got {self.fleet_peak_kw:g}", where="--fleet-peak-kw")
            if self.strategy != "day-ahead":
                raise InputError("the fleet peak coordinates the day-ahead plans; use --strategy day-ahead with it",
                                 where="--fleet-peak-kw")
        if not 0 < self.tol < 1:
            raise InputError(f"the coordination tolerance must be between 0 and 1, got {self.tol:g}",
                             where="--coordination-tol")
        if self.max_iter < 1:
            raise InputError(f"the iteration limit must be >= 1, got {self.max_iter}", where="--max-iterations")
        if self.chunk_size is not None and self.chunk_size < 1:
            raise InputError(f"the chunk size must be >= 1 home, got {self.chunk_size}", where="--chunk-size")
        return self


class Spool:
    """Chunk results on disk, one pickle per chunk index, written as they arrive."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)

    def path(self, index):
        return self.folder / f"chunk_{index:07d}.pkl"

    def put(self, index, result):
        return self.put_pickled(index, pickle.dumps(result, protocol=pickle.HIGHEST_PROTOCOL))

    def put_pickled(self, index, blob: bytes):
        """Store a result already pickled (as a worker sends it)."""
        target = self.path(index)
        if target.exists():
            return False  # the same chunk again (re-run after a lost worker): stored once
        tmp = target.with_suffix(".tmp")
        tmp.write_bytes(blob)
        tmp.replace(target)
        return True

    def get(self, index):
        with open(self.path(index), "rb") as fh:
            return pickle.load(fh)


@dataclass
class FleetResult:
    """What the outputs need. Per-home rows are read back from the spool by :meth:`rows`."""

    fleet_path: str
    options: FleetOptions
    hour_start: tuple  # aware local datetimes
    price_per_mwh: np.ndarray  # mean settlement price over the homes, $/MWh
    load_baseline_kw: np.ndarray
    load_program_kw: np.ndarray
    load_uncoordinated_kw: Optional[np.ndarray]
    cap_price_per_mwh: Optional[np.ndarray]
    n_chunks: int
    spool: Spool
    bad: list  # BadHome: rows that did not run (file or data problems)
    totals: dict
    coordination: list = field(default_factory=list)  # per day: dict(day, iterations, converged, ...)
    overrides: dict = field(default_factory=dict)  # home_id -> coordinated program KPIs
    notes: list = field(default_factory=list)  # warnings for the user (e.g. a hard zone planned soft)
    soft_home_days: set = field(default_factory=set)  # (home_id, day's first hour) planned soft so
    engine: str = ""

    def rows(self):
        """Every home's scorecard row (good and bad), in FLEET.csv line order."""
        bad = iter(sorted(self.bad, key=lambda b: b.line))
        pending = next(bad, None)
        for i in range(self.n_chunks):
            for row in self.spool.get(i).rows:
                while pending is not None and pending.line < row["line"]:
                    yield failed_row(pending.home_id, pending.line, "", f"{pending.where}: {pending.message}")
                    pending = next(bad, None)
                yield self._with_override(row)
        while pending is not None:
            yield failed_row(pending.home_id, pending.line, "", f"{pending.where}: {pending.message}")
            pending = next(bad, None)

    def _with_override(self, row):
        extra = self.overrides.get(row["home_id"])
        if extra is None:
            return row
        row = dict(row)
        row.update(extra)
        return row


def run_fleet(fleet_path, price_paths, weather_path, start, days, options: FleetOptions, engine, spool_dir,
              timezone=None, progress=True, on_chunk=None) -> FleetResult:
    """Run the fleet (see module doc). ``on_chunk(index)`` is called as each chunk is stored."""
    from tqdm import tqdm

    import time

    options.validate()
    check_period(start, days, timezone)  # an option error is the option's, not the first home's
    t_start = time.perf_counter()
    fleet = read_fleet(fleet_path)
    series, errors = load_fleet_series(fleet.homes, price_paths, weather_path, start, days, timezone)
    bad = list(fleet.bad)
    good = []
    for home in fleet.homes:
        key = (home.location, home.station)
        where = f"{fleet.path}, line {home.line}"
        if key not in series:
            bad.append(BadHome(home.home_id, home.line, where, errors[key]))
        else:
            good.append(home)
    if not good and errors and not fleet.bad:  # the data, not the rows: e.g. a --start outside the files
        reasons = list(dict.fromkeys(errors.values()))
        more = f" (and {len(reasons) - 1} other location(s))" if len(reasons) > 1 else ""
        raise InputError(f"no home can run: {reasons[0]}{more}")
    if not good:
        first = sorted(bad, key=lambda b: b.line)[0] if bad else None
        raise InputError(f"no home can run; the first: {first}" if first else "no homes", where=str(fleet_path))
    grid = next(iter(series.values()))
    n = grid.n_hours
    size = options.chunk_size or auto_chunk_size(len(good), days)
    chunks = [good[i:i + size] for i in range(0, len(good), size)]
    spool = Spool(spool_dir)

    def tasks():
        for i, homes in enumerate(chunks):
            used = {(h.location, h.station) for h in homes}
            yield i, (i, homes, {k: series[k] for k in used}, options.strategy, options.solver, n)

    from .engine import TaskFailure

    t_homes, cpu_homes = time.perf_counter(), time.process_time()
    with tqdm(total=len(good), unit="home", desc="fleet", disable=None if progress else True) as bar:
        for index, result in engine.stream(run_chunk, tasks(), packed=True):
            if isinstance(result, TaskFailure):
                homes = chunks[index]
                from .simulate import ChunkResult

                result = ChunkResult(index, [failed_row(h.home_id, h.line, h.location,
                                                        f"the task failed on the cluster: {result}") for h in homes],
                                     np.zeros(n), np.zeros(n), np.zeros(n), 0)
                spool.put(index, result)
            else:
                spool.put_pickled(index, result)
            bar.update(len(chunks[index]))
            if on_chunk is not None:
                on_chunk(index)

    t_done, cpu_done = time.perf_counter(), time.process_time()
    # The aggregate, in chunk order.
    load_b, load_p, price_sum, n_ok = np.zeros(n), np.zeros(n), np.zeros(n), 0
    totals = {k: 0.0 for k in ("cost_baseline_usd", "cost_program_usd", "energy_baseline_kwh", "energy_program_kwh",
                               "discomfort_baseline_f_h", "discomfort_program_f_h")}
    ok_ids = []
    failed_at_run = 0
    soft = []  # (home_id, day's first hour, text) of the program's hard zones planned soft
    for i in range(len(chunks)):
        chunk = spool.get(i)
        soft.extend(getattr(chunk, "notes", ()))
        load_b += chunk.load_baseline_kw
        load_p += chunk.load_program_kw
        price_sum += chunk.price_sum
        n_ok += chunk.n_ok
        for row in chunk.rows:
            if row["status"] != "ok":
                failed_at_run += 1
                continue
            ok_ids.append(row["home_id"])
            for key in totals:
                totals[key] += row[key]
    price = price_sum / max(n_ok, 1)
    totals.update(homes=n_ok, homes_failed=len(bad) + failed_at_run, homes_in_file=len(fleet.homes) + len(fleet.bad),
                  home_days=n_ok * int(days), hours=n, strategy=options.strategy, chunk_size=size,
                  seconds_data=t_homes - t_start, seconds_homes=t_done - t_homes,
                  cpu_client_homes_s=cpu_done - cpu_homes)  # this process (+ a LocalCluster's scheduler)
    result = FleetResult(str(fleet_path), options, grid.hour_start, price, load_b, load_p, None, None, len(chunks),
                         spool, bad, totals, notes=[text for _, _, text in soft], engine=getattr(engine, "name", ""))
    result.soft_home_days = {(home_id, a) for home_id, a, _ in soft}
    if options.fleet_peak_kw is not None:
        ok = set(ok_ids)
        t0 = time.perf_counter()
        _coordinate(result, [h for h in good if h.home_id in ok], series, grid, engine, progress)
        totals["seconds_coordination"] = time.perf_counter() - t0
    return result


def _coordinate(result: FleetResult, homes, series, grid, engine, progress):
    """Coordinate the cap day by day (:func:`coordinate_day`) and put the coordinated program into
    ``result``. Raises CapInfeasibleError (exit 4) when the homes' lowest load is over the cap:
    that can only be on the first day (a day that held the cap ends with Σ P ≤ CAP, and from there
    each home's ramp floor max(p_min, P − ramp·k) sums to at most that), before any round. A day
    the rounds find impossible (hard comfort zones) runs the schedules nearest the cap and is
    marked in ``result.coordination`` ("infeasible"); the later days still run."""
    from tqdm import tqdm

    options = result.options
    cap = float(options.fleet_peak_kw)
    n = grid.n_hours
    # Part-load units (a MILP: no prices-to-schedule LP) keep their uncoordinated plan; the cap
    # carries their load, hour by hour, and the LP homes share what is left.
    fixed = [h for h in homes if h.settings.min_part_load > 0]
    homes = [h for h in homes if h.settings.min_part_load <= 0]
    n_homes = len(homes)
    if not n_homes:
        raise InputError("no home can be coordinated (part-load units keep their plan)", where="--fleet-peak-kw")
    fixed_load = np.zeros(n)
    if fixed:
        used = {(h.location, h.station) for h in fixed}
        part = engine.map(run_chunk, [(0, fixed, {k: series[k] for k in used}, options.strategy, options.solver, n)])
        fixed_load = part[0].load_program_kw
    td = [driving_temperature(h, series[(h.location, h.station)]) for h in homes]
    prices = [series[(h.location, h.station)].price_da for h in homes]
    cmins, cmaxs = zip(*(comfort(h, n) for h in homes))
    t_now = np.array([h.settings.t_initial_f for h in homes], dtype=float)
    p_prev = [h.settings.p_initial_kw for h in homes]
    # The uncoordinated program's state, followed alongside: each day's coordination cost is
    # against that program's day (the same as the total's), not against a plan from the capped state.
    t_unc, p_unc = t_now.copy(), list(p_prev)
    kpi = {k: np.zeros(n_homes) for k in ("cost", "energy", "peak", "discomfort")}
    load = np.zeros(n)
    cap_price = np.zeros(n)
    size = options.chunk_size or auto_chunk_size(n_homes, 1)  # one day at a time
    spans = [(i, min(i + size, n_homes)) for i in range(0, n_homes, size)]
    day = grid.day
    for d in np.unique(day):
        idx = np.flatnonzero(day == d)
        a, b = int(idx[0]), int(idx[-1]) + 1
        days = [HomeDay(h.settings, prices[i][a:b], td[i][a:b], cmins[i][a:b], cmaxs[i][a:b], float(t_now[i]),
                        p_prev[i]) for i, h in enumerate(homes)]

        def solve_all(days, lam):
            parts = engine.map(priced_chunk, [(days[i:j], lam) for i, j in spans])
            return (np.concatenate([p for p, _, _ in parts], axis=0), np.concatenate([c for _, c, _ in parts]),
                    np.concatenate([f for _, _, f in parts]))

        def solve_priced(lam):
            power, cost, soft = solve_all(days, lam)
            if lam is None:  # the first solve of the day: a hard zone that cannot be kept is planned soft
                for i in np.flatnonzero(soft):  # in every round (as the uncoordinated plan), and said once
                    days[i] = replace(days[i], settings=days[i].settings.with_values(comfort_mode="soft"))
                    if (homes[i].home_id, a) in result.soft_home_days:
                        continue  # the uncoordinated program said so already
                    result.notes.append(f"home {homes[i].home_id}, {grid.hour_start[a]:%Y-%m-%d}: the room "
                                        f"({days[i].t_initial_f:.2f} °F at the day's start) cannot keep the hard "
                                        f"comfort zone; that day was planned with the soft zone (as without a cap)")
            return power, cost

        if np.array_equal(t_unc, t_now) and p_unc == p_prev:
            unc_days = None  # the same state: the day's first solve is the uncoordinated plan
        else:
            unc_days = [replace(x, t_initial_f=float(t_unc[i]), p_initial_kw=p_unc[i]) for i, x in enumerate(days)]

        lowest = np.sum([lowest_load_kw(x) for x in days], axis=0)
        with tqdm(desc=f"cap day {int(d) + 1}", unit="round", disable=None if progress else True) as bar:
            out = coordinate_day(solve_priced, n_homes, b - a, cap, options.tol, options.max_iter,
                                 progress=lambda it, gap: (bar.update(), bar.set_postfix(gap=f"${gap:.3g}")),
                                 lowest_kw=lowest, ceiling_per_mwh=price_ceiling_per_mwh(days),
                                 hour_label=lambda k: f"{grid.hour_start[a + k]:%Y-%m-%d %H:%M}",
                                 keep_infeasible=True, fixed_kw=fixed_load[a:b])
        unc_power = out.power_uncoordinated_kw if unc_days is None else solve_all(unc_days, None)[0]
        # A hard zone planned soft today weighs its comfort at the soft plan's penalty, as its LP did.
        penalty = np.array([0.0 if x.settings.hard_comfort else x.settings.discomfort_penalty_per_f_h for x in days])
        day_cost = 0.0  # Σ_i Δenergy cost_i + penalty_i · Δdiscomfort_i against the uncoordinated day
        for i, h in enumerate(homes):
            p = out.power_kw[i]
            temp = simulate_day(h, td[i][a:b], p, t_now[i])
            cost = float(hourly_cost(prices[i][a:b], p).sum())
            disc = float(discomfort(temp, cmins[i][a:b], cmaxs[i][a:b]).sum())
            kpi["cost"][i] += cost
            kpi["energy"][i] += float(p.sum())
            kpi["peak"][i] = max(kpi["peak"][i], float(p.max()))
            kpi["discomfort"][i] += disc
            t_now[i], p_prev[i] = float(temp[-1]), float(p[-1])
            q = unc_power[i]
            temp_u = simulate_day(h, td[i][a:b], q, t_unc[i])
            day_cost += (cost - float(hourly_cost(prices[i][a:b], q).sum())) + penalty[i] * (
                disc - float(discomfort(temp_u, cmins[i][a:b], cmaxs[i][a:b]).sum()))
            t_unc[i], p_unc[i] = float(temp_u[-1]), float(q[-1])
        result.coordination.append({"day": f"{grid.hour_start[a]:%Y-%m-%d}", "iterations": out.iterations,
                                    "converged": out.converged, "gap_usd": out.gap_usd,
                                    "coordination_cost_usd": day_cost,
                                    "peak_kw": float((out.power_kw.sum(axis=0) + fixed_load[a:b]).max()),
                                    "infeasible": out.infeasible})
        load[a:b] = out.power_kw.sum(axis=0) + fixed_load[a:b]
        cap_price[a:b] = out.cap_price_per_mwh
    # Per home: the coordinated program replaces the uncoordinated one; the latter stays as columns.
    totals = result.totals
    totals["cost_uncoordinated_usd"] = totals["cost_program_usd"]
    totals["energy_uncoordinated_kwh"] = totals["energy_program_kwh"]
    totals["discomfort_uncoordinated_f_h"] = totals["discomfort_program_f_h"]
    result.load_uncoordinated_kw = result.load_program_kw
    coordinated = {h.home_id: i for i, h in enumerate(homes)}
    sums = {"cost_program_usd": 0.0, "energy_program_kwh": 0.0, "discomfort_program_f_h": 0.0}
    fixed_ids = {h.home_id for h in fixed}
    for c in range(result.n_chunks):
        for row in result.spool.get(c).rows:
            i = coordinated.get(row["home_id"])
            if i is None:
                if row["home_id"] in fixed_ids:  # a part-load unit: its program as it ran
                    for key in sums:
                        sums[key] += row[key]
                continue
            cost = float(kpi["cost"][i])
            result.overrides[row["home_id"]] = {
                "cost_program_usd": cost, "savings_usd": row["cost_baseline_usd"] - cost,
                "savings_pct": 0.0 if row["cost_baseline_usd"] == 0 else
                (row["cost_baseline_usd"] - cost) / abs(row["cost_baseline_usd"]) * 100.0,
                "energy_program_kwh": float(kpi["energy"][i]), "peak_program_kw": float(kpi["peak"][i]),
                "discomfort_program_f_h": float(kpi["discomfort"][i]),
                "cost_uncoordinated_usd": row["cost_program_usd"], "peak_uncoordinated_kw": row["peak_program_kw"],
            }
            sums["cost_program_usd"] += cost
            sums["energy_program_kwh"] += float(kpi["energy"][i])
            sums["discomfort_program_f_h"] += float(kpi["discomfort"][i])
    totals.update(sums)
    result.load_program_kw = load
    result.cap_price_per_mwh = cap_price
    # What coordination costs: the energy cost it adds (at DA prices) AND the discomfort it adds,
    # together as the objective the homes' LPs weigh them by (energy + penalty × °F·h).
    totals["coordination_energy_cost_usd"] = totals["cost_program_usd"] - totals["cost_uncoordinated_usd"]
    totals["coordination_discomfort_f_h"] = totals["discomfort_program_f_h"] - totals["discomfort_uncoordinated_f_h"]
    # The sum of the days' (the Coordination sheet's) figures: one definition for both.
    totals["coordination_cost_usd"] = float(sum(c["coordination_cost_usd"] for c in result.coordination))
    totals["coordination_gap_usd"] = float(sum(c["gap_usd"] for c in result.coordination))
    totals["fleet_peak_cap_kw"] = cap
    totals["coordination_iterations"] = int(sum(c["iterations"] for c in result.coordination))
    totals["coordination_converged"] = all(c["converged"] for c in result.coordination)
    totals["coordination_tol"] = options.tol
