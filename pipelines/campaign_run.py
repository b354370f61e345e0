"""Running a campaign's task graph (``pipelines.tasks``) on a backend, with one progress display.

The coordinator (``execute``) is the same for every backend: it submits each task whose inputs are
done, at most ``backend.capacity()`` at a time (so submitted = running), collects results as they
finish, never runs a task whose input failed, and shows tasks done, running, failed and an ETA
(weighted by ``Task.weight``).  A backend only submits ``tasks.run_task`` calls and waits for them:

* ``LocalBackend(jobs, threads)``: joblib's process-based loky executor, ``jobs`` workers started
  with ``threads`` numba/OpenMP/MKL/OpenBLAS threads each (environment variables of the workers);
* ``DaskBackend(scheduler, out, threads)``: a ``dask.distributed`` client of a running scheduler
  (its address, a scheduler file ``*.json`` written by ``dask scheduler --scheduler-file``, or a
  ``Client``); the workers must see the campaign folder under the same path (a task on a worker
  that does not refuses to run: ``tasks.run_task``).  Workers may join and leave at any time.  The
  scheduler runs again a task whose worker was lost (``distributed.scheduler.allowed-failures``
  times, 3 by default); the task's atomic, idempotent writes make that safe.

``run_task`` limits the threads in the task itself too (``tasks.limit_threads``), whatever started
the worker.
"""
import concurrent.futures
import os
import sys
import time as _time

from pipelines.config import ConfigError
from pipelines.tasks import is_done, run_task

POLL_S = 1.0  # longest wait for a result between two refreshes of the display
THREAD_VARS = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


class LocalBackend:
    name = "local"

    def __init__(self, jobs, threads=1):
        from joblib.externals.loky import get_reusable_executor
        self.jobs, self.threads = jobs, threads
        self.pool = get_reusable_executor(max_workers=jobs, env={v: str(threads) for v in THREAD_VARS})

    def capacity(self):
        return self.jobs

    def submit(self, task):
        return self.pool.submit(run_task, task, self.threads)

    def wait(self, futures, timeout):
        done, _ = concurrent.futures.wait(futures, timeout=timeout, return_when="FIRST_COMPLETED")
        return done

    def result(self, future, task):
        return future.result()

    def close(self, abort=False):
        """``abort`` (an interrupt): kill the workers and their running tasks, whose stages resume
        from their checkpoints; otherwise keep the reusable pool for the next campaign."""
        if abort:
            self.pool.shutdown(wait=False, kill_workers=True)


class DaskBackend:
    name = "dask"

    def __init__(self, scheduler, threads=1, connect_timeout=30):
        try:
            from distributed import Client
        except ImportError:
            raise ConfigError("--backend dask needs dask.distributed (pip install 'netforce[cluster]')") from None
        self.threads = threads
        self.own = not isinstance(scheduler, Client)
        where = {"scheduler_file": scheduler} if str(scheduler).endswith(".json") else {"address": scheduler}
        try:
            self.client = Client(**where, timeout=connect_timeout) if self.own else scheduler
        except (OSError, TimeoutError, ValueError) as err:
            raise ConfigError(f"--scheduler {scheduler!r}: cannot connect ({err})") from None

    def capacity(self):
        return max(1, sum(self.client.nthreads().values()))

    def submit(self, task):
        return self.client.submit(run_task, task, self.threads, pure=False, key=f"{task.id}-{os.urandom(4).hex()}")

    def wait(self, futures, timeout):
        from distributed import wait
        try:
            return wait(futures, timeout=timeout, return_when="FIRST_COMPLETED").done
        except TimeoutError:
            return set()

    def result(self, future, task):
        from distributed import KilledWorker
        try:
            return future.result(timeout=POLL_S * 60)
        except KilledWorker as err:  # lost with its worker more times than the scheduler retries
            return ("failed", task.id, float("nan"), 0, f"{task.id}: {err}")

    def close(self, abort=False):
        if self.own:
            self.client.close()


class Progress:
    """One line on stderr: tasks done/total, running, failed, weighted fraction, wall and ETA."""

    def __init__(self, tasks, enabled=True):
        self.total_w = sum(t.weight for t in tasks) or 1.0
        self.n, self.enabled = len(tasks), enabled
        self.done_w = self.done = self.failed = self.running = 0
        self.last = "starting"
        self.t0 = _time.perf_counter()

    def finished(self, task, ok):
        self.done_w += task.weight
        self.done += ok
        self.failed += not ok

    def show(self, what=None):
        """Refresh the line; ``what``: the latest event (kept until the next one)."""
        self.last = self.last if what is None else what
        if not self.enabled:
            return
        el = _time.perf_counter() - self.t0
        frac = self.done_w / self.total_w
        eta = f"{el * (1 - frac) / frac:.0f}s" if frac > 0 else "?"
        print(f"\rcampaign {self.done}/{self.n} done, {self.running} running, {self.failed} failed, "
              f"{100 * frac:5.1f}% wall {el:.0f}s eta {eta} [{self.last}]   ", end="", file=sys.stderr, flush=True)

    def close(self):
        if self.enabled:
            print(file=sys.stderr)


def execute(tasks, backend, on_result, progress=True, timeout=None):
    """Run every task of ``tasks`` (topological order) that is not done; list of failure messages.

    ``on_result(task, record)`` is called for every finished task; ``timeout`` (s) bounds the
    whole run (ConfigError when exceeded; the tasks finished so far are kept).
    """
    pending = [t for t in tasks if not is_done(t)]
    done = {t.id for t in tasks} - {t.id for t in pending}
    bad, failures, running = set(), [], {}
    bar = Progress(pending, progress)
    t_end = None if timeout is None else _time.monotonic() + timeout
    bar.show()
    while pending or running:
        for t in list(pending):
            if any(n in bad for n in t.needs):
                pending.remove(t)
                bad.add(t.id)
            elif len(running) < backend.capacity() and all(n in done for n in t.needs):
                pending.remove(t)
                running[backend.submit(t)] = t
        bar.running = len(running)
        if not running:
            break
        bar.show()
        for fut in backend.wait(list(running), POLL_S):
            t = running.pop(fut)
            rec = backend.result(fut, t)
            ok = rec[0] != "failed"
            (done if ok else bad).add(t.id)
            failures += [] if ok else [rec[4]]
            bar.finished(t, ok)
            on_result(t, rec)
            bar.running = len(running)
            bar.show(f"{t.id}{'' if ok else ' FAILED'}")
        bar.show()
        if t_end is not None and _time.monotonic() > t_end:
            bar.close()
            raise ConfigError(f"campaign timeout: {timeout:g} s passed with {len(running) + len(pending)} "
                              "task(s) left (rerun to resume)")
    bar.close()
    blocked = len(bad) - len(failures)
    return failures + ([f"{blocked} task(s) not run: an input failed"] if blocked else [])
