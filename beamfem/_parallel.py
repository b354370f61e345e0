"""Loops over elements, linkers or nodes written once with ``prange`` and compiled twice.

``@twins(n_min)`` turns a plain Python function whose loop uses ``numba.prange`` into a
``Twins``: ``.serial`` is the function compiled with ``njit(cache=True)`` (numba types ``prange``
as ``range`` when ``parallel`` is off), ``.parallel`` the same function compiled with
``njit(cache=True, parallel=True)``, and ``.pick(n)`` chooses between them (``threaded``).  Each
item of such a loop is computed alone, so both forms give the same numbers bit for bit
(tests/test_parallel_kernels.py).

Each form is compiled from its own copy of the function, named ``<qualname>.serial`` and
``<qualname>.parallel``: numba names a kernel's cache index after the function's qualname and
first line, and its index key holds the signature and the CPU but not the ``parallel`` option
(numba issue #6845), so two dispatchers of one function would overwrite each other's cache
entries.  The names are also how ``pipelines/kernel_manifest.json`` lists the forms
(``module:_evaluate.serial`` resolves through ``getattr``).

The loop index of a parallel ``prange`` is unsigned (uint64); a loop body that calls a per-item
kernel passes ``np.int64(i)``, so that both forms call that kernel with one signature (one
compilation).
"""
import types

import numba
from numba import njit


def threaded(n, n_min):
    """True if a loop over n items takes its parallel form: n >= n_min and more than one numba
    thread (on one thread the serial form gives the same numbers, and a process that never runs
    threaded, like a campaign worker, never compiles the parallel form)."""
    return n >= n_min and numba.get_num_threads() > 1


def _copy(f, form):
    """A new function object with f's code and globals, named ``<f's qualname>.<form>``."""
    g = types.FunctionType(f.__code__, f.__globals__, f.__name__, f.__defaults__, f.__closure__)
    g.__qualname__ = f"{f.__qualname__}.{form}"
    g.__doc__ = f.__doc__
    return g


class Twins:
    """The serial and the parallel compiled forms of one ``prange`` loop, and the choice."""

    def __init__(self, f, n_min):
        self.n_min = n_min
        self.serial = njit(cache=True)(_copy(f, "serial"))
        self.parallel = njit(cache=True, parallel=True)(_copy(f, "parallel"))
        self.__module__ = f.__module__
        self.__name__ = f.__name__
        self.__qualname__ = f.__qualname__
        self.__doc__ = f.__doc__

    @property
    def dispatchers(self):
        return (self.serial, self.parallel)

    def pick(self, n):
        """The form a loop over n items runs: ``parallel`` if ``threaded(n, n_min)``."""
        return self.parallel if threaded(n, self.n_min) else self.serial

    def __repr__(self):
        return f"<Twins {self.__module__}.{self.__qualname__} (parallel from {self.n_min} items)>"


def twins(n_min):
    """Decorator: ``Twins(f, n_min)``; the loop runs on the threads from n_min items on."""
    def wrap(f):
        return Twins(f, n_min)
    return wrap
