"""``footpad demo``: the paper's bipedal task in simulation, headless.

Two simulated platforms (``sim://left``, ``sim://right``, supervised) with
scripted feet drive two simulated KUKA iiwas that grasp, lift and hold a box
through load and hammering (phases a-f), with the arms' contact force
rendered back on the feet.  Prints the paper's metrics next to the paper's
figures and writes a results figure (PNG) and the log (``.npz`` + CSV).
"""

from __future__ import annotations

from pathlib import Path

import typer

from ._common import footpad_errors


def register(app: typer.Typer) -> None:
    """Add ``footpad demo`` to ``app``."""
    app.command("demo")(demo)


@footpad_errors
def demo(
    out: Path = typer.Option(Path("footpad-demo"), "--out", help="Directory for the figure and the log."),
    duration: float = typer.Option(1.0, "--duration", min=0.2, max=5.0,
                                   help="Stretch every phase by this factor (1.0: 26 s of simulated time)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the simulated F/T noise."),
    noise: float = typer.Option(0.0, "--noise", min=0.0, help="F/T force noise std of the right platform [N]."),
    passive: bool = typer.Option(False, "--passive", help="Use the energy-tank passive DS controller."),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="Write the results figure."),
) -> None:
    """Run the paper's bipedal task in simulation and report its metrics."""
    from dataclasses import replace

    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from ..teleop.task import PHASE_NAMES, TaskConfig, plot_results, run_task

    console = Console()
    config = TaskConfig(duration_scale=duration, seed=seed, ft_noise=noise)
    if passive:
        config.controller = replace(config.controller, passive=True)
    console.print(f"footpad demo: bipedal task, {config.duration:.1f} s simulated, control at "
                  f"{1.0 / config.period:.0f} Hz (platforms and arm physics at 1 kHz)")
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(), TextColumn("{task.percentage:>5.1f}%"),
                  TimeElapsedColumn(), TimeRemainingColumn(), console=console, transient=False) as bar:
        task = bar.add_task("phase a (idle)", total=1.0)

        def progress(fraction: float, phase: str) -> None:
            bar.update(task, completed=fraction, description=f"phase {phase} ({PHASE_NAMES[phase]})")

        result = run_task(config, progress=progress)
    out.mkdir(parents=True, exist_ok=True)
    log_path = result.save(out / "task_log.npz")
    console.print(result.metrics.table(), markup=False, highlight=False)
    m = result.metrics
    console.print(f"simulated {result.log['t'][-1]:.1f} s in {m.wall_time:.1f} s wall (real-time factor "
                  f"{m.real_time_factor:.2f})")
    console.print("Differences from the paper are expected: the foot is a scripted spring-mass model, not a "
                  "person, and the arms are simulated iiwas (see docs/teleop.md).")
    if plot:
        fig = plot_results(result, out / "task_results.png")
        console.print(f"figure: {fig}")
    console.print(f"log:    {log_path} (+ {log_path.stem}_right.csv); keys documented in docs/teleop.md")
    if not m.held:
        console.print("[red]the box was dropped during the hold phases[/red]")
        raise typer.Exit(3)
