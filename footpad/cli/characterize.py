"""``footpad characterize URL``: friction, inertia, Z-width and transparency of a platform.

Always supervised, with the explicit, conservative
:func:`footpad.characterize.common.characterize_safety` limits, printed
before anything moves.  Writes ``DIR/report.md`` (+ PNG figures) and
``DIR/identified.toml`` (what ``sim://right?model=DIR/identified.toml``
takes).  Ctrl-C: effort zero, the report of what was measured so far, exit 130.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional

import typer

from footpad.cli._common import (check_side, config_option, ctrl_c_stops, footpad_errors, require_platform, side_option,
                                 usage_error)

_CONFIG_EFFECT = ("Its --side platform is used when URL is omitted, with its spec; its safety overrides are "
                  "not used: a characterization runs under its own printed limits.")


def register(app: typer.Typer) -> None:
    """Add ``footpad characterize`` to ``app``."""
    app.command("characterize")(characterize_cmd)


@footpad_errors
def characterize_cmd(
    url: Optional[str] = typer.Argument(None, help="Platform URL: sim://right[?model=...&substeps=10], stm32:..., "
                                                  "direct:... (optional with --config)."),
    tests: str = typer.Option("friction,inertia,zwidth,transparency", "--tests",
                              help="Comma-separated: friction, inertia, zwidth, transparency."),
    out: Path = typer.Option(Path("footpad-characterize"), "--out", help="Directory for the report and identified.toml."),
    axes: str = typer.Option("", "--axes", help="Actuated joints to test (default: all actuated), e.g. d2,theta."),
    quick: bool = typer.Option(False, "--quick", help="Short sweeps, fewer Z-width points (tests, benchmarks)."),
    spec: Optional[str] = typer.Option(None, "--spec", help="Spec TOML of the platform (default: the backend's)."),
    no_home: bool = typer.Option(False, "--no-home", help="Skip homing/centering (the platform is homed already)."),
    yes: bool = typer.Option(False, "--yes", "-y", help="Do not ask before moving hardware."),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="Write the PNG figures."),
    setup_file: Optional[Path] = config_option(_CONFIG_EFFECT),
    side: Optional[str] = side_option(),
) -> None:
    """Identify a platform through its supervisor; write a report and identified.toml."""

    import footpad
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from footpad.characterize.common import CharacterizeConfig, characterize_safety
    from footpad.characterize.report import summary, write_report
    from footpad.characterize.run import TESTS, characterize
    from footpad.model.spec import JOINT_NAMES

    chosen = tuple(t.strip() for t in tests.split(",") if t.strip())
    bad = [t for t in chosen if t not in TESTS]
    if bad or not chosen:
        raise usage_error(f"unknown test(s) {', '.join(bad) or '(none)'}; accepted: {', '.join(TESTS)}", "--tests")
    console = Console(stderr=True)
    require_platform(url, setup_file)
    check_side(side)
    from footpad.tools.setup_file import resolve_target

    url, setup_spec, _setup_safety = resolve_target(url, setup_file, side)
    the_spec: Any = footpad.load_spec(spec) if spec else setup_spec
    if the_spec is None:
        with footpad.open(url) as probe:  # the backend's spec, then reopen with the characterization limits
            the_spec = probe.spec
    act = [n for n, a in zip(JOINT_NAMES, the_spec.joints.actuated) if a]
    chosen_axes = tuple(a.strip() for a in axes.split(",") if a.strip()) or tuple(act)
    if any(a not in act for a in chosen_axes):
        raise usage_error(f"--axes: accepted {', '.join(act)}, got {axes}", "--axes")
    base = CharacterizeConfig.quick_config() if quick else CharacterizeConfig()
    from dataclasses import replace

    config = replace(base, axes=chosen_axes)
    safety = characterize_safety(the_spec, config)
    console.print(f"footpad characterize {url}: tests {', '.join(chosen)} on {', '.join(chosen_axes)}", markup=False)
    console.print("supervisor limits of this run (SafetyConfig):", markup=False)
    for line in safety.to_toml().splitlines():
        console.print(f"  {line}", markup=False, highlight=False)
    console.print(f"  ratings (spec): peak {list(the_spec.ratings.peak)}, nominal {list(the_spec.ratings.nominal)}",
                  markup=False, highlight=False)
    if not url.startswith("sim:") and not yes:
        msg = "The platform will move"
        if "transparency" in chosen:
            msg += "; for the transparency test rest a foot (or a fixture) on the pedal"
        if not typer.confirm(msg + ". Continue?", default=False, err=True):
            raise typer.Exit(1)
    # Ctrl-C: the loop stops at its next step (effort zero, partial report)
    with ctrl_c_stops() as stop:
        with footpad.open(url, safety=safety, **({"spec": the_spec} if (spec or setup_spec is not None) else {})) as p:
            with Progress(TextColumn("[bold]characterize"), BarColumn(), TextColumn("{task.percentage:>3.0f}%"),
                          TextColumn("{task.fields[detail]}"), TimeElapsedColumn(), console=console) as bar:
                task = bar.add_task("characterize", total=1.0, detail="")

                def progress(message: str, fraction: float) -> None:
                    bar.update(task, completed=fraction, detail=message)

                result = characterize(p, chosen, config, progress=progress, should_stop=stop.is_set,
                                      home=not no_home)
    report = write_report(result, out, figures=plot)
    typer.echo(summary(result))
    typer.echo(f"report: {report}")
    typer.echo(f"model:  {out / 'identified.toml'}  (sim://{the_spec.side}?model={out / 'identified.toml'})")
    if result.interrupted:
        typer.echo(f"footpad: stopped early: {result.interrupted}; effort zero, partial report written", err=True)
        raise typer.Exit(130 if "interrupt" in result.interrupted or result.interrupted == "stopped" else 1)
