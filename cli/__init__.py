"""Thin Typer command-line interface of netforce: parses arguments and calls pipeline stages."""
import beamfem  # noqa: F401  (first: its thread-runtime defaults must precede numpy's import)
