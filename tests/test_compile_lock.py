"""beamfem._compile_lock: two processes starting together on a cold cache compile a kernel once.

Two fresh interpreters import a generated module whose kernel takes about a second to compile
(a long chain of arithmetic), wait for a common start signal, and call it.  numba's dispatcher
statistics say whether each one compiled (a cache miss) or loaded the other's entry (a hit).
Without the lock both compile (the control, which shows that the calls overlap); with it, one
compiles and the other loads.
"""
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytest.importorskip("fcntl")

CHILD = r'''
import json, os, sys, time
sys.path.insert(0, sys.argv[1])
if sys.argv[2] == "lock":
    from beamfem import _compile_lock
    _compile_lock.install()
import slowkernel
while not os.path.exists(sys.argv[3]):
    time.sleep(0.001)
slowkernel.f(1.0)
s = slowkernel.f.stats
print(json.dumps({"hits": sum(s.cache_hits.values()), "misses": sum(s.cache_misses.values())}))
'''


def _kernel_source(n=150):
    body = "\n".join(f"    x = x * 1.0000001 + {i}.0 / (x + {i + 1}.0)" for i in range(n))
    return f"from numba import njit\n\n@njit(cache=True)\ndef f(x):\n{body}\n    return x\n"


def _race(tmp_path, mode):
    src = tmp_path / mode
    src.mkdir()
    (src / "slowkernel.py").write_text(_kernel_source())
    go = tmp_path / f"go_{mode}"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / f"cache_{mode}"), "PYTHONPATH": str(ROOT)}
    kids = [subprocess.Popen([sys.executable, "-c", CHILD, str(src), mode, str(go)], env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    time.sleep(3.0)  # both imported and waiting
    go.write_text("")
    out = []
    for k in kids:
        stdout, stderr = k.communicate(timeout=300)
        assert k.returncode == 0, stderr
        out.append(json.loads(stdout.strip().splitlines()[-1]))
    return sorted((o["misses"], o["hits"]) for o in out)


def test_two_cold_processes_compile_the_kernel_once(tmp_path):
    assert _race(tmp_path, "lock") == [(0, 1), (1, 0)]


def test_without_the_lock_both_compile(tmp_path):
    """The control: the two calls overlap, so that the first test could fail."""
    assert _race(tmp_path, "nolock") == [(1, 0), (1, 0)]


def test_a_kernel_without_a_disk_cache_compiles_unlocked():
    from numba import njit
    from beamfem import _compile_lock
    was = _compile_lock.installed()
    _compile_lock.install()
    try:
        g = njit(lambda x: x + 1)
        assert _compile_lock._lock_path(g) is None and g(1) == 2
    finally:
        if not was:
            _compile_lock.uninstall()
