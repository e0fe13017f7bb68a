"""The edge that runs fleet chunks on Dask distributed (the only module of the fleet that imports Dask).

- default: a ``LocalCluster`` of worker *processes* on this machine (``--workers N``, default the
  CPU count, one thread each: the solvers are single-threaded and the GIL would serialize them);
- ``--scheduler tcp://HOST:8786``: the same tasks on a running cluster (``dask scheduler`` and
  ``dask worker tcp://HOST:8786`` on each machine; every machine needs the same alm-sheet).

Tasks are pure functions of their arguments (a chunk of homes and the series of its locations), so
a task lost with a worker is simply run again by the scheduler and gives the same bits; a chunk's
result is taken once, by chunk index, so nothing is counted twice. Results are handed to the
caller as they complete (the caller spools them to disk), with a bounded number of tasks in flight
so the client's memory stays flat however large the fleet is.

:class:`SerialEngine` runs the same tasks in-process, in order (tests of the core, ``--workers 0``).
"""

from __future__ import annotations

import itertools
import logging
import os
import pickle
import uuid

from ..errors import AlmSheetError

# Dask's housekeeping, set for a batch of solver tasks: no statistical profiler sampling every
# worker's stack each 10 ms, event-loop health ticks and memory/system monitors every 1-5 s
# instead of every 20-500 ms. An idle 2-worker LocalCluster burns ~17 % of one core on them
# (client + scheduler + nannies + workers), ~2 % with these. They change no result.
QUIET_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
}


def pack(value) -> bytes:
    return pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)


def call_packed(blob: bytes) -> bytes:
    """The task the workers run: ``func(*args)`` unpacked from one pickle, its result packed in one.

    Dask then carries two opaque byte strings per task instead of walking, pickling and (in the
    scheduler) unpickling a list of 100 homes and a dict of results: half its CPU per task
    (measured 5.4 → 2.7 ms of client + scheduler CPU per 100-home chunk), and the client spools
    the result bytes as they came without unpickling them.
    """
    func, args = pickle.loads(blob)
    return pack(func(*args))


class TaskFailure:
    """A task that failed for good on the cluster (its chunk's homes are reported, not lost)."""

    def __init__(self, message):
        self.message = message

    def __str__(self):
        return self.message


