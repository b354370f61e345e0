"""pytest-xdist's workers start together on a cold kernel cache (a clean clone): each cached kernel
is compiled by one of them, under its file lock, and loaded by the others."""
from beamfem import _compile_lock

_compile_lock.install()
