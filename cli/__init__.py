"""Thin Typer command-line interface of netforce: parses arguments and calls pipeline stages."""
