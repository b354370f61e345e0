"""`netforce config show CONFIG` (the config resolved, defaults filled in) and `netforce config schema`
(every key: type, default, unit, tier, description; `docs/config.md` is the same text)."""
from pathlib import Path

import typer

from cli.errors import user_errors

app = typer.Typer(add_completion=False, no_args_is_help=True, help="scene config: resolved view and schema")


@app.command("show")
def show(config: Path = typer.Argument(..., help="scene or sweep YAML")):
    """Print CONFIG resolved in the schema's layout (numerics under `numerics:`), as YAML."""
    import yaml
    from pipelines.config import load_yaml
    from pipelines.schema import shown
    with user_errors():
        cfg = load_yaml(config)
        out = shown({k: v for k, v in cfg.items() if k != "sweep"})
        if cfg.get("sweep") is not None:
            from pipelines.sweep import expand
            expand(cfg)  # the sweep's paths and points are checked too
            out["sweep"] = cfg["sweep"]
    typer.echo(yaml.safe_dump(out, sort_keys=False).rstrip())


@app.command("schema")
def schema():
    """Print the documented schema (the text of docs/config.md)."""
    from pipelines.schema import markdown
    typer.echo(markdown().rstrip())


def one_line_warnings():
    """Config warnings (``pipelines.schema.DeprecatedKey``) as ``warning: ...`` lines on stderr."""
    import warnings
    if getattr(warnings.formatwarning, "one_line", False):
        return
    plain = warnings.formatwarning

    def fmt(message, category, filename, lineno, line=None):
        from pipelines.schema import DeprecatedKey
        if issubclass(category, DeprecatedKey):
            return f"warning: {message}\n"
        return plain(message, category, filename, lineno, line)
    fmt.one_line = True
    warnings.formatwarning = fmt
