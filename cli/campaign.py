"""`netforce campaign [CONFIG] -o DIR [--protocol paper|quasi-static] [--realizations N] [--jobs J]
[--backend local|dask --scheduler ADDR]`."""
from pathlib import Path

import typer

from cli.errors import user_errors


def campaign(config: Path = typer.Argument(None, help="scene or sweep YAML (default: the built-in quick scene)"),
             out: Path = typer.Option(..., "-o", "--out", help="campaign directory (resumes what is there)"),
             protocol: str = typer.Option(None, "--protocol", help="paper or quasi-static: the scene's `protocol` key "
                                                              "(default: the scene's)"),
             realizations: int = typer.Option(None, "--realizations", "-n", help="number of realizations"),
             jobs: int = typer.Option(None, "--jobs", "-j", help="local worker processes (default: campaign.jobs or all cores)"),
             backend: str = typer.Option("local", "--backend", help="local (joblib processes) or dask (a dask.distributed scheduler)"),
             scheduler: str = typer.Option(None, "--scheduler", help="Dask scheduler address, e.g. tcp://host:8786"),
             threads: int = typer.Option(1, "--threads", help="numba/OpenMP/BLAS threads per worker process"),
             quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress line")):
    """Assemble, equilibrate and pull every realization of every sweep point; resumes a killed campaign.

    `netforce sweep CONFIG -o DIR` prints what this would run."""
    from pipelines.campaign import campaign as run, plan, with_protocol
    from pipelines.config import load_yaml
    from pipelines.warmup import announce, warm
    with user_errors():
        cfg = load_yaml(config) if config else None
        if protocol is not None:
            cfg = with_protocol(cfg, protocol)
        plan(cfg, out, realizations)  # bad input is reported before the compile announcement
        if announce(not quiet):  # compiled once here, so that no two workers compile a kernel
            warm(progress=not quiet)
        result = run(cfg, out, realizations, jobs, progress=not quiet, backend=backend, scheduler=scheduler,
                     threads=threads)
    typer.echo(f"{len(result)} pull files in {out}")
