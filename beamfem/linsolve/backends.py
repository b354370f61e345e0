"""The registry of backends: kind -> constructor, and which are installed here."""
from __future__ import annotations

from beamfem.linsolve.cholmod import CholmodSolver, DenseLUSolver
from beamfem.linsolve.pardiso import PardisoSolver
from beamfem.linsolve.superlu import SuperLUSolver

BACKENDS = {
    "dense": DenseLUSolver,
    "pardiso": lambda: PardisoSolver(11),
    "pardiso_chol": lambda: PardisoSolver(2),
    "pardiso_ldlt": lambda: PardisoSolver(-2),
    "pardiso_chol32": lambda: PardisoSolver(2, single=True),
    "pardiso_ldlt32": lambda: PardisoSolver(-2, single=True),
    "cholmod": CholmodSolver,
    "superlu_sym": lambda: SuperLUSolver("superlu_sym", "MMD_AT_PLUS_A", 0.0, True),
    "superlu": lambda: SuperLUSolver("superlu", "MMD_AT_PLUS_A", 0.01, True),
}
"""kind -> constructor; a constructor raises ImportError when its package is absent."""

def available_backends() -> list[str]:
    """Kinds whose package imports here (probed once per process)."""
    global _AVAILABLE
    if _AVAILABLE is None:
        _AVAILABLE = _probe()
    return list(_AVAILABLE)


_AVAILABLE = None


def _probe():
    out = []
    for k, ctor in BACKENDS.items():
        try:
            ctor()
        except (ImportError, OSError):
            continue
        out.append(k)
    return out
