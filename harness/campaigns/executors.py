"""Where a campaign's runs execute: this process, local worker processes, or a Dask cluster.

Every executor runs the same function, :func:`run_one` (or, for the linear
figures of a campaign's gain sets, the function it is given), so the numbers
do not depend on where a run flew. Local workers stop when the campaign does:
an interrupt kills them at once (their unfinished runs are redone on
resume), and a worker whose parent has died exits by itself.
"""

import contextlib
import os
import re
import socket
import sys
import threading
import time
import uuid

from harness.config.schema import ConfigError, Problem

# How long a cluster may take to answer before the address counts as wrong.
CONNECT_TIMEOUT_S = 5.0
HANDSHAKE_TIMEOUT_S = 8.0
PARENT_POLL_S = 0.5
IN_FLIGHT_PER_WORKER = 4


class CampaignAborted(Exception):
    """The machinery under a campaign broke (a worker process died, the cluster went away)."""


def run_one(base: str, mode: str, overrides: tuple[str, ...], check_step: bool = False, aircraft_path: tuple[str, ...] = ()) -> dict:
    """Fly one run (and with ``check_step`` again at twice its rates), its aircraft found with
    ``aircraft_path`` (``--aircraft-path``); never raises for a bad run: its row says what went wrong."""
    from harness.campaigns.rows import headline_row
    from harness.config.scenario import load_scenario
    from harness.flight import check_step as step_check
    from harness.flight import fly, prepare_run

    try:
        setup = prepare_run(load_scenario(base, overrides, aircraft_path), mode, base, overrides)
        summary = fly(setup)
        row = headline_row(summary)
        if check_step:
            row["step"] = step_check(setup, summary).brief()
        return row
    except ConfigError as exc:
        return {"status": "error", "error": "; ".join(exc.render().splitlines())}
    except Exception as exc:  # noqa: BLE001 - one broken run must not stop a campaign
        return {"status": "error", "error": f"{type(exc).__name__}: {exc}"}


