"""`netforce sweep CONFIG [-o DIR]`: the points and tasks of a campaign, without running anything."""
from pathlib import Path

import typer

from cli.errors import user_errors


def sweep(config: Path = typer.Argument(..., help="sweep YAML (a scene config with a sweep: block)"),
          out: Path = typer.Option(Path("DIR"), "-o", "--out", help="campaign directory (marks tasks already done)"),
          realizations: int = typer.Option(None, "--realizations", "-n", help="number of realizations")):
    """Print the sweep's points (name, values, folder) and its task graph (done/todo, needs, output)."""
    from pipelines.campaign import describe, plan
    from pipelines.config import load_yaml
    with user_errors():
        lines = describe(plan(load_yaml(config), out, realizations))
    for line in lines:
        typer.echo(line)
