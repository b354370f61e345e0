"""beamfem: geometrically exact beam finite elements (numba), assembly, solvers, time integration.

Importing beamfem changes nothing in the host process; the optional runtime tuning (thread
runtimes, glibc's allocator) is ``beamfem.runtime.configure()``.
"""
