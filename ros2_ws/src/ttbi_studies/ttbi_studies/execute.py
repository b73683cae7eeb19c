"""Running the cases of one or more sweeps in-process on Dask, storing results as they finish.

- :func:`run_case` is what a worker runs: build the simulation from the case's scenario, run it
  with ``ttbi_contact.runner.in_process.run_simulation`` (no ROS), return the summary (and the histories
  when asked). It never raises for a failing case: the failure comes back as a result.
- :func:`dask_client` gives a client: a ``distributed.LocalCluster`` on this machine (one
  process per worker, one thread each, bound to 127.0.0.1, dashboard off unless asked) or a
  connection to an existing scheduler (``tcp://host:port``).
- :class:`SweepRunner` skips finished cases (a record exists), submits the others, writes each
  record and the CSV table when its case finishes, and prints progress (done, running, failed,
  an ETA from the throughput so far).

Workers import ttbi_contact and ttbi_studies: on a remote cluster the workers need the
workspace installed (``source scripts/env.sh``). Histories travel back to the client, which
writes them; a bag (``outputs: bag``) is written by the worker itself, so the output folder
must then be on a file system the workers share.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import logging
import os
import shutil
import signal
import socket
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .sampled import sampled_histories
from .spec import Case, Sweep
from .store import RECORD_VERSION, ResultStore, atomic_write_bytes

HISTORIES_FILE = "histories.npz"


def _utc() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds")


def _worker_address() -> str | None:
    try:
        from distributed import get_worker
        return get_worker().address
    except Exception:            # not on a Dask worker (serial run)
        return None


def run_case(scenario: dict, case_dir: str | None = None, outputs: tuple = ()) -> dict:
    """Run one case in this process; return a result dict (never raises for a failing case).

    ``outputs`` may hold "histories" (return the time histories as numpy arrays) or "sampled" (only
    their sample-rate part and the train's load per coarse step: ttbi_studies.sampled), and "bag"
    (write summary.json and the rosbag2/MCAP bag into ``case_dir``, emptied first).
    Result keys: status ("done" | "failed"), summary (dict or None), error, error_kind,
    traceback, histories (dict or None), worker, host, pid, started_utc, finished_utc,
    wall_time_s (s), cpu_time_s (s, CPU time of this process for the case: unlike the wall
    time, hardly affected by other processes competing for the CPUs).
    """
    from ttbi_contact.runner.in_process import run_simulation
    from ttbi_contact.runner.simulation import build_simulation

    t0 = time.perf_counter()
    c0 = time.process_time()
    res = {"status": "failed", "summary": None, "error": None, "error_kind": None, "traceback": None,
           "histories": None, "worker": _worker_address(), "host": socket.gethostname(), "pid": os.getpid(),
           "started_utc": _utc()}
    try:
        sim = build_simulation(scenario)
        out = None
        if "bag" in outputs:
            if case_dir is None:
                raise ValueError("outputs 'bag' needs a case folder")
            out = Path(case_dir)
            if out.exists():
                shutil.rmtree(out)          # a half-written folder of a killed run
            out.mkdir(parents=True)
        result = run_simulation(sim, out, progress=False)
        summary = result.summary
        res["summary"] = summary
        if summary.get("complete"):
            res["status"] = "done"
        else:
            res["error"] = summary.get("error") or "the run did not complete"
            res["error_kind"] = "case"
        if "histories" in outputs:
            res["histories"] = {k: np.asarray(v) for k, v in result.histories.items()}
        elif "sampled" in outputs:
            res["histories"] = sampled_histories(result.histories, sim.solver.coarse_step_s)
    except Exception as exc:                    # the case fails alone; the sweep goes on
        res["error"] = f"{type(exc).__name__}: {exc}"
        res["error_kind"] = "case"
        res["traceback"] = traceback.format_exc()
    res["finished_utc"] = _utc()
    res["wall_time_s"] = time.perf_counter() - t0
    res["cpu_time_s"] = time.process_time() - c0
    return res


def _executing_keys(dask_worker=None) -> list:
    """Keys of the tasks executing on a worker right now (run through Client.run)."""
    try:
        return [str(ts.key) for ts in dask_worker.state.executing]
    except Exception:
        return []


def default_worker_count() -> int:
    """CPUs this process may use (the machine's size for a local cluster)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None, dashboard: bool = False,
                memory_limit: str = "auto"):
    """A distributed.Client: to ``scheduler`` if given, else to a new LocalCluster.

    LocalCluster: ``workers`` processes (default: the CPUs available), 1 thread each, all bound
    to 127.0.0.1; dashboard on 127.0.0.1:8787 only with ``dashboard``. Closed on exit.
    """
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="30s")
        except (OSError, TimeoutError) as exc:
            raise SchedulerUnreachable(f"could not reach the Dask scheduler {scheduler!r}: {exc}") from None
        try:
            yield client
        finally:
            client.close()
        return
    n = workers or default_worker_count()
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                           scheduler_port=0, dashboard_address="127.0.0.1:8787" if dashboard else None,
                           memory_limit=memory_limit, silence_logs=logging.ERROR)
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def _fmt_duration(seconds: float | None) -> str:
    if seconds is None or not np.isfinite(seconds):
        return "?"
    s = int(round(seconds))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class SchedulerUnreachable(OSError):
    """The Dask scheduler given by address did not answer."""


