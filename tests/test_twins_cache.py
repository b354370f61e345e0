"""beamfem._parallel: a loop written once with prange gives a serial and a parallel compiled form,
each with its own disk-cache index, both stored by a first process and loaded (not compiled) by a
second one; the serial form has no parallel region."""
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

MODULE = '''
from numba import prange
from beamfem._parallel import twins


@twins(4)
def double(x, out):
    for i in prange(x.shape[0]):
        out[i] = 2.0 * x[i]
'''

CHILD = '''
import json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
import twin_mod as m
from beamfem._compile_lock import index_path
x = np.arange(10.0)
out = {}
for form in ("serial", "parallel"):
    d = getattr(m.double, form)
    y = np.zeros(10)
    d(x, y)
    sig = d.signatures[0]
    llvm = d.inspect_llvm(sig) if sum(d.stats.cache_misses.values()) else ""
    out[form] = {"y": y.tolist(), "hits": sum(d.stats.cache_hits.values()),
                 "misses": sum(d.stats.cache_misses.values()), "index": index_path(d),
                 "parfor": "parfor" in llvm, "qualname": d.py_func.__qualname__}
print(json.dumps(out))
'''


def _run(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-c", CHILD, str(tmp_path)], capture_output=True, text=True, env=env,
                       check=True, cwd=ROOT)
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_both_forms_are_cached_apart_and_reloaded(tmp_path):
    (tmp_path / "twin_mod.py").write_text(MODULE)
    first = _run(tmp_path)
    second = _run(tmp_path)
    assert first["serial"]["qualname"] == "double.serial" and first["parallel"]["qualname"] == "double.parallel"
    assert first["serial"]["index"] != first["parallel"]["index"]
    for form in ("serial", "parallel"):
        assert first[form]["y"] == [2.0 * i for i in range(10)]
        assert (first[form]["misses"], first[form]["hits"]) == (1, 0)
        assert (second[form]["misses"], second[form]["hits"]) == (0, 1)  # loaded, not compiled
        assert second[form]["y"] == first[form]["y"]
        assert Path(first[form]["index"]).exists()
    assert first["parallel"]["parfor"] and not first["serial"]["parfor"]