def _worker_start(parent_pid: int):
    """In each local worker: leave interrupts to the parent, and exit if the parent dies."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole process group; the parent decides

    def watch():
        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent_pid:  # re-parented: the campaign's process is gone
                os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


class LocalExecutor:
    """``workers`` processes on this machine (1: in this process)."""

    def __init__(self, workers: int):
        if workers < 1:
            raise ConfigError("--workers", [Problem("", workers, "a number of processes >= 1")])
        self.workers = workers
        self._pool = None  # kept between run() calls inside session()
        self._keep = False

    @contextlib.contextmanager
    def session(self):
        """One pool of workers for every run() inside the block (a search's generations, each a
        batch): started once, not once per batch; stopped when the block ends."""
        self._keep = True
        try:
            yield self
        finally:
            self._keep = False
            pool, self._pool = self._pool, None
            if pool is not None:
                pool.shutdown(wait=True)

    def run(self, tasks, fn=run_one):
        """Yield ``(spec, fn(*args))`` as tasks finish; ``tasks`` is an iterable of (spec, args)."""
        if self.workers == 1:
            for spec, args in tasks:
                yield spec, fn(*args)
            return
        import concurrent.futures
        import multiprocessing
        from concurrent.futures.process import BrokenProcessPool

        context = multiprocessing.get_context("spawn")  # no JSBSim state crosses a fork
        pool = self._pool or concurrent.futures.ProcessPoolExecutor(self.workers, mp_context=context, initializer=_worker_start, initargs=(os.getpid(),))
        if self._keep:
            self._pool = pool
        tasks = iter(tasks)
        pending = {}  # a few runs per worker in flight: a campaign's tasks are made as they are needed
        finished = 0
        try:
            while True:
                for spec, args in tasks:
                    pending[pool.submit(fn, *args)] = spec
                    if len(pending) >= IN_FLIGHT_PER_WORKER * self.workers:
                        break
                if not pending:
                    break
                done, _ = concurrent.futures.wait(pending, return_when=concurrent.futures.FIRST_COMPLETED)
                for future in done:
                    spec = pending.pop(future)
                    try:
                        row = future.result()
                    except BrokenProcessPool as exc:
                        raise CampaignAborted(f"a worker process died ({exc}){_unguarded_main_hint(finished)}") from None
                    finished += 1
                    yield spec, row
        except BaseException:
            self._pool = None
            _stop(pool)
            raise
        if not self._keep:
            pool.shutdown(wait=True)


_MAIN_GUARD = re.compile(r"""^\s*if\s+__name__\s*==\s*["']__main__["']\s*:""", re.MULTILINE)


def _unguarded_main_hint(finished: int) -> str:
    """Why a pool broke before any task finished, when the likely cause shows: each worker (spawned,
    not forked) imports the main script, so a script without an ``if __name__ == "__main__":`` guard
    starts its campaign again in every worker, which multiprocessing refuses there."""
    script = getattr(sys.modules.get("__main__"), "__file__", None)
    if finished or not script:
        return ""
    try:
        with open(script, encoding="utf-8", errors="replace") as fh:
            source = fh.read()
    except OSError:
        return ""
    if _MAIN_GUARD.search(source):
        return ""
    return (f'; {script} has no `if __name__ == "__main__":` guard: each worker process imports it when it starts '
            "and so starts the campaign again, which fails; put the code that starts the campaign under that guard")


def _stop(pool):
    """Stop a process pool now: cancel what has not started and kill the workers running."""
    processes = list(getattr(pool, "_processes", {}).values())  # the pool has no public way to kill them
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.kill()
    for process in processes:
        process.join(timeout=5)


_ADDRESS = re.compile(r"(?:(?P<scheme>[a-z]+)://)?(?P<host>\[[0-9a-fA-F:]+\]|[A-Za-z0-9_.-]+):(?P<port>[0-9]{1,5})/?")


def parse_scheduler(address: str) -> tuple[str, str, int]:
    """(scheme, host, port) of a Dask scheduler address, or ConfigError saying what one looks like."""
    m = _ADDRESS.fullmatch(address.strip())
    expected = "a Dask scheduler address such as tcp://10.0.0.1:8786 (schemes tcp and tls)"
    if not m or not 0 < int(m["port"]) < 65536:
        raise ConfigError("--scheduler", [Problem("", address, expected)])
    scheme = m["scheme"] or "tcp"
    if scheme not in ("tcp", "tls"):
        raise ConfigError("--scheduler", [Problem("", address, f"{expected}; {scheme}:// needs transports this installation does not carry")])
    return scheme, m["host"].strip("[]"), int(m["port"])


class DaskExecutor:
    """A Dask ``distributed`` cluster at ``address``: the same function on its workers.

    The address is checked before anything runs, within a bounded time: its
    form, that something listens there, and that it answers as a scheduler."""

    def __init__(self, address: str):
        scheme, host, port = parse_scheduler(address)
        try:
            from distributed import Client
        except ImportError:
            raise ConfigError("--scheduler", [Problem("", address, 'the dask "distributed" package: pip install -e ".[cluster]"')]) from None
        try:
            socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S).close()
        except OSError as exc:
            raise ConfigError("--scheduler", [Problem("", address, f"a reachable Dask scheduler (nothing answered within {CONNECT_TIMEOUT_S:g} s: {exc})")]) from None
        self.address, self._url = address, f"{scheme}://{host}:{port}"
        self._keep = False  # inside session(): the connection stays open between run() calls
        self.client = self._connect()

    def _connect(self):
        from distributed import Client

        outcome = {}

        def connect():
            try:
                outcome["client"] = Client(self._url, timeout=f"{HANDSHAKE_TIMEOUT_S:g}s")
            except BaseException as exc:  # noqa: BLE001 - whatever it is, the address is not a usable scheduler
                outcome["error"] = exc

        thread = threading.Thread(target=connect, name="dask-connect", daemon=True)
        thread.start()
        thread.join(HANDSHAKE_TIMEOUT_S + 2.0)
        if "client" not in outcome:
            why = outcome.get("error")
            detail = f"{type(why).__name__}: {why}" if why is not None else f"no handshake within {HANDSHAKE_TIMEOUT_S + 2:g} s"
            raise ConfigError("--scheduler", [Problem("", self.address, f"a Dask scheduler (something listens there, but it did not answer as one: {detail})")])
        return outcome["client"]

    def run(self, tasks, fn=run_one):
        from distributed import as_completed

        if self.client is None:  # a campaign's second pass (its runs after its gain sets' linear figures)
            self.client = self._connect()
        tag = uuid.uuid4().hex[:8]  # task keys unique to this campaign pass on a shared cluster
        futures = {self.client.submit(fn, *args, pure=False, key=f"{fn.__name__}-{getattr(spec, 'index', spec)}-{tag}"): spec for spec, args in tasks}
        try:
            for future in as_completed(futures):
                try:
                    row = future.result()
                except Exception as exc:  # noqa: BLE001 - run_one itself never raises: this is the cluster
                    raise CampaignAborted(f"the Dask cluster failed a run: {type(exc).__name__}: {exc}") from None
                yield futures[future], row
        finally:
            self.client.cancel(list(futures))
            if not self._keep:
                self.client.close()
                self.client = None

    @contextlib.contextmanager
    def session(self):
        """One connection for every run() inside the block (a search's batches), closed when it ends."""
        self._keep = True
        try:
            yield self
        finally:
            self._keep = False
            if self.client is not None:
                self.client.close()
                self.client = None


def executor_for(workers: int, scheduler: str | None):
    """The executor the command line asks for; a bad address or worker count is bad input."""
    if scheduler is not None:
        return DaskExecutor(scheduler)
    return LocalExecutor(workers)