class SerialEngine:
    """The tasks in this process, in order: same results as the cluster (tests, ``--workers 0``)."""

    name = "in-process"
    n_workers = 1

    def stream(self, func, tasks, packed=False):
        for index, args in tasks:
            result = func(*args)
            yield index, pack(result) if packed else result

    def map(self, func, arg_lists):
        return [func(*args) for args in arg_lists]

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class DaskEngine:
    """Chunks as Dask tasks on a LocalCluster (``workers``) or a running scheduler (``scheduler``)."""

    def __init__(self, scheduler=None, workers=None, timeout_s=30):
        import dask
        from distributed import Client, LocalCluster

        from ..errors import InputError

        self.cluster = None
        # Set for the engine's life: the LocalCluster's workers are spawned with this config.
        self._config = dask.config.set(QUIET_CONFIG)
        try:
            if scheduler:
                try:
                    self.client = Client(scheduler, timeout=timeout_s)
                except (OSError, TimeoutError, ValueError) as exc:
                    raise InputError(f"cannot reach the Dask scheduler: {exc}", where="--scheduler") from None
                self.name = f"scheduler {scheduler}"
            else:
                n = workers or os.cpu_count() or 1
                self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                                            silence_logs=logging.CRITICAL)
                self.client = Client(self.cluster)
                self.name = f"local cluster of {n} worker process{'es' if n > 1 else ''}"
        except BaseException:
            self._config.__exit__(None, None, None)
            raise
        self.token = uuid.uuid4().hex[:12]  # task keys of this run never collide with another's
        # Import the solver stack on every worker now, not inside the first tasks' time; a worker
        # without alm-sheet (or another version's) says so here, before any task.
        try:
            self.client.run(_preload)
        except Exception as exc:  # noqa: BLE001 - whatever the worker raised, the user needs its text
            self.close()
            raise InputError(f"a worker cannot run alm-sheet ({type(exc).__name__}: {exc}); install the same "
                             f"alm-sheet with its [fleet] extra on every worker", where=scheduler or "--workers") from None

    @property
    def n_workers(self):
        return max(1, sum(self.client.nthreads().values()))

    def _submit(self, func, batch, prefix):
        """One ``client.map`` for a batch of (index, args): one graph and one scheduler update for
        the batch instead of one per task (each costs a few ms of client + scheduler CPU). Each
        task is :func:`call_packed` of its (func, args) pickle."""
        indices = [index for index, _ in batch]
        blobs = [pack((func, args)) for _, args in batch]
        keys = [f"{func.__name__}-{self.token}-{prefix}-{index}" for index in indices]
        return self.client.map(call_packed, blobs, key=keys, pure=False), indices

    def stream(self, func, tasks, packed=False, window=None):
        """Yield (index, result) as tasks complete; at most ``window`` tasks in flight (default
        4 per worker thread), topped up in batches of at least half the window; the results of
        the tasks finished together are fetched in one call. ``tasks``: iterable of
        (index, args). ``packed``: yield each result as its pickle (bytes), as the worker made it;
        a failed task is a :class:`TaskFailure` either way."""
        from distributed import as_completed

        window = window or 4 * self.n_workers
        run = uuid.uuid4().hex[:8]  # every call its own keys: a finished run's results are never reused
        tasks = iter(tasks)
        pending = as_completed()
        index_of = {}
        done = set()

        def top_up(in_flight):
            batch = list(itertools.islice(tasks, window - in_flight))
            if not batch:
                return in_flight
            futures, indices = self._submit(func, batch, run)
            index_of.update(zip((f.key for f in futures), indices))
            pending.update(futures)
            return in_flight + len(futures)

        in_flight = top_up(0)
        for batch in pending.batches():  # the futures finished since the last batch
            finished = [f for f in batch if f.status == "finished"]
            try:
                values = dict(zip((f.key for f in finished), self.client.gather(finished))) if finished else {}
            except Exception:  # noqa: BLE001 - e.g. a result lost with its worker since: one by one below
                values = {}
            for future in batch:
                index = index_of.pop(future.key)
                if future.key in values:
                    result = values.pop(future.key)
                    if not packed:
                        result = pickle.loads(result)
                else:
                    try:
                        result = future.result()
                        if not packed:
                            result = pickle.loads(result)
                    except Exception as exc:  # noqa: BLE001 - failed for good (e.g. KilledWorker): the caller reports it
                        result = TaskFailure(f"{type(exc).__name__}: {exc}")
                future.release()
                in_flight -= 1
                if index not in done:  # each chunk once, whatever the scheduler did
                    done.add(index)
                    yield index, result
            if in_flight <= window // 2:
                in_flight = top_up(in_flight)

    def map(self, func, arg_lists):
        """Run every task and return the results in order (one coordination iteration)."""
        self.token_round = getattr(self, "token_round", 0) + 1
        futures, _ = self._submit(func, list(enumerate(arg_lists)), self.token_round)
        try:
            return [pickle.loads(blob) for blob in self.client.gather(futures)]
        finally:
            for f in futures:
                f.release()

    def close(self):
        try:
            self.client.close()
        finally:
            try:
                if self.cluster is not None:
                    self.cluster.close()
            finally:
                self._config.__exit__(None, None, None)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _preload():
    import alm_sheet.fleet.coordinate  # noqa: F401
    import alm_sheet.fleet.simulate  # noqa: F401
    from alm_sheet.solvers import new_highs

    new_highs()


class SchedulerUnreachable(AlmSheetError):
    """The --scheduler address answers no connection (exit 5, as a price source or board link)."""

    exit_code = 5


PROBE_TIMEOUT_S = 3.0  # a scheduler on a LAN answers a TCP connect in milliseconds


