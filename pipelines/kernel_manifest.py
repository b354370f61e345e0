"""The kernels a run calls from Python, with their argument types: ``kernel_manifest.json``.

``netforce warmup`` compiles in two processes at once: the parent runs the warm-up scene (which
compiles every kernel in the order a run first calls it) while a child compiles the kernels of
this list in the opposite order, straight from their recorded signatures (``compile_listed``).
The per-kernel file locks of ``beamfem._compile_lock`` make sure that no kernel is compiled
twice: where the two meet, one waits for the other and loads its cache entry.  A kernel missing
from the list is still compiled by the parent's scene, only not in parallel.

The list holds the entry points only (the kernels called from Python: their callees are compiled
with them), each as ``module:qualname`` and its arguments, arrays as
``{"dtype", "ndim", "layout", "readonly"}`` and scalars by numba type name.  It is written by
``python -m pipelines.kernel_manifest --write``; ``tests/test_kernel_manifest.py`` checks that it
lists exactly the entry points of the warm-up scene.
"""
import argparse
import importlib
import json
import subprocess
import sys
from pathlib import Path

MANIFEST = Path(__file__).with_name("kernel_manifest.json")


def encode_type(t):
    """A numba argument type as JSON data (arrays and scalars; anything else is an error)."""
    from numba.core import types
    if isinstance(t, types.Array):
        return {"dtype": str(t.dtype), "ndim": t.ndim, "layout": t.layout, "readonly": not t.mutable}
    if isinstance(t, (types.Integer, types.Float, types.Boolean)):
        return str(t)
    raise TypeError(f"kernel argument type {t} has no manifest form")


def decode_type(data):
    """The numba type of ``encode_type``'s data."""
    from numba.core import types

    def scalar(name):
        return types.boolean if name == "bool" else getattr(types, name)
    if isinstance(data, str):
        return scalar(data)
    return types.Array(scalar(data["dtype"]), data["ndim"], data["layout"], readonly=data["readonly"])


def entry_points(dispatchers):
    """[{"kernel": "module:qualname", "args": [...]}] of the dispatchers' compiled signatures, sorted."""
    out = []
    for d in dispatchers:
        for sig in d.signatures:
            out.append({"kernel": f"{d.py_func.__module__}:{d.py_func.__qualname__}",
                        "args": [encode_type(t) for t in sig]})
    return sorted(out, key=lambda e: (e["kernel"], json.dumps(e["args"])))


def load(path=MANIFEST):
    return json.loads(Path(path).read_text())


def _dispatcher(name):
    module, qualname = name.split(":")
    obj = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def compile_listed(entries, reverse=False):
    """Compile (or load from the cache) every listed signature; returns the number compiled."""
    n = 0
    for e in (reversed(entries) if reverse else entries):
        d = _dispatcher(e["kernel"])
        misses = sum(d.stats.cache_misses.values())
        d.compile(tuple(decode_type(a) for a in e["args"]))
        n += sum(d.stats.cache_misses.values()) > misses
    return n


def dump():
    """The entry points that the warm-up scene calls in this process.

    Exact on a warm cache only: a kernel compiled in this process also lists the signatures of
    its callees, which a process loading it from the cache never compiles."""
    from pipelines import warmup
    warmup.warm(progress=False, jobs=1)
    return entry_points(warmup.kernels())


def dumped():
    """``dump()`` in a fresh process, after this one has filled the cache."""
    from pipelines import warmup
    warmup.warm(progress=False, jobs=1)
    out = subprocess.run([sys.executable, "-m", "pipelines.kernel_manifest", "--dump"], capture_output=True,
                         text=True, check=True, cwd=Path(__file__).resolve().parents[1])
    return json.loads(out.stdout)


def write(path=MANIFEST):
    """Write the entry points of the warm-up scene to the manifest."""
    entries = dumped()
    Path(path).write_text(json.dumps(entries, indent=1) + "\n")
    return entries


def main(argv=None):
    ap = argparse.ArgumentParser(description="compile the listed kernels, or write the list")
    ap.add_argument("--write", action="store_true", help="run the warm-up scene and write kernel_manifest.json")
    ap.add_argument("--dump", action="store_true", help="run the warm-up scene, print its entry points")
    ap.add_argument("--reverse", action="store_true", help="compile the list from its end")
    a = ap.parse_args(argv)
    from beamfem import runtime
    runtime.configure()
    if a.dump:
        print(json.dumps(dump()))
        return 0
    if a.write:
        print(f"{len(write())} entry points written to {MANIFEST}")
        return 0
    n = compile_listed(load(), reverse=a.reverse)
    print(f"{n} kernel signature(s) compiled", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
