"""beamfem.runtime: importing beamfem changes nothing in the process; configure() does, when called.

Each case runs in a fresh interpreter (the settings are process-wide).  Whether glibc still serves
a large block by mmap (the allocator setting) is read from mallinfo2's ``hblkhd``, the bytes in
mmapped blocks: a 64 MiB malloc raises it unless ``mallopt(M_MMAP_MAX, 0)`` was called.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
THREAD_KEYS = ("KMP_BLOCKTIME", "OPENBLAS_NUM_THREADS")

PROBE = r'''
import ctypes, json, os, sys
class MallInfo2(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in
                ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks", "fordblks", "keepcost")]
libc = ctypes.CDLL("libc.so.6")
libc.mallinfo2.restype = MallInfo2
libc.malloc.restype = ctypes.c_void_p
def large_block_is_mmapped():
    before = libc.mallinfo2().hblkhd
    p = libc.malloc(64 << 20)
    mapped = libc.mallinfo2().hblkhd > before
    libc.free(ctypes.c_void_p(p))
    return mapped
env0 = dict(os.environ)
exec(sys.argv[1])
print(json.dumps({"env_changed": {k: os.environ.get(k) for k in set(env0) | set(os.environ)
                                  if env0.get(k) != os.environ.get(k)},
                  "mmapped": large_block_is_mmapped()}))
'''


def _has_mallinfo2():
    try:
        import ctypes
        return hasattr(ctypes.CDLL("libc.so.6"), "mallinfo2")
    except OSError:
        return False


pytestmark = pytest.mark.skipif(not _has_mallinfo2(), reason="needs glibc >= 2.33 (mallinfo2)")


def _probe(code, **env):
    base = {k: v for k, v in os.environ.items() if k not in THREAD_KEYS and not k.startswith("MALLOC_")}
    out = subprocess.run([sys.executable, "-c", PROBE, code], cwd=ROOT, env={**base, **env},
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_importing_every_beamfem_module_leaves_the_process_alone():
    r = _probe("import importlib, pkgutil, beamfem\n"
               "for m in pkgutil.walk_packages(beamfem.__path__, 'beamfem.'): importlib.import_module(m.name)")
    assert r == {"env_changed": {}, "mmapped": True}


def test_configure_sets_the_thread_variables_and_keeps_large_blocks_in_the_heap():
    r = _probe("from beamfem import runtime; runtime.configure()")
    assert r == {"env_changed": {"KMP_BLOCKTIME": "0", "OPENBLAS_NUM_THREADS": "1"}, "mmapped": False}


def test_configure_yields_to_the_environment():
    r = _probe("from beamfem import runtime; runtime.configure()", OPENBLAS_NUM_THREADS="7", MALLOC_MMAP_MAX_="65536")
    assert r == {"env_changed": {"KMP_BLOCKTIME": "0"}, "mmapped": True}


def test_configure_applies_only_what_is_asked():
    r = _probe("from beamfem import runtime; runtime.configure(threads=False)")
    assert r == {"env_changed": {}, "mmapped": False}


def test_the_cli_configures_before_a_command_runs():
    r = _probe("from typer.testing import CliRunner\nfrom cli.main import app\n"
               "assert CliRunner().invoke(app, ['inspect', 'no/such/file.h5']).exit_code == 2")
    assert r["env_changed"] == {"KMP_BLOCKTIME": "0", "OPENBLAS_NUM_THREADS": "1"} and not r["mmapped"]


def test_a_campaign_task_configures_its_worker(tmp_path):
    r = _probe("from pathlib import Path\nfrom pipelines.tasks import Task, run_task\n"
               f"t = Task('pull', 'pull', Path({str(tmp_path / 'missing')!r}), Path('x.h5'), (), {{}})\n"
               "try: run_task(t)\nexcept Exception: pass")
    assert r["env_changed"] == {"KMP_BLOCKTIME": "0", "OPENBLAS_NUM_THREADS": "1"} and not r["mmapped"]
