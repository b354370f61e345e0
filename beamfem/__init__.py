"""beamfem: geometrically exact beam finite elements (numba), assembly, solvers, time integration."""
from beamfem import _runtime

_runtime.apply()
