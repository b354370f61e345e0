"""`netforce warmup`: compile (and cache) every numba kernel once, ahead of the first run."""
import typer

from cli.errors import user_errors


def warmup(report: int = typer.Option(0, "--report", help="list the N kernels that took longest to compile"),
           jobs: int = typer.Option(None, "--jobs", "-j", min=1,
                                    help="compiling processes (default: 2 if a second core is idle)"),
           quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress line")):
    """Compile the numba kernels of every stage into the cache (minutes once; later runs load them)."""
    from pipelines.warmup import uncached_kernels, warm
    with user_errors():
        n_cold = len(uncached_kernels())
        seconds, top = warm(progress=not quiet, report=report, jobs=jobs)
    typer.echo(f"warm-up run {seconds:.1f} s; {n_cold} kernel(s) had no cache entry before it "
               "(kernels of other commands and variants need none)")
    for s, name in top:
        typer.echo(f"  {s:7.1f} s  {name}")