class SweepInterrupted(Exception):
    """SIGINT or SIGTERM: the sweep stopped; finished cases are stored."""


@dataclass
class SweepOutcome:
    """What a run of one or more sweeps did (counts of cases)."""

    total: int = 0
    skipped: int = 0
    done: int = 0
    failed: int = 0
    ran: list = field(default_factory=list)          # (sweep name, case_id) run this time
    wall_time_s: float = 0.0
    workers: int = 0
    interrupted: bool = False

    @property
    def ok(self) -> bool:
        return not self.interrupted and self.failed == 0


class SweepRunner:
    """Runs the unfinished cases of several sweeps; one store per sweep.

    ``retry_failed``: also run cases whose record says they failed on their own ("case"
    errors); records of infrastructure failures ("worker") are always retried.
    ``log``: where progress lines go (None: silent); ``tick_s``: progress period (s).
    """

    def __init__(self, sweeps: list, retry_failed: bool = False, log=sys.stderr, tick_s: float = 5.0):
        self.sweeps = list(sweeps)
        self.stores = {s.name: ResultStore(s) for s in self.sweeps}
        if len(self.stores) != len(self.sweeps):
            raise ValueError("sweeps run together need distinct names")
        self.retry_failed = retry_failed
        self.log = log
        self.tick_s = tick_s
        self.records = {}
        self._planned = None

    # ------------------------------------------------------------------ helpers
    def _say(self, text: str) -> None:
        if self.log is not None:
            print(text, file=self.log, flush=True)

    def _finished(self, rec: dict) -> bool:
        if rec.get("status") == "done":
            return True
        return rec.get("status") == "failed" and rec.get("error_kind") == "case" and not self.retry_failed

    def plan(self) -> tuple[list, int]:
        """Prepare the folders and load the records: (pending [(sweep, case)], number skipped)."""
        pending, skipped = [], 0
        for sweep in self.sweeps:
            store = self.stores[sweep.name]
            store.prepare()
            recs = store.load_records(warn=self.log)
            self.records[sweep.name] = recs
            for case in sweep.cases:
                rec = recs.get(case.case_id)
                if rec is not None and self._finished(rec):
                    skipped += 1
                else:
                    pending.append((sweep, case))
            store.write_table(recs)
        self._planned = (pending, skipped)
        return pending, skipped

    def _case_dir(self, sweep: Sweep, case: Case) -> str:
        return str(self.stores[sweep.name].case_dir(case.case_id).resolve())

    def _store_result(self, sweep: Sweep, case: Case, res: dict) -> dict:
        """Write the case's files and record, then the table; return the record."""
        store = self.stores[sweep.name]
        files = {}
        case_dir = store.case_dir(case.case_id)
        histories = res.pop("histories", None)
        if histories is not None:
            case_dir.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(case_dir / HISTORIES_FILE, lambda f: np.savez_compressed(f, **histories))
            files["histories"] = f"cases/{case.case_id}/{HISTORIES_FILE}"
        if "bag" in sweep.outputs and res.get("summary") and res["summary"].get("bag"):
            files["bag"] = f"cases/{case.case_id}/bag"
            files["summary"] = f"cases/{case.case_id}/summary.json"
            if "histories" not in files and (case_dir / HISTORIES_FILE).is_file():   # the runner writes it too
                files["histories"] = f"cases/{case.case_id}/{HISTORIES_FILE}"
        record = {
            "record_version": RECORD_VERSION, "sweep": sweep.name, "index": case.index, "case_id": case.case_id,
            "scenario_sha256": case.scenario_sha256, "label": case.label, "parameters": case.parameters,
            "status": res["status"], "error": res.get("error"), "error_kind": res.get("error_kind"),
            "traceback": res.get("traceback"), "summary": res.get("summary"),
            "output_dir": f"cases/{case.case_id}" if files else None, "files": files,
            "worker": res.get("worker"), "host": res.get("host"), "pid": res.get("pid"),
            "started_utc": res.get("started_utc"), "finished_utc": res.get("finished_utc"),
            "wall_time_s": res.get("wall_time_s"), "cpu_time_s": res.get("cpu_time_s"), "scenario": case.scenario,
        }
        store.write_record(record)
        self.records[sweep.name][case.case_id] = record
        store.write_table(self.records[sweep.name])
        return record

    def _progress(self, outcome: SweepOutcome, running, remaining: int, t0: float, final: bool = False) -> None:
        elapsed = time.perf_counter() - t0
        finished_now = outcome.done + outcome.failed
        eta = remaining * elapsed / finished_now if finished_now else None
        run_txt = "?" if running is None else str(running)
        name = self.sweeps[0].name if len(self.sweeps) == 1 else f"{len(self.sweeps)} sweeps"
        self._say(f"[{name}] {outcome.skipped + finished_now}/{outcome.total} finished "
                  f"({outcome.done} done, {outcome.failed} failed, {outcome.skipped} skipped), "
                  f"{run_txt} running, {remaining} to go; elapsed {_fmt_duration(elapsed)}"
                  + ("" if final else f", ETA {_fmt_duration(eta) if remaining else '0:00'}"))

    # ------------------------------------------------------------------ running
    def run_serial(self) -> SweepOutcome:
        """Run the pending cases one after another in this process (no Dask)."""
        return self._run(None)

    def run_dask(self, client) -> SweepOutcome:
        """Run the pending cases on the Dask cluster behind ``client``."""
        return self._run(client)

    def _run(self, client) -> SweepOutcome:
        t0 = time.perf_counter()
        pending, skipped = self._planned if self._planned is not None else self.plan()
        self._planned = None
        outcome = SweepOutcome(total=skipped + len(pending), skipped=skipped)
        if client is not None:
            outcome.workers = len(client.scheduler_info(n_workers=-1).get("workers", {})) \
                if _accepts_n_workers(client) else len(client.scheduler_info().get("workers", {}))
        else:
            outcome.workers = 1
        for sweep in self.sweeps:
            n_sw = sum(1 for s, _ in pending if s is sweep)
            self._say(f"sweep {sweep.name}: {len(sweep.cases)} cases, {len(sweep.cases) - n_sw} finished earlier "
                      f"(skipped), {n_sw} to run; results in {self.stores[sweep.name].root}")
        if not pending:
            outcome.wall_time_s = time.perf_counter() - t0
            return outcome
        where = "in this process" if client is None else f"on {outcome.workers} Dask worker(s)"
        self._say(f"running {len(pending)} case(s) {where}")

        stop = {"signal": None}

        def on_signal(signum, _frame):
            stop["signal"] = signum
            raise SweepInterrupted(signal.Signals(signum).name)

        previous = {}
        if _in_main_thread():
            previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        futures = {}
        try:
            if client is None:
                for i, (sweep, case) in enumerate(pending):
                    self._progress(outcome, 1, len(pending) - i, t0)
                    res = run_case(case.scenario, self._case_dir(sweep, case), sweep.outputs)
                    self._account(outcome, sweep, case, res)
            else:
                futures = self._submit(client, pending)
                self._drain(client, futures, outcome, t0)
        except (SweepInterrupted, KeyboardInterrupt):
            outcome.interrupted = True
            self._say("interrupted: cancelling the running cases; finished cases are stored")
            if futures:
                with contextlib.suppress(Exception):
                    client.cancel(list(futures))
        finally:
            for s, h in previous.items():
                signal.signal(s, h)
        outcome.wall_time_s = time.perf_counter() - t0
        remaining = outcome.total - outcome.skipped - outcome.done - outcome.failed
        self._progress(outcome, 0, remaining, t0, final=True)
        return outcome

    def _submit(self, client, pending) -> dict:
        futures = {}
        for sweep, case in pending:
            key = f"ttbi-case-{sweep.name}-{case.case_id}"
            fut = client.submit(run_case, case.scenario, self._case_dir(sweep, case), sweep.outputs,
                                key=key, pure=False, retries=0)
            futures[fut] = (sweep, case)
        return futures

    def _drain(self, client, futures: dict, outcome: SweepOutcome, t0: float) -> None:
        from distributed import wait

        waiting = set(futures)
        last = 0.0
        while waiting:
            try:
                done, _ = wait(list(waiting), timeout=self.tick_s, return_when="FIRST_COMPLETED")
            except TimeoutError:
                done = set()
            for fut in done:
                waiting.discard(fut)
                sweep, case = futures[fut]
                try:
                    res = fut.result()
                except Exception as exc:          # the infrastructure failed (worker died, ...)
                    res = {"status": "failed", "summary": None, "error": f"{type(exc).__name__}: {exc}",
                           "error_kind": "worker", "traceback": traceback.format_exc(),
                           "finished_utc": _utc()}
                fut.release()
                self._account(outcome, sweep, case, res)
            now = time.perf_counter()
            if waiting and (done or now - last >= self.tick_s):
                last = now
                running = None
                with contextlib.suppress(Exception):
                    running = sum(len(v) for v in client.run(_executing_keys).values())
                self._progress(outcome, running, len(waiting), t0)

    def _account(self, outcome: SweepOutcome, sweep: Sweep, case: Case, res: dict) -> None:
        rec = self._store_result(sweep, case, res)
        outcome.ran.append((sweep.name, case.case_id))
        if rec["status"] == "done":
            outcome.done += 1
        else:
            outcome.failed += 1
            self._say(f"case {sweep.name}/{case.index} ({case.label}) failed: {rec['error']}")


def _in_main_thread() -> bool:
    import threading
    return threading.current_thread() is threading.main_thread()


def _accepts_n_workers(client) -> bool:
    import inspect
    try:
        return "n_workers" in inspect.signature(client.scheduler_info).parameters
    except (TypeError, ValueError):
        return False
