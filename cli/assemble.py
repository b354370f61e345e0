"""`netforce assemble CONFIG -o RUN_DIR [--realization K]`."""
from pathlib import Path

import typer

from cli.errors import user_errors


def assemble(config: Path = typer.Argument(..., help="scene YAML (configs/*.yaml)"),
             out: Path = typer.Option(..., "-o", "--out", help="run directory (assembled.h5 goes here)"),
             realization: int = typer.Option(0, "--realization", "-r", min=0, help="realization index (seeds it)"),
             quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress line")):
    """Assemble a random crosslinked network by Brownian dynamics (resumes a killed run)."""
    from pipelines.assemble import assemble as run
    from pipelines.config import load_yaml
    from pipelines.scene import parse_scene
    from pipelines.warmup import announce
    with user_errors():
        cfg = load_yaml(config)
        parse_scene(cfg)  # bad input is reported before the compile announcement
        announce(not quiet)
        path = run(cfg, out, realization, progress=not quiet)
    typer.echo(str(path))
