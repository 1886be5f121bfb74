"""``footpad demo``: the paper's bipedal task in simulation, headless.

Two simulated platforms (``sim://left``, ``sim://right``, supervised) with
scripted feet drive two simulated KUKA iiwas that grasp, lift and hold a box
through load and hammering (phases a-f), with the arms' contact force
rendered back on the feet.  Prints the paper's metrics next to the paper's
figures and writes a results figure (PNG) and the log (``.npz`` + CSV).

``--config SETUP.toml`` applies the lab's setup file to the task
(:func:`footpad.teleop.task.setup.apply_setup`): each side's twin opens with
the file's spec and its safety overrides (``footpad.open(url, spec=...,
safety=...)``), the telefunctioning maps are the file's (origins it leaves
unset anchored at the task's poses), and a ``sim://<side>?model=FILE`` URL
gives that twin its identified model.  What was applied, and what the task
does not use (hardware URLs, the sensor, the network), is printed before
the run.  Without ``--config`` the task is exactly the default one.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from footpad.cli._common import config_option, footpad_errors, load_config

_CONFIG_EFFECT = ("Applied to the task: each side's spec and safety overrides (its twin opens with them), the "
                  "telefunctioning maps (unset origins anchored at the task's poses) and the model of a "
                  "sim://<side>?model=FILE URL; what was applied and what is not used (hardware URLs, the sensor, "
                  "the network) is printed before the run.")


MIN_DURATION = 0.5
"""Shortest ``--duration`` scale accepted: the task holds the box from 0.35 up (0.3 fails: the lift phase
ends with the box 6 mm above the table); 0.5 leaves a margin."""
MAX_DURATION = 5.0
"""Longest ``--duration`` scale accepted (130 s of simulated time)."""


def register(app: typer.Typer) -> None:
    """Add ``footpad demo`` to ``app``."""
    app.command("demo")(demo)


@footpad_errors
def demo(
    out: Path = typer.Option(Path("footpad-demo"), "--out", help="Directory for the figure and the log."),
    duration: float = typer.Option(1.0, "--duration", min=MIN_DURATION, max=MAX_DURATION,
                                   help="Stretch every phase by this factor (1.0: 26 s of simulated time). "
                                        "Not below 0.5: shorter lift phases end before the arms have raised "
                                        "the box clear of the table (at 0.3 it is 6 mm up when the hold "
                                        "starts), so the hold fails."),
    seed: int = typer.Option(0, "--seed", help="Seed of the simulated F/T noise."),
    noise: float = typer.Option(0.0, "--noise", min=0.0, help="F/T force noise std of the right platform [N]."),
    passive: bool = typer.Option(False, "--passive", help="Use the energy-tank passive DS controller."),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="Write the results figure."),
    split: bool = typer.Option(False, "--split", help="Feet and arms in two processes that talk only over DDS "
                                                      "(loopback, lockstep; docs/network.md)."),
    setup_file: Optional[Path] = config_option(_CONFIG_EFFECT),
    foxglove: bool = typer.Option(False, "--foxglove", help="Serve a Foxglove live view of the task: both platforms "
                                                           "(URDF), the arms and the box (docs/foxglove.md)."),
    port: int = typer.Option(8765, "--port", min=0, max=65535, help="Foxglove live view TCP port (0: any free port)."),
    host: str = typer.Option("127.0.0.1", "--host", help="Address the Foxglove live view binds (default loopback only)."),
    view_rate: float = typer.Option(50.0, "--view-rate", min=1.0, max=500.0,
                                    help="Samples per second of simulated time sent to Foxglove [Hz]."),
    model: Optional[Path] = typer.Option(None, "--model", help="identified.toml (footpad characterize) for the right "
                                                               "twin: its friction and inertia corrections."),
) -> None:
    """Run the paper's bipedal task in simulation and report its metrics.

    With --config the setup file's specs, safety overrides, telefunctioning
    maps and twin models are applied (and printed) before the run.
    With --foxglove the run is streamed to Foxglove (ws://HOST:PORT)."""
    import contextlib
    from dataclasses import replace

    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from footpad.sim.quiet import import_pybullet
    from footpad.teleop.task.config import PHASE_NAMES, TaskConfig
    from footpad.teleop.task.plot import plot_results
    from footpad.teleop.task.run import run_task

    if split and foxglove:
        raise typer.BadParameter("the live view streams the in-process task; run it without --split",
                                 param_hint="--foxglove")
    import_pybullet()  # first import here, without pybullet's build-time banner (the arm world imports it plainly)
    console = Console()
    setup = load_config(setup_file)
    config = TaskConfig(duration_scale=duration, seed=seed, ft_noise=noise, model=str(model) if model else None)
    if passive:
        config.controller = replace(config.controller, passive=True)
    if setup is not None:
        from footpad.teleop.task.setup import apply_setup

        config, notes = apply_setup(config, setup)
        console.print(f"setup {setup_file}" + (f" ({setup.name})" if setup.name else "") + ":", markup=False)
        for line in notes:
            console.print(f"  {line}", markup=False, highlight=False)
    console.print(f"footpad demo: bipedal task, {config.duration:.1f} s simulated, control at "
                  f"{1.0 / config.period:.0f} Hz (platforms and arm physics at 1 kHz)")
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(), TextColumn("{task.percentage:>5.1f}%"),
                  TimeElapsedColumn(), TimeRemainingColumn(), console=console, transient=False) as bar:
        task = bar.add_task("phase a (idle)", total=1.0)

        def progress(fraction: float, phase: str) -> None:
            bar.update(task, completed=fraction, description=f"phase {phase} ({PHASE_NAMES[phase]})")

        with contextlib.ExitStack() as views:
            observer = None
            if foxglove:
                from footpad.tools.live_view import LiveView, TaskFeed

                view = views.enter_context(LiveView(host=host, port=port, rate=view_rate))
                observer = TaskFeed(view)
                console.print(f"Foxglove live view: {view.url}", markup=False, highlight=False)
            if split:
                from footpad.net.split_task import run_split

                result = run_split(config, progress=progress)
            elif observer is not None:
                result = run_task(config, progress=progress, observer=observer)
            else:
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
        # a failed task is a footpad error: exit 1 with the message on stderr (docs/cli.md)
        typer.echo("footpad: error: the box was dropped during the hold phases", err=True)
        raise typer.Exit(1)
