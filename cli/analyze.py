"""`netforce analyze DIR`: summary.json and figures of a campaign, or the table and figures of a sweep."""
from pathlib import Path

import typer

from cli.errors import user_errors


def analyze(directory: Path = typer.Argument(..., help="campaign directory (rNNN/pull_<direction>.h5), one run "
                                                       "directory, or a sweep directory (sweep.json)"),
            out: Path = typer.Option(None, "--out", "-o", help="where summary.json (a sweep: sweep_table.*) goes "
                                                               "(default: DIR)"),
            figures: Path = typer.Option(None, "--figures", help="figure directory (default: OUT/figures)"),
            no_render: bool = typer.Option(False, "--no-render", help="skip the 3D pictures (pyvista)"),
            decay: bool = typer.Option(None, "--decay/--no-decay",
                                       help="tension decay along the loaded filament (default: elongated scene only)"),
            nu: float = typer.Option(0.3, "--nu", help="Poisson ratio of the continuum comparison"),
            measure: str = typer.Option("assembly", "--measure",
                                        help="element measure of energies, chain fractions and axial forces: "
                                             "'assembly' (the assembly's elements, the paper's) or 'solved'"),
            quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress lines")):
    """Every simulation result of the paper from a campaign: numbers (summary.json), plots, 3D pictures.

    A sweep directory gets one table (sweep_table.csv, .json) of every point's quantities with the
    realization spread, and one figure per quantity against the swept parameters."""
    from pipelines.analysis.sweep_table import analyze_sweep, is_sweep_dir
    from pipelines.analysis.summary import analyze as run
    with user_errors():
        if is_sweep_dir(directory):
            s = analyze_sweep(directory, out, figures)
            for p in s["table"]:
                typer.echo(str(p))
            typer.echo(f"{s['rows']} sweep points, {len(s['figures'])} figure files")
            return
        s = run(directory, out, figures, render=not no_render, decay_scene=decay, nu=nu, quiet=quiet,
                    measure=measure)
    typer.echo(str(Path(out or directory) / "summary.json"))
    typer.echo(f"{s['n_pulls']} pulls, k_low {s['k_low_mean']:.4g} pN/um, k_high {s['k_high_mean']:.4g} pN/um, "
               f"{len(s['figures'])} files")
