"""Running a study's tasks: sequentially in this process, or on Dask distributed (an existing
scheduler, or a LocalCluster of one single-threaded worker process per core).

Dask reschedules the tasks of a worker that dies (a task that kills `allowed-failures`
workers is given up and recorded as failed); `retries` covers a task that raises. Each task
completes by one rename (runner.py), so a task run twice by Dask after a lost worker still
yields one run folder.
"""

import hashlib
import os
import signal
import sys
import threading
import time
import zipfile
from pathlib import Path

from . import runner
from .errors import StudyError

RETRIES = 2
# [s] to reach a --scheduler before giving up.
CONNECT_TIMEOUT_S = 10
# Seconds between progress lines when stderr is not a terminal.
QUIET_PROGRESS_S = 5.0


class Progress:
    """Runs done, failed and remaining on stderr (a bar on a terminal, a line every few
    seconds otherwise)."""

    def __init__(self, total: int, done: int, failed: int):
        self.total, self.done, self.failed = total, done, failed
        self.tty = sys.stderr.isatty()
        self.last = 0.0
        self.show(force=True)

    def add(self, row: dict) -> None:
        self.done += 1
        self.failed += row.get("status") != "completed"
        self.show(force=self.done == self.total)

    def show(self, force: bool = False) -> None:
        width = 30
        fill = int(width * self.done / self.total) if self.total else width
        text = (f"[{'#' * fill}{'.' * (width - fill)}] {self.done - self.failed} done, "
                f"{self.failed} failed, {self.total - self.done} remaining")
        if self.tty:
            sys.stderr.write("\r" + text + ("\n" if self.done == self.total else ""))
            sys.stderr.flush()
        elif force or time.monotonic() - self.last >= QUIET_PROGRESS_S:
            self.last = time.monotonic()
            print(text, file=sys.stderr, flush=True)


def run_sequential(tasks: list[dict], on_done) -> None:
    for t in tasks:
        on_done(t, runner.execute(t))


def _package_zip(tmp_dir: Path) -> Path:
    """This package as a zip, for `Client.upload_file`: workers of a remote cluster need not
    have it installed."""
    pkg = Path(__file__).resolve().parent
    z = tmp_dir / "shoal_study.zip"
    with zipfile.ZipFile(z, "w") as f:
        for p in sorted(pkg.glob("*.py")):
            f.write(p, f"shoal_study/{p.name}")
    return z


def run_dask(tasks: list[dict], on_done, scheduler: str | None, workers: int | None, tmp_dir: Path) -> None:
    """Submits every task and collects them as they complete. KeyboardInterrupt cancels what
    is left (running `shoal` processes of a remote cluster finish into their partial folders)."""
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        n = workers or os.cpu_count() or 1
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address="127.0.0.1:0")
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
        except (OSError, TimeoutError) as e:
            raise StudyError(f"--scheduler {scheduler}: cannot reach the Dask scheduler within "
                             f"{CONNECT_TIMEOUT_S} s: {e}") from None
        client.upload_file(str(_package_zip(tmp_dir)))
    try:
        link = client.dashboard_link if client.scheduler_info().get("services", {}).get("dashboard") else None
        print(f"dask: {client.scheduler.address}, {len(client.scheduler_info()['workers'])} workers, "
              f"dashboard {link or 'off'}", file=sys.stderr, flush=True)
        # Keys name the study folder too: two studies on one scheduler may share run ids.
        where = hashlib.sha256(tasks[0]["runs_dir"].encode()).hexdigest()[:8] if tasks else ""
        futures = {client.submit(runner.execute, t, key=f"shoal-run-{where}-{t['run_id']}", pure=False,
                                 retries=RETRIES): t for t in tasks}
        # Ctrl-C is taken by a handler of the driver's own and acted on between completions,
        # polled every 0.1 s: Python raises KeyboardInterrupt only where the main thread runs
        # Python code, and under load (two busy loops) a SIGINT was lost inside distributed's
        # waits, the study running all 40 runs to the end and exiting 0.
        stop = threading.Event()
        main = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGINT, lambda *_: stop.set()) if main else None
        try:
            ready = as_completed(futures)
            while not ready.is_empty():
                if stop.is_set():
                    raise KeyboardInterrupt
                if not ready.has_ready():
                    stop.wait(0.1)
                    continue
                fut = next(ready)
                t = futures[fut]
                try:
                    row = fut.result()
                except runner.RunInterrupted:
                    continue
                except Exception as e:  # noqa: BLE001  (a lost task is a failed run, not a failed study)
                    row = {"run_id": t["run_id"], "status": "failed",
                           "reason": f"{type(e).__name__}: {e}".replace("\n", " | ")}
                    record_failure(t, row)
                on_done(t, row)
        except KeyboardInterrupt:
            client.cancel(list(futures))
            raise
        finally:
            if main:
                signal.signal(signal.SIGINT, previous)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def record_failure(task: dict, row: dict) -> None:
    """A task that never returned (its workers died) is recorded like a failed run, so that
    the resume does not run it again."""
    final = Path(task["runs_dir"]) / task["run_id"]
    if runner.read_outcome(final) is None:
        final.mkdir(parents=True, exist_ok=True)
        runner.write_atomic(final / runner.OUTCOME, runner.json_text(row))
