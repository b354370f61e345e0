"""The numba kernel cache: is it cold, and filling it once (``netforce warmup``).

Every kernel is compiled with ``cache=True``: the first run on a fresh install compiles each one
on its first call and stores it (``__pycache__`` beside the source, or ``NUMBA_CACHE_DIR``); later
runs load it.  ``cache_is_cold`` tells whether this run will compile; ``warm`` compiles
them all in this process by running a small scene through every stage (assembly, static and
damped equilibration, a static and a dynamic pull) in a temporary directory, so that workers
started afterwards (a campaign's) load instead of each compiling the same kernels.
"""
import importlib
import os
import pkgutil
import sys
import tempfile
import time
from pathlib import Path

# a few seconds of every stage, with the kernels (and argument types) of a real run: thermal
# noise, linker kinetics with the paper's binding rule, crosslink beams, refinement, pruning
WARMUP_SCENE = {"name": "warmup", "seed": 3, "box": [3.0, 3.0, 3.0],
                "filaments": {"count": 23, "length": 4.0, "elements": 4},
                "linkers": {"count": 270, "free_binding": "sphere"},
                "assemble": {"time": 0.3, "dt": 0.01, "checkpoint_every": 100},
                "equilibrate": {"refine": 1, "crosslink_nodes": True},
                "pull": {"levels": [1.0, 2.0], "directions": ["+t"]}}
PACKAGES = ("beamfem", "pipelines")


def kernels():
    """Every numba dispatcher defined in the project's packages (imports them all), both forms of
    each ``beamfem._parallel.Twins`` included."""
    from numba.core.dispatcher import Dispatcher

    from beamfem._parallel import Twins
    out = []
    for pkg in PACKAGES:
        root = importlib.import_module(pkg)
        for info in pkgutil.walk_packages(root.__path__, pkg + "."):
            mod = importlib.import_module(info.name)
            for v in vars(mod).values():
                if isinstance(v, (Dispatcher, Twins)) and v.__module__ == info.name:
                    out += v.dispatchers if isinstance(v, Twins) else [v]
    return out


# kernels every stage calls from Python: their cache index tells a cold cache from a warm one
# (kernels of other commands, threaded variants and inner kernels may be missing from a warm one)
SENTINELS = (("beamfem.elements._hsr_kernels", "residual"), ("beamfem.model", "_increment_kernel"),
             ("beamfem.elements._link_kernels", "link_forces"), ("beamfem._sparse_kernels", "residual"))
# the CPU time a first run spends compiling (one thread), for the announcement: cold against warm
# runs of the warm-up and of `netforce assemble configs/tiny.yaml` in docs/benchmarks.md, section 12
EXPECTED_COMPILE_S = 90.0


def _index_exists(d):
    from beamfem._compile_lock import index_path
    index = index_path(d)
    return index is None or Path(index).exists()


def cache_is_cold():
    """True if a kernel every stage needs has never been compiled into this cache."""
    return not all(_index_exists(getattr(importlib.import_module(m), f)) for m, f in SENTINELS)


def uncached_kernels():
    """All the project's cached kernels without a cache index (of any command)."""
    return [d for d in kernels() if not _index_exists(d)]


def announce(progress=True):
    """One stderr line if this run will compile the kernels; True if so."""
    cold = cache_is_cold()
    if cold and progress:
        print(f"compiling numba kernels (first run only: ~{EXPECTED_COMPILE_S / 60:.0f} CPU-min, longer on a busy "
              "machine; `netforce warmup` does it ahead)", file=sys.stderr, flush=True)
    return cold


def warm(progress=True, report=0, threads=1, jobs=None):
    """Compile every kernel a run on ``threads`` numba threads uses (cached for later processes):
    with one thread, the default of a campaign's workers, only the serial forms of the threaded
    loops (``beamfem._parallel.threaded``).  Returns (seconds, top) where ``top``
    lists the ``report`` slowest compilations in this process as (seconds, kernel name).

    ``jobs`` (default ``default_jobs()``: 2 on a machine with an idle core): with 2, a child process compiles
    the entry points of ``pipelines.kernel_manifest`` from the end of the list while this one
    runs the scene from its start, each kernel compiled once under its file lock."""
    import numba
    from numba.core import event

    from pipelines.assemble import assemble
    from pipelines.equilibrate import equilibrate
    from pipelines.pull import pull
    timings = {}

    class Timer(event.Listener):
        def on_start(self, ev):
            timings.setdefault(ev.data["dispatcher"].py_func.__qualname__, []).append(time.perf_counter())

        def on_end(self, ev):
            t = timings[ev.data["dispatcher"].py_func.__qualname__]
            t[-1] = time.perf_counter() - t[-1]

    from pipelines import checkpoint
    t0 = time.perf_counter()
    # the warm-up's files go with its temporary directory: an interrupt later in this process must
    # not name them as its checkpoints
    written_before = checkpoint.last_written, checkpoint.resumed_from
    helper = _start_helper(jobs)
    listener = Timer()
    event.register("numba:compile", listener)
    threads_before = numba.get_num_threads()
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    try:
        with tempfile.TemporaryDirectory() as d:
            for k, method in enumerate(("static", "damped")):
                run = Path(d) / f"r{k}"
                cfg = {**WARMUP_SCENE, "equilibrate": {**WARMUP_SCENE["equilibrate"], "method": method,
                                                       "time": 0.02}}
                assemble(cfg, run, progress=False)
                equilibrate(run, progress=False)
                pull(run, "all", {"pull": {"mode": "static" if k == 0 else "dynamic", "ramp_time": 0.02}},
                     progress=False)
                if progress:
                    print(f"\rwarmup: {k + 1}/2 runs, {time.perf_counter() - t0:.0f} s", end="", file=sys.stderr,
                          flush=True)
    except BaseException:
        if helper is not None:  # interrupted: the child must not outlive this process
            helper.kill()
        raise
    finally:
        checkpoint.last_written, checkpoint.resumed_from = written_before
        numba.set_num_threads(threads_before)
        event.unregister("numba:compile", listener)
        _join_helper(helper, progress)
        if progress:
            print(file=sys.stderr)
    top = sorted(((sum(v), k) for k, v in timings.items()), reverse=True)[:report]
    return time.perf_counter() - t0, top


def default_jobs():
    """2 if the machine has two cores and one of them is idle (1-minute load average at most the
    cores less one), else 1: two compiling processes on one free core are slower than one
    (docs/benchmarks.md, section 12)."""
    cores = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):  # no load average (Windows): take the machine as idle
        load = 0.0
    return 2 if cores >= 2 and load <= cores - 1 else 1


def _start_helper(jobs):
    """The child compiling the manifest backwards (``None`` if one process is asked or there is no
    manifest): it and this process compile each kernel once, under ``beamfem._compile_lock``."""
    import subprocess
    from beamfem import _compile_lock
    from pipelines import kernel_manifest
    jobs = default_jobs() if jobs is None else jobs
    if jobs < 2 or not kernel_manifest.MANIFEST.exists() or not _compile_lock.install():
        return None
    return subprocess.Popen([sys.executable, "-m", "pipelines.kernel_manifest", "--reverse"],
                            cwd=Path(kernel_manifest.__file__).resolve().parents[1],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _join_helper(helper, progress):
    if helper is None:
        return
    _, err = helper.communicate()
    if helper.returncode != 0 and progress:  # not fatal: this process compiled what the child did not
        last = (err or "").strip().splitlines()[-1:] or ["no message"]
        print(f"warmup: the compiling child process failed ({last[0]}); compiled in one process instead",
              file=sys.stderr, flush=True)
