"""beamfem: geometrically exact beam finite elements (numba), assembly, solvers, time integration."""
from beamfem import _thread_env

_thread_env.apply()
