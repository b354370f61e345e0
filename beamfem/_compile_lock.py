"""One compilation of a cached numba kernel across processes: a file lock per kernel.

Two processes that start on a cold cache at once (a campaign's two workers, pytest-xdist's
workers, the two halves of ``netforce warmup``) would each compile every kernel they call and
store the same cache entry twice.  With ``install()``, ``Dispatcher.compile`` of a kernel
declared with ``cache=True`` holds an exclusive ``flock`` on ``<its cache index>.lock`` while it
looks in the cache, compiles and stores: the second process waits for the first and then loads
the entry the first one stored instead of compiling it again.

No deadlock: a process holding kernel A's lock waits only for the locks of kernels that A calls
(the callees are compiled while A is typed), and the kernels' call graph has no cycles; a lock
this process already holds (a kernel compiled for a second signature while its first is typed)
is not taken again; numba's process-wide compiler lock is taken before the file lock, so that two
threads of one process never hold file locks at once.  Where ``fcntl`` is missing (Windows) nothing is locked.
"""
import os

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no locking, compilation as numba does it
    fcntl = None

_held = set()  # lock files this process holds (one thread at a time: the compiler lock)
_installed = None


def index_path(dispatcher):
    """The path of the kernel's numba cache index, or None for a kernel without a disk cache."""
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    return getattr(cache_file, "_index_path", None)


def _lock_path(dispatcher):
    """The lock file beside the kernel's cache index, or None for a kernel without a disk cache."""
    index = index_path(dispatcher)
    return None if index is None else index + ".lock"


def _locked(compile_):
    from numba.core.compiler_lock import global_compiler_lock

    def compile(self, sig):
        with global_compiler_lock:  # numba's own lock first, as compile_ takes it: no lock-order cycle
            return _compile_under_file_lock(compile_, self, sig)
    compile.__wrapped__ = compile_
    return compile


def _compile_under_file_lock(compile_, self, sig):
    path = _lock_path(self)
    if path is None or path in _held or fcntl is None:
        return compile_(self, sig)
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError:  # a read-only cache folder: numba falls back to its own behaviour
        return compile_(self, sig)
    _held.add(path)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        return compile_(self, sig)
    finally:
        _held.discard(path)
        os.close(fd)  # releases the flock


def install():
    """Make every cached numba kernel of this process compile under its file lock (idempotent)."""
    global _installed
    from numba.core.dispatcher import Dispatcher
    if _installed is None:
        _installed = Dispatcher.compile
        Dispatcher.compile = _locked(_installed)
    return True


def installed():
    """True if ``install()`` is in effect."""
    return _installed is not None


def uninstall():
    """Restore numba's own ``Dispatcher.compile`` (for tests)."""
    global _installed
    from numba.core.dispatcher import Dispatcher
    if _installed is not None:
        Dispatcher.compile = _installed
        _installed = None
