"""`netforce pull RUN_DIR --direction {+t,-t,+n1,-n1,+n2,-n2,all}`."""
from pathlib import Path

import typer

from cli.errors import user_errors


def pull(run_dir: Path = typer.Argument(..., help="run directory holding equilibrated.h5"),
         direction: str = typer.Option("all", "--direction", "-d",
                                       help="+t, -t, +n1, -n1, +n2, -n2 (optionally @start, @mid, @end or @<s in um>: "
                                            "another load point on the loaded filament; comma-separated list), "
                                            "or all (the config's experiments)"),
         mode: str = typer.Option(None, "--mode", help="static (load continuation) or dynamic (the 1 s ramp); default: the scene's pull.mode, else its protocol's"),
         filament: int = typer.Option(None, "--filament", help="loaded filament (default: midpoint nearest the centre)"),
         s: str = typer.Option(None, "--s", help="arc length of the load point, um, or start/mid/end"),
         config: Path = typer.Option(None, "--config", "-c", help="YAML whose 'pull' section (and 'protocol') overrides the stored one"),
         force: bool = typer.Option(False, "--force", help="recompute outputs that are already complete"),
         quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress line")):
    """Point-force experiments on an equilibrated network (writes pull_<direction>.h5)."""
    from pipelines.config import load_yaml
    from pipelines.pull import pull as run
    from pipelines import checkpoint
    from pipelines.warmup import announce
    with user_errors():
        cfg = load_yaml(config) if config else {}
        p = dict(cfg.get("pull") or {})
        if mode is not None:
            p["mode"] = mode
        if filament is not None:
            p["filament"] = filament
        if s is not None:
            try:
                p["s"] = float(s)
            except ValueError:
                p["s"] = s
        cfg["pull"] = p
        dirs = [d.strip() for d in direction.split(",")] if direction != "all" else "all"
        announce(not quiet and checkpoint.is_complete(run_dir / "equilibrated.h5", "equilibrate"))
        paths = run(run_dir, dirs, cfg, progress=not quiet, force=force)
    for path in paths:
        typer.echo(str(path))
