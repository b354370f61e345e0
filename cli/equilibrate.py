"""`netforce equilibrate RUN_DIR [--method static|damped]`."""
from pathlib import Path

import typer

from cli.errors import user_errors


def equilibrate(run_dir: Path = typer.Argument(..., help="run directory holding assembled.h5"),
                method: str = typer.Option(None, "--method", "-m",
                                           help="static (pseudo-time + regularized Newton to the tolerance) or damped "
                                                "(the paper's 1 s of damped dynamics); default: the scene's "
                                                "equilibrate.method, else its protocol's"),
                config: Path = typer.Option(None, "--config", "-c",
                                            help="YAML whose 'equilibrate' section (and 'protocol') overrides the stored one"),
                force: bool = typer.Option(False, "--force", help="recompute even if equilibrated.h5 is complete"),
                quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress line")):
    """Relax an assembled network to mechanical equilibrium (kT = k_on = k_off = 0)."""
    from pipelines.config import load_yaml
    from pipelines.equilibrate import equilibrate as run
    from pipelines import checkpoint
    from pipelines.warmup import announce
    with user_errors():
        cfg = load_yaml(config) if config else None
        announce(not quiet and checkpoint.is_complete(run_dir / "assembled.h5", "assemble"))
        path = run(run_dir, cfg, method, progress=not quiet, force=force)
    typer.echo(str(path))