def probe_scheduler(address, timeout_s=PROBE_TIMEOUT_S):
    """Connect to a ``tcp://HOST:PORT`` scheduler once, before Dask's client waits its 30 s:
    a refused or silent address fails at once (SchedulerUnreachable), a malformed one is an
    InputError. Other protocols (tls://, ucx://, ...) are left to Dask."""
    import socket
    from urllib.parse import urlsplit

    from ..errors import InputError

    text = str(address)
    parts = urlsplit(text if "://" in text else f"tcp://{text}")
    if parts.scheme != "tcp":
        return
    try:
        host, port = parts.hostname, parts.port
    except ValueError:
        host = port = None
    if not host or port is None:
        raise InputError(f"{text!r} is not tcp://HOST:PORT (e.g. tcp://127.0.0.1:8786)", where="--scheduler")
    try:
        socket.create_connection((host, port), timeout=timeout_s).close()
    except socket.gaierror as exc:
        raise SchedulerUnreachable(f"cannot reach the Dask scheduler {text}: unknown host {host!r} ({exc.strerror})",
                                   ) from None
    except ConnectionRefusedError:
        raise SchedulerUnreachable(f"cannot reach the Dask scheduler {text}: connection refused (is `dask scheduler` "
                                   f"running there, on that port?)") from None
    except OSError as exc:  # timeout, no route
        reason = "no answer in {:g} s".format(timeout_s) if isinstance(exc, TimeoutError) else exc.strerror or exc
        raise SchedulerUnreachable(f"cannot reach the Dask scheduler {text}: {reason}") from None


def make_engine(scheduler=None, workers=None):
    """``workers == 0``: in-process; else a DaskEngine (local cluster or ``scheduler``)."""
    if not scheduler and workers == 0:
        return SerialEngine()
    if scheduler:
        probe_scheduler(scheduler)
    try:
        import distributed  # noqa: F401
    except ImportError:
        from ..errors import InputError

        raise InputError("needs Dask: python3 -m pip install 'alm-sheet[fleet]' (or --workers 0 to run in this "
                         "process)", where="--scheduler" if scheduler else "--workers") from None
    if not scheduler:
        return DaskEngine(scheduler, workers)
    try:
        return DaskEngine(scheduler, workers)
    except (AlmSheetError, KeyboardInterrupt):
        raise
    except Exception as exc:  # noqa: BLE001 - e.g. a service that is not Dask answered: its reply is no frame
        raise SchedulerUnreachable(f"{scheduler} answered, but not as a Dask scheduler "
                                   f"({type(exc).__name__})") from None


# --------------------------------------------------------------------------- workbook batches

def run_batch_on_cluster(jobs_list, solver="cbc", scheduler=None, progress=True):
    """``alm-sheet optimize *.xlsx --scheduler``: each workbook is a task (``optimize_one``).

    The workers open the files themselves, so every path must name the same file on every worker
    (a shared folder mounted at the same path); paths are made absolute here, since a worker's
    current folder is not the client's. Returns BatchRows in input order (as ``run_batch``).
    """
    from pathlib import Path

    from tqdm import tqdm

    from ..batch import BatchRow, optimize_one

    absolute = [(str(Path(s).resolve()), str(Path(t).resolve())) for s, t in jobs_list]
    rows = {}
    with make_engine(scheduler) as engine, \
            tqdm(total=len(jobs_list), unit="workbook", disable=None if progress else True) as bar:
        tasks = ((i, (s, t, solver)) for i, (s, t) in enumerate(absolute))
        try:
            for i, row in engine.stream(optimize_one, tasks):
                if isinstance(row, TaskFailure):
                    row = BatchRow(jobs_list[i][0], f"error: the task failed on the cluster: {row}", 1)
                row.file, row.output = jobs_list[i][0], jobs_list[i][1] if row.output else None
                rows[i] = row
                bar.update()
        except KeyboardInterrupt:
            return [rows.get(i) or BatchRow(s, "not started: interrupted by Ctrl-C", 130)
                    for i, (s, _) in enumerate(jobs_list)], True
    return [rows[i] for i in range(len(jobs_list))], False
