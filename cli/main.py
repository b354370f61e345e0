"""The ``netforce`` console script.

Each sub-command lives in its own module under ``cli/`` and only parses arguments, then calls a
function from ``beamfem`` or ``pipelines``.  Errors in user input are reported as one line on stderr
with exit code 2.  Sub-command modules define a function or a ``typer.Typer`` group; they are
attached here, in one place.  Before any command runs, the app applies beamfem's runtime tuning
(``beamfem.runtime.configure``: thread runtimes, glibc's allocator); the sub-command modules import
numpy lazily, inside their functions, so the thread settings precede it.
"""
import typer

from beamfem import runtime

from cli import assemble, beam, campaign, equilibrate, inspect, pull, theory
from cli import analyze, config, render, sweep, warmup

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="netforce: crosslinked semiflexible filament networks.")


@app.callback()
def _configure_runtime():
    runtime.configure()
    config.one_line_warnings()


app.command("beam")(beam.beam)
app.command("assemble")(assemble.assemble)
app.command("equilibrate")(equilibrate.equilibrate)
app.command("pull")(pull.pull)
app.command("campaign")(campaign.campaign)
app.command("sweep")(sweep.sweep)
app.command("inspect")(inspect.inspect)
app.add_typer(theory.app, name="theory")
app.add_typer(config.app, name="config")
app.command("analyze")(analyze.analyze)
app.command("render")(render.render)
app.command("warmup")(warmup.warmup)

if __name__ == "__main__":
    app()
