"""beamfem._runtime: thread-runtime defaults yield to the environment."""
import ast
import os
from pathlib import Path

from beamfem import _runtime


def test_thread_defaults_are_set_only_where_the_environment_is_silent(monkeypatch):
    monkeypatch.delenv("KMP_BLOCKTIME", raising=False)
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "7")
    monkeypatch.setenv("MALLOC_MMAP_MAX_", "65536")  # the user's malloc choice: mallopt not called
    monkeypatch.setattr(_runtime, "_applied", False)
    _runtime.apply()
    assert os.environ["KMP_BLOCKTIME"] == "0"
    assert os.environ["OPENBLAS_NUM_THREADS"] == "7"


def test_the_console_script_package_imports_beamfem_first():
    """cli/__init__.py must run beamfem's defaults before any sub-command imports numpy."""
    tree = ast.parse((Path(__file__).resolve().parents[1] / "cli" / "__init__.py").read_text())
    imports = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert imports and isinstance(imports[0], ast.Import) and imports[0].names[0].name == "beamfem"
